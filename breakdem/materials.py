"""Materials: what the breakage model and the DEM contact model need to know.

A :class:`Material` holds, in SI units, the elastic properties the DEM contact
law needs (density, Young's modulus, Poisson ratio) and the parameters of the
Tavares (2022) breakage model, and records for every value where it came from
(``material.provenance("sigma")``): ``"Tavares 2022, Table 1"``,
``"default (Tavares 2022, Table 2)"``, ``"user"``, ``"file <path>"``...

Build one

- from the library of the paper's materials, by name, with overrides:
  ``materials.get("Pedra Sul granulite", young_modulus=70e9, poisson_ratio=0.25)``
  (``list_materials()`` gives the names; lookup ignores case and accents and
  suggests a close match on a typo);
- from a TOML file: ``materials.from_toml("my_rock.toml")``;
- from a mapping with the same keys (e.g. a table inside a scene file):
  ``materials.from_mapping({...}, source="file scene.toml")``;
- in code: ``Material(name="my rock", density=2700.0, ...)`` (values "user").

Missing values are ``None``.  Code that needs a value asks for it with
``material.require("sigma", "E_inf", ...)``, which raises :class:`MaterialError`
naming the material and the field when one is missing: there is no silent
guess.  The paper gives no elastic moduli and, for most materials, no σ, γ,
κ, dA or λ: those come from the user.  Density comes from Table 1's specific
gravity where the table has it.

Defaults (each recorded as ``"default (...)"`` in the provenance):
``Emax_over_E50 = inf`` (the plain lognormal, Eq. 7 with Emax/E50 = ∞),
``k = "consistent"`` (Eq. 21's k chosen, for each eEk/E50, so that the
mean of Eq. 21 over the particles an event breaks equals Eq. 20:
:func:`breakdem.model.t10.consistent_k`; a number fixes it, e.g. the
paper's 0.95 of Sec. 4.1) and ``tn_n, tn_alpha, tn_beta`` = Table 2.

Contact properties (restitution, friction, rolling friction) belong to a
*pair* of materials and are set per pair by the scene / ``Simulation.set_contact``;
they are not part of a Material.

Keys of a TOML file or mapping carry their units (the values are converted
to SI on reading):

========================  ==================  =====================================
key                       field               meaning
========================  ==================  =====================================
``density_kg_m3``         ``density``         kg/m³
``young_modulus_Pa``      ``young_modulus``   Pa
``poisson_ratio``         ``poisson_ratio``   -
``E_inf_J_kg``            ``E_inf``           Eq. 10 E∞, J/kg
``d0_mm``                 ``d0``              Eq. 10 d0 (stored in m)
``phi``                   ``phi``             Eq. 10 φ
``sigma``                 ``sigma``           Eq. 7 σ (standard deviation of ln E*)
``Emax_over_E50``         ``Emax_over_E50``   Eq. 8 Emax/E50 (``inf``: lognormal)
``gamma``                 ``gamma``           Eq. 12 γ
``A_percent``             ``A``               Eq. 20 A (stored as a fraction)
``b_prime``               ``b_prime``         Eq. 20 b'
``k``                     ``k``               Eq. 21 k, a number or ``"consistent"``
``kappa_kg_mm_J``         ``kappa``           Eq. 15 κ, kg/(mm·J): ξ[%] = κ·d[mm]·eEk
``dA_mm``                 ``dA``              Eq. 19 dA (stored in m)
``lambda``                ``lambda_``         Eq. 19 λ
``D_star_mm``             ``D_star``          Eq. 18 D* (stored in m)
``eta``                   ``eta``             Eq. 18 η
``tn_n``                  ``tn_n``            Eq. 16 n values (list)
``tn_alpha``              ``tn_alpha``        Eq. 16 αn (list)
``tn_beta``               ``tn_beta``         Eq. 16 βn (list)
========================  ==================  =====================================

plus ``name``, ``base`` (start from a library material) and an optional
``[sources]`` table giving the provenance of individual keys.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import pathlib
import tomllib
import types
import unicodedata
from dataclasses import dataclass, field
from typing import Any, Mapping

from breakdem import data
from breakdem.model.t10 import K_CONSISTENT

TABLE_SOURCE = "Tavares 2022, Table {}"


class MaterialError(ValueError):
    """A material is unknown, incomplete or has a value out of range."""


@dataclass(frozen=True)
class FieldInfo:
    """How a Material field is described, keyed in files, and checked."""

    description: str
    key: str                # key in TOML files / mappings (carries the unit)
    per_si: float           # file units in one SI unit: SI value = file value / per_si
    display_unit: str       # unit printed next to the value (file units)
    lower: float            # smallest allowed value (SI)
    lower_inclusive: bool
    upper: float = math.inf  # largest allowed value (SI), inclusive
    allow_inf: bool = False


FIELDS: dict[str, FieldInfo] = {
    "density": FieldInfo("particle density", "density_kg_m3", 1.0, "kg/m³", 0.0, False),
    "young_modulus": FieldInfo("Young's modulus", "young_modulus_Pa", 1.0, "Pa", 0.0, False,
                               allow_inf=True),
    "poisson_ratio": FieldInfo("Poisson ratio", "poisson_ratio", 1.0, "", -1.0, False, 0.5),
    "E_inf": FieldInfo("E∞, fracture energy of coarse particles (Eq. 10)", "E_inf_J_kg", 1.0,
                       "J/kg", 0.0, False),
    "d0": FieldInfo("d0, characteristic size of the size effect (Eq. 10)", "d0_mm", 1e3, "mm",
                    0.0, False),
    "phi": FieldInfo("φ, exponent of the size effect (Eq. 10)", "phi", 1.0, "", 0.0, False),
    "sigma": FieldInfo("σ, standard deviation of ln E* (Eq. 7)", "sigma", 1.0, "", 0.0, False),
    "Emax_over_E50": FieldInfo("Emax/E50, upper truncation of the fracture energy (Eq. 8)",
                               "Emax_over_E50", 1.0, "", 0.0, False, allow_inf=True),
    "gamma": FieldInfo("γ, damage accumulation coefficient (Eq. 12)", "gamma", 1.0, "", 0.0,
                       False),
    "A": FieldInfo("A, maximum t10 of one stressing event (Eq. 20)", "A_percent", 1e2, "%",
                   0.0, False, 1.0),
    "b_prime": FieldInfo("b', t10 energy coefficient (Eq. 20)", "b_prime", 1.0, "", 0.0, False),
    "k": FieldInfo("k, mean/median correction of the per-particle t10 (Eq. 21)", "k", 1.0, "",
                   0.0, False),
    "kappa": FieldInfo("κ, surface breakage (attrition) coefficient (Eq. 15)", "kappa_kg_mm_J",
                       1.0, "kg/(mm·J)", 0.0, True),
    "dA": FieldInfo("dA, top size of surface breakage products (Eq. 19)", "dA_mm", 1e3, "mm",
                    0.0, False),
    "lambda_": FieldInfo("λ, exponent of surface breakage products (Eq. 19)", "lambda", 1.0, "",
                         0.0, False),
    "D_star": FieldInfo("D*, size below which progeny are not normalizable (Eq. 18)",
                        "D_star_mm", 1e3, "mm", 0.0, False),
    "eta": FieldInfo("η, exponent of the non-normalizable fine end (Eq. 18)", "eta", 1.0, "",
                     0.0, False),
}
TN_FIELDS = ("tn_n", "tn_alpha", "tn_beta")  # Eq. 16 parameters, tuples of equal length
TN_KEYS = {"tn_n": "tn_n", "tn_alpha": "tn_alpha", "tn_beta": "tn_beta"}
VALUE_FIELDS = tuple(FIELDS) + TN_FIELDS
KEY_TO_FIELD = {info.key: name for name, info in FIELDS.items()} | {k: k for k in TN_FIELDS}

# What the breakage coupling inside the DEM needs of a breakable material: the fracture-energy
# distribution (Eqs. 7-10), damage (Eq. 12) and t10 (Eqs. 20-21); and, where kappa > 0, the
# surface-breakage products (Eq. 15).
DEM_BREAKAGE_FIELDS = ("E_inf", "d0", "phi", "sigma", "gamma", "A", "b_prime", "k")
SURFACE_BREAKAGE_FIELDS = ("dA", "lambda_")

DEFAULT_SOURCE_EMAX = "default (lognormal: Tavares 2022 Eq. 7 with Emax/E50 = ∞)"
DEFAULT_SOURCE_K = "default (consistent: the mean of Eq. 21 over the broken equals Eq. 20, docs/model.md)"
DEFAULT_SOURCE_TN = "default (Tavares 2022, Table 2)"

# Where to look for a value the user must supply, by field (used in error messages).
_HOW_TO_SET = ("set it in code (materials.get(name, {field}=...)), in a TOML material file "
               "({key} = ...) or on the command line")


@functools.cache
def table2_defaults() -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """Table 2: the default (n, αn, βn) of Eq. 16, n ascending."""
    rows = data.read_table(2)
    return (tuple(float(r["n"]) for r in rows), tuple(float(r["alpha_n"]) for r in rows),
            tuple(float(r["beta_n"]) for r in rows))


@dataclass(frozen=True)
class Material:
    """A particle material: elastic properties and Tavares (2022) breakage parameters.

    All values in SI units (see the module docstring for the table of fields);
    ``A`` is a fraction (Table 4 prints it in %), ``kappa`` is in the paper's
    kg/(mm·J) so that ξ[%] = κ·d[mm]·eEk (Eq. 15 read as in docs/model.md).
    ``sources`` maps each field that has a value to where the value came
    from; fields given in code without a source are recorded as ``"user"``.
    """

    name: str
    density: float | None = None
    young_modulus: float | None = None
    poisson_ratio: float | None = None
    E_inf: float | None = None
    d0: float | None = None
    phi: float | None = None
    sigma: float | None = None
    Emax_over_E50: float | None = None
    gamma: float | None = None
    A: float | None = None
    b_prime: float | None = None
    k: float | str | None = None     # a number or K_CONSISTENT
    kappa: float | None = None
    dA: float | None = None
    lambda_: float | None = None
    D_star: float | None = None
    eta: float | None = None
    tn_n: tuple[float, ...] | None = None
    tn_alpha: tuple[float, ...] | None = None
    tn_beta: tuple[float, ...] | None = None
    sources: Mapping[str, str] = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise MaterialError(f"material name must be a non-empty string, got {self.name!r}")
        sources = dict(self.sources)
        unknown = set(sources) - set(VALUE_FIELDS)
        if unknown:
            raise MaterialError(f"material {self.name!r}: sources for unknown fields {sorted(unknown)}")
        # Defaults, each recorded as such.
        defaults = {"Emax_over_E50": (math.inf, DEFAULT_SOURCE_EMAX),
                    "k": (K_CONSISTENT, DEFAULT_SOURCE_K)}
        for name, (value, source) in defaults.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
                sources[name] = source
        if self.tn_n is None and self.tn_alpha is None and self.tn_beta is None:
            n, alpha, beta = table2_defaults()
            for name, value in zip(TN_FIELDS, (n, alpha, beta)):
                object.__setattr__(self, name, value)
                sources[name] = DEFAULT_SOURCE_TN
        problems = []
        for name, info in FIELDS.items():
            value = getattr(self, name)
            if value is None:
                sources.pop(name, None)
                continue
            if name == "k" and value == K_CONSISTENT:
                sources.setdefault(name, "user")
                continue
            problem = _check_number(value, info)
            if name == "k" and problem:
                problem += f" (or \"{K_CONSISTENT}\")"
            if problem:
                problems.append(f"{name} ({info.description}): {problem}")
            else:
                object.__setattr__(self, name, float(value))
            sources.setdefault(name, "user")
        problems += self._check_tn(sources)
        if problems:
            raise MaterialError(f"material {self.name!r}: " + "; ".join(problems))
        object.__setattr__(self, "sources", types.MappingProxyType(sources))

    def _check_tn(self, sources: dict) -> list[str]:
        values = [getattr(self, name) for name in TN_FIELDS]
        if all(v is None for v in values):
            return []
        if any(v is None for v in values):
            return ["tn_n, tn_alpha and tn_beta (Eq. 16) must be given together"]
        try:
            values = [tuple(float(x) for x in v) for v in values]
        except (TypeError, ValueError):
            return ["tn_n, tn_alpha and tn_beta (Eq. 16) must be lists of numbers"]
        n, alpha, beta = values
        if not (len(n) == len(alpha) == len(beta)) or len(n) == 0:
            return [f"tn_n, tn_alpha, tn_beta (Eq. 16) must have the same, non-zero length; "
                    f"got {len(n)}, {len(alpha)}, {len(beta)}"]
        problems = []
        if any(not (x > 1.0) or not math.isfinite(x) for x in n):
            problems.append(f"tn_n (Eq. 16 n values) must be finite and > 1, got {list(n)}")
        if any(b <= a for a, b in zip(n, n[1:])):
            problems.append(f"tn_n (Eq. 16 n values) must increase strictly, got {list(n)}")
        if 10.0 in n:
            problems.append("tn_n must not contain 10: t10 itself is the variable of Eq. 16")
        for name, v in (("tn_alpha", alpha), ("tn_beta", beta)):
            if any(not (x > 0.0) or not math.isfinite(x) for x in v):
                problems.append(f"{name} (Eq. 16) must be finite and > 0, got {list(v)}")
        for name, v in zip(TN_FIELDS, values):
            object.__setattr__(self, name, v)
            sources.setdefault(name, "user")
        return problems

    # -- access -----------------------------------------------------------------
    def require(self, *fields: str):
        """The values of ``fields``, or a :class:`MaterialError` naming each missing one.

        Returns a single value for one field, a tuple for several.
        """
        missing, values = [], []
        for name in fields:
            if name not in VALUE_FIELDS:
                raise MaterialError(f"unknown material field {name!r}; fields are {list(VALUE_FIELDS)}")
            value = getattr(self, name)
            if value is None:
                info = FIELDS[name]
                missing.append(f"{name} ({info.description}, in {info.display_unit or 'no unit'}; "
                               + _HOW_TO_SET.format(field=name, key=info.key) + ")")
            values.append(value)
        if missing:
            raise MaterialError(f"material {self.name!r} has no value for " + "; ".join(missing))
        return values[0] if len(values) == 1 else tuple(values)

    def provenance(self, field_name: str) -> str:
        """Where the value of ``field_name`` came from (``"missing"`` if it has none)."""
        if field_name not in VALUE_FIELDS:
            raise MaterialError(f"unknown material field {field_name!r}; fields are {list(VALUE_FIELDS)}")
        return self.sources.get(field_name, "missing")

    def with_values(self, source: str = "user", **values) -> "Material":
        """A copy with ``values`` (SI field names) replaced, recorded as ``source``.

        ``name=`` renames the copy.  A value of ``None`` removes it.
        """
        name = values.pop("name", self.name)
        unknown = set(values) - set(VALUE_FIELDS)
        if unknown:
            raise MaterialError(_unknown_message(f"material {self.name!r}: unknown field", unknown,
                                                 VALUE_FIELDS))
        sources = dict(self.sources)
        for key, value in values.items():
            if value is None:
                sources.pop(key, None)
            else:
                sources[key] = source
        return dataclasses.replace(self, name=name, sources=sources, **values)

    def describe(self) -> list[tuple[str, str, str]]:
        """(field, value in display units, source) for every field that has a value."""
        lines = []
        for name, info in FIELDS.items():
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, str):
                lines.append((name, value, self.provenance(name)))
                continue
            shown = value * info.per_si
            text = f"{shown:.6g}" + (f" {info.display_unit}" if info.display_unit else "")
            lines.append((name, text, self.provenance(name)))
        if self.tn_n is not None:
            text = ", ".join(f"n={n:g}: {a:g}/{b:g}" for n, a, b in
                             zip(self.tn_n, self.tn_alpha, self.tn_beta))
            lines.append(("tn (αn/βn)", text, self.provenance("tn_n")))
        return lines


def _check_number(value: Any, info: FieldInfo) -> str | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"expected a number, got {value!r}"
    value = float(value)
    if math.isnan(value):
        return "expected a number, got NaN"
    if math.isinf(value) and not (info.allow_inf and value > 0):
        return f"expected a finite number, got {value!r}"
    low_ok = value >= info.lower if info.lower_inclusive else value > info.lower
    if not low_ok or value > info.upper:
        low = "≥" if info.lower_inclusive else ">"
        bound = f"{low} {info.lower * info.per_si:g}"
        if math.isfinite(info.upper):
            bound += f" and ≤ {info.upper * info.per_si:g}"
        shown = value * info.per_si
        return f"expected {bound} {info.display_unit}".rstrip() + f", got {shown:g}"
    return None


def _normalise(name: str) -> str:
    """Case-, accent- and space-insensitive form of a material name."""
    text = unicodedata.normalize("NFKD", name)
    text = "".join(c for c in text if not unicodedata.combining(c))
    return " ".join(text.casefold().split())


def _unknown_message(what: str, names, choices) -> str:
    parts = []
    for name in sorted(names):
        close = difflib.get_close_matches(name, list(choices), n=1)
        parts.append(f"{name!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    return f"{what} " + ", ".join(parts)


# -- the library of the paper's materials ------------------------------------------
def _float_or_none(text: str) -> float | None:
    text = text.strip()
    return float(text) if text else None


@functools.cache
def _library() -> dict[str, Material]:
    """Every material of Tables 1, 3 and 4, joined by name, plus the Fig. 17 values."""
    values: dict[str, dict[str, Any]] = {}
    sources: dict[str, dict[str, str]] = {}

    def put(name, field_name, value, source):
        if value is None:
            return
        values.setdefault(name, {})[field_name] = value
        sources.setdefault(name, {})[field_name] = source

    for row in data.read_table(1):
        name, src = row["name"], row["source"]
        values.setdefault(name, {})
        sg = _float_or_none(row["specific_gravity"])
        if sg is not None:
            put(name, "density", sg * 1000.0,
                f"{src} (specific gravity {row['specific_gravity']} × 1000 kg/m³)")
        put(name, "E_inf", _float_or_none(row["E_inf_J_kg"]), src)
        put(name, "d0", float(row["d0_mm"]) / 1000.0, src)
        put(name, "phi", float(row["phi"]), src)
    for row in data.read_table(3):
        name, src = row["name"], row["source"]
        values.setdefault(name, {})
        put(name, "D_star", float(row["D_star_mm"]) / 1000.0, src)
        put(name, "eta", float(row["eta"]), src)
    for row in data.read_table(4):
        name, src = row["name"], row["source"]
        values.setdefault(name, {})
        put(name, "A", float(row["A_percent"]) / 100.0, src)
        put(name, "b_prime", float(row["b_prime"]), src)
    # The Fig. 17 case completes Pedra Sul granulite (sigma, kappa; dA and lambda assumed).
    fig17 = data.read_fig17_case()
    name = fig17["case"]["material"]
    file_values, file_sources = _parse_keys(fig17["material"], where=f"breakdem/data/{data.FIG17_FILE}")
    for key, value in file_values.items():
        put(name, key, value, file_sources.get(key, fig17["case"]["source"]))
    return {name: Material(name=name, sources=sources.get(name, {}), **fields)
            for name, fields in values.items()}


def list_materials() -> list[str]:
    """Names of the materials of the paper's tables, sorted."""
    return sorted(_library(), key=_normalise)


def get(name: str, source: str = "user", **overrides) -> Material:
    """The library material called ``name`` (case and accents ignored), with overrides.

    ``overrides`` are SI field values (``young_modulus=70e9``...), recorded with
    provenance ``source``.  An unknown name raises :class:`MaterialError` with
    the closest names.
    """
    if not isinstance(name, str):
        raise MaterialError(f"material name must be a string, got {name!r}")
    library = _library()
    by_key = {_normalise(n): n for n in library}
    key = _normalise(name)
    if key not in by_key:
        close = difflib.get_close_matches(key, list(by_key), n=3, cutoff=0.6)
        hint = (" did you mean " + " or ".join(repr(by_key[c]) for c in close) + "?") if close else ""
        raise MaterialError(f"unknown material {name!r};{hint} "
                            f"(breakdem.materials.list_materials() or `breakdem model --list-materials` "
                            f"lists the {len(library)} materials of Tavares 2022)")
    material = library[by_key[key]]
    return material.with_values(source=source, **overrides) if overrides else material


def fig17_case() -> dict:
    """The Fig. 17 case: ``material`` (ready Material), ``size_class_m`` (upper, lower),
    ``specific_energies_J_kg`` and ``source``."""
    case = data.read_fig17_case()["case"]
    upper, lower = case["size_class_mm"]
    return {"material": get(case["material"]), "size_class_m": (upper / 1000.0, lower / 1000.0),
            "specific_energies_J_kg": tuple(case["specific_energies_J_kg"]), "source": case["source"]}


# -- files and mappings --------------------------------------------------------------
def _parse_keys(mapping: Mapping[str, Any], where: str) -> tuple[dict, dict]:
    """Unit-carrying keys → (SI field values, field sources); sources from a ``sources`` table."""
    problems, values, sources = [], {}, {}
    key_sources = mapping.get("sources", {})
    if not isinstance(key_sources, Mapping):
        problems.append("sources: expected a table of key = \"where the value came from\"")
        key_sources = {}
    allowed = set(KEY_TO_FIELD) | {"name", "base", "sources"}
    for key, value in mapping.items():
        if key in ("name", "base", "sources"):
            continue
        if key not in KEY_TO_FIELD:
            problems.append(_unknown_message("unknown key", [key], allowed))
            continue
        field_name = KEY_TO_FIELD[key]
        if field_name in TN_FIELDS:
            if not isinstance(value, list):
                problems.append(f"{key}: expected a list of numbers, got {value!r}")
                continue
            values[field_name] = tuple(value)
        else:
            info = FIELDS[field_name]
            if field_name == "k" and value == K_CONSISTENT:
                values[field_name] = value
                sources[field_name] = key_sources.get(key, where)
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                also = f' or "{K_CONSISTENT}"' if field_name == "k" else ""
                problems.append(f"{key} ({info.description}): expected a number{also}, got {value!r}")
                continue
            values[field_name] = float(value) / info.per_si
        sources[field_name] = key_sources.get(key, where)
    for key in key_sources:
        if key not in KEY_TO_FIELD:
            problems.append(_unknown_message("sources: unknown key", [key], KEY_TO_FIELD))
    if problems:
        raise MaterialError(f"{where}: " + "; ".join(problems))
    return values, sources


def from_mapping(mapping: Mapping[str, Any], source: str = "user") -> Material:
    """A Material from a mapping with unit-carrying keys (the TOML file format).

    ``base = "<library name>"`` starts from that library material; ``name``
    names the result (defaults to ``base``).  Each value's provenance is
    ``source`` unless the mapping's ``sources`` table says otherwise.
    """
    if not isinstance(mapping, Mapping):
        raise MaterialError(f"{source}: a material must be a table of keys, got {type(mapping).__name__}")
    values, sources = _parse_keys(mapping, where=source)
    base = mapping.get("base")
    name = mapping.get("name", base)
    if name is None:
        raise MaterialError(f"{source}: missing key 'name' (or 'base', a library material to start from)")
    if not isinstance(name, str):
        raise MaterialError(f"{source}: name: expected a string, got {name!r}")
    if base is not None:
        material = get(base).with_values(name=name)
        for field_name, value in values.items():
            material = material.with_values(source=sources[field_name], **{field_name: value})
        return material
    return Material(name=name, sources=sources, **values)


def from_toml(path: str | pathlib.Path) -> Material:
    """A Material from a TOML file (top-level keys, or a ``[material]`` table)."""
    path = pathlib.Path(path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MaterialError(f"material file {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as error:
        raise MaterialError(f"material file {str(path)!r} is not valid TOML: {error}") from None
    table = document.get("material", document)
    return from_mapping(table, source=f"file {path}")
