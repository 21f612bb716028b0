"""Checks a parsed scene file against the schema and reports every problem at once.

The walk is driven by :mod:`breakdem.scene.schema`: for each table it
reports unknown keys (with a close match from ``difflib``), missing required
keys, wrong types, values out of range or not among the choices, and the
table's cross-key rules.  Then the checks that need the whole scene:
material names referred to but not defined, library rows that do not exist,
material or mesh files that are missing or unreadable, particle materials
without density or elastic constants.  Nothing here simulates or imports
Taichi.  Whether the values are physically plausible is
:mod:`breakdem.scene.plausibility`'s question.

Values are judged by :mod:`breakdem.scene.values`: an integer too large
for a float, or for 64 bits where an integer is expected, a string with a
NUL character, is a wrong value like any other; messages show values
shortened (:func:`~breakdem.scene.values.shown`).
"""

from __future__ import annotations

import copy
import difflib
import math
import pathlib
from typing import Any

from breakdem.geometry import mesh
from breakdem.materials import (
    DEM_BREAKAGE_FIELDS,
    SURFACE_BREAKAGE_FIELDS,
    MaterialError,
)
from breakdem.scene import material_source, schema
from breakdem.scene.errors import SceneProblem
from breakdem.scene.schema import Key, TableSpec
from breakdem.scene.values import (
    as_real,
    is_finite_real,
    is_int64,
    is_number,
    is_text,
    shown,
)

_MISSING = object()


class _Collector:
    def __init__(self, file: str):
        self.file = file
        self.problems: list[SceneProblem] = []

    def add(self, path: str, message: str) -> None:
        self.problems.append(SceneProblem(self.file, path, message))


def _suggest(word, options) -> str:
    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _number_words(value) -> str:
    """What a value that should be a number is, for a message."""
    if is_number(value) and as_real(value) is None:
        return f"an integer beyond the float range ({shown(value)})"
    return shown(value)


def _type_problem(key: Key, value) -> str | None:
    """Why ``value`` is not of ``key``'s type, or None (see breakdem.scene.values)."""
    t = key.type
    if t == schema.FLOAT:
        real = as_real(value)
        if real is None or math.isnan(real):
            return f"expected {key.expected()}, got {_number_words(value)}"
        if math.isinf(real) and key.maximum != schema.INF:
            return f"expected a finite number, got {shown(value)}"
    elif t == schema.INT:
        if not isinstance(value, int) or isinstance(value, bool):
            return f"expected {key.expected()}, got {shown(value)}"
        if not is_int64(value):
            return f"expected {key.expected()}, got {shown(value)}, beyond the 64-bit integer range"
    elif t == schema.BOOL:
        if not isinstance(value, bool):
            return f"expected true or false, got {shown(value)}"
    elif t in (schema.STR, schema.MATERIAL, schema.PATH, schema.MESH_FILE):
        if isinstance(value, str) and "\x00" in value:
            return f"expected {key.expected()} without NUL characters, got {shown(value)}"
        if not is_text(value):
            return (f"expected {key.expected()}" + ("" if key.choices else " (a non-empty string)")
                    + f", got {shown(value)}")
    elif t in (schema.VEC3, schema.DIRECTION):
        if not isinstance(value, list) or len(value) != 3 or not all(is_finite_real(v) for v in value):
            return f"expected a list of 3 finite numbers, got {shown(value)}"
        if t == schema.DIRECTION and all(v == 0 for v in value):
            return "expected a direction, got the zero vector"
    elif t == schema.FLOAT_LIST:
        if not isinstance(value, list) or not value or not all(is_finite_real(v) for v in value):
            return f"expected a non-empty list of finite numbers, got {shown(value)}"
    elif t == schema.SIZE_CLASSES:
        if not isinstance(value, list) or not value or not all(
                isinstance(v, list) and len(v) == 2 and all(is_finite_real(x) for x in v) for v in value):
            return f"expected a non-empty list of [upper, lower] pairs of finite numbers, got {shown(value)}"
        if any(upper <= lower for upper, lower in value):
            return f"expected every size class as [upper, lower] with upper > lower, got {shown(value)}"
    elif t == schema.STR_LIST:
        if not isinstance(value, list) or not all(isinstance(v, str) and "\x00" not in v for v in value):
            return f"expected a list of strings, got {shown(value)}"
    elif t == schema.MATERIAL_PAIR:
        if not isinstance(value, list) or len(value) != 2 or not all(is_text(v) for v in value):
            return f"expected a list of 2 material names, got {shown(value)}"
    elif t == schema.NUMBER_TABLE:
        if not isinstance(value, dict) or not all(
                as_real(v) is not None or (isinstance(v, list) and all(as_real(x) is not None for x in v))
                for v in value.values()):
            return f"expected a table of name = number (or list of numbers), got {shown(value)}"
    return None


def _range_problem(key: Key, value) -> str | None:
    """Why ``value`` (already of the right type) is out of range or not a choice, or None."""
    if key.choices and value not in key.choices:
        return f"expected one of {', '.join(repr(c) for c in key.choices)}, got {shown(value)}" + \
            _suggest(value, key.choices)
    if key.type in (schema.FLOAT, schema.INT):
        values = [value]
    elif key.type == schema.FLOAT_LIST:
        values = list(value)
    elif key.type == schema.SIZE_CLASSES:
        values = [x for pair in value for x in pair]
    else:
        return None
    for v in values:
        too_low = key.minimum is not None and (v <= key.minimum if key.exclusive_minimum
                                               else v < key.minimum)
        too_high = key.maximum is not None and v > key.maximum
        if too_low or too_high:
            return f"expected {key.expected()}, got {shown(v)}"
    return None


def _given(entry: dict, name: str) -> bool:
    """A key counts as given when present (booleans: when true)."""
    value = entry.get(name, _MISSING)
    if value is _MISSING:
        return False
    return value is not False


def _check_descending(filled, path, out, name):
    values = filled.get(name)
    if isinstance(values, list) and any(b >= a for a, b in zip(values, values[1:])):
        out.add(f"{path}.{name}", f"expected sieves from coarsest to finest (strictly "
                                  f"decreasing), got {shown(values)}")


def _check_fractions_of(filled, path, out, fractions, sieves):
    f = filled.get(fractions)
    s = filled.get(sieves)
    if not (isinstance(f, list) and isinstance(s, list)):
        return
    if len(f) != len(s) - 1:
        out.add(f"{path}.{fractions}", f"expected {len(s) - 1} mass fractions (one per class "
                                       f"between the {len(s)} sieves), got {len(f)}")
    elif abs(sum(f) - 1.0) > 1e-6:
        out.add(f"{path}.{fractions}", f"expected mass fractions summing to 1, got {sum(f):g}")


# Named cross-key checks used by TableSpec.checks / kind_rules["checks"]: "name:arg:arg".
# They see only the values that passed their own type and range checks (and the defaults).
CHECKS = {"descending": _check_descending, "fractions_of": _check_fractions_of}


def _check_entry(spec: TableSpec, entry: Any, path: str, out: _Collector) -> dict | None:
    """Check one table (or one entry of an array of tables); return it with defaults filled."""
    if not isinstance(entry, dict):
        out.add(path, f"expected a table, got {shown(entry)}")
        return None
    kind = None
    if spec.kinds:
        # the kind is checked as the key it is (a string among the kinds) before it chooses the keys
        kind_key = next(k for k in spec.keys if k.name == "kind")
        kind = entry.get("kind", _MISSING)
        if kind is _MISSING:
            out.add(f"{path}.kind", f"missing required value: {kind_key.expected()}")
            return None
        problem = _type_problem(kind_key, kind) or _range_problem(kind_key, kind)
        if problem:
            out.add(f"{path}.kind", problem)
            return None
    keys = {k.name: k for k in spec.keys_for(kind)}
    filled: dict[str, Any] = {}
    for name, value in entry.items():
        key = keys.get(name)
        if key is None:
            what = f"unknown key {name!r}" + (f" for kind {kind!r}" if kind else "")
            out.add(f"{path}.{name}", what + _suggest(name, keys))
            continue
        problem = _type_problem(key, value) or _range_problem(key, value)
        if problem:
            out.add(f"{path}.{name}", problem)
            continue
        filled[name] = value
    for key in keys.values():
        if key.name in entry:
            continue
        if key.required:
            out.add(f"{path}.{key.name}", f"missing required value: {key.expected()}")
        else:
            filled[key.name] = copy.deepcopy(key.default)
    for group in spec.rules_for(kind, "exactly_one_of"):
        count = sum(_given(entry, n) for n in group)
        if count != 1:
            out.add(f"{path}", f"expected exactly one of {', '.join(group)}, got "
                    + ("none" if count == 0 else ", ".join(n for n in group if _given(entry, n))))
    for group in spec.rules_for(kind, "at_least_one_of"):
        if not any(_given(entry, n) for n in group):
            out.add(f"{path}", f"expected at least one of {', '.join(group)} (set or true), got none")
    for group in spec.rules_for(kind, "at_most_one_of"):
        given = [n for n in group if _given(entry, n)]
        if len(given) > 1:
            out.add(f"{path}", f"expected at most one of {', '.join(group)}, got {', '.join(given)}")
    for a, b in spec.rules_for(kind, "less_than"):
        va, vb = filled.get(a), filled.get(b)
        if va is None or vb is None:
            continue
        pairs = zip(va, vb) if isinstance(va, list) else [(va, vb)]
        if not all(x < y for x, y in pairs):
            out.add(f"{path}.{b}", f"expected {b} greater than {a} (componentwise), got "
                                   f"{a} = {shown(va)}, {b} = {shown(vb)}")
    for check in spec.rules_for(kind, "checks"):
        name, *args = check.split(":")
        CHECKS[name](filled, path, out, *args)
    return filled


# what [campaign] makes in place of these tables
CAMPAIGN_MAKES = {"particles": "particles (one per cell)", "geometry": "anvil, strikers or target"}


def check_structure(raw: dict, file: str) -> tuple[list[SceneProblem], dict]:
    """Check every table of a parsed scene against the schema (no cross-table checks).

    Returns the problems and the scene with defaults filled (file units).
    """
    out = _Collector(file)
    filled: dict[str, Any] = {}
    for name in raw:
        if name not in schema.TABLES_BY_NAME:
            out.add(name, f"unknown table {name!r}" + _suggest(name, schema.TABLES_BY_NAME))
    for spec in schema.TABLES:
        value = raw.get(spec.name, _MISSING)
        if spec.name in CAMPAIGN_MAKES and "campaign" in raw:
            # a campaign places its own particles and devices (schema.CAMPAIGN)
            if value is not _MISSING:
                out.add(spec.name, f"a campaign scene has no [[{spec.name}]]: [campaign] places the "
                                   f"{CAMPAIGN_MAKES[spec.name]}; remove the [[{spec.name}]] entries")
            filled[spec.name] = []
            continue
        if value is _MISSING:
            if spec.required:
                out.add(spec.name, f"missing required {'[[' if spec.array else '['}{spec.name}"
                                   f"{']]' if spec.array else ']'} table: {spec.doc.split('.')[0]}")
            if spec.name == "campaign":
                filled[spec.name] = {}      # no campaign (its keys have no defaults to fill)
                continue
            filled[spec.name] = [] if spec.array else _check_entry(spec, {}, spec.name, _Collector(file))
            continue
        if spec.array:
            if not isinstance(value, list):
                out.add(spec.name, f"expected an array of tables [[{spec.name}]], got {shown(value)}")
                filled[spec.name] = []
                continue
            if spec.required and not value:
                out.add(spec.name, f"expected at least one [[{spec.name}]] entry, got none")
            filled[spec.name] = [_check_entry(spec, e, f"{spec.name}[{i}]", out)
                                 for i, e in enumerate(value)]
        else:
            filled[spec.name] = _check_entry(spec, value, spec.name, out)
    return out.problems, filled


def check_breakage_models(scene) -> list[SceneProblem]:
    """With breakage on, in a scene otherwise sound (a :class:`breakdem.scene.model.Scene`): some
    particle material breaks, and each that does has what the DEM coupling needs
    (breakdem.materials.DEM_BREAKAGE_FIELDS): found here rather than when a run builds it."""

    out = _Collector(scene.source_file)
    if not scene.breakage.enabled:
        return out.problems
    index = {name: i for i, name in enumerate(scene.materials)}
    used = scene.particle_materials()
    breakable = [name for name in used if scene.materials[name].model is not None]
    if not breakable:
        out.add("breakage.enabled", "breakage.enabled = true but no particle material has a breakage "
                                    "model (give the material a `table`, `file` or `breakage` parameters)")
    for name in breakable:
        material = scene.materials[name].model
        fields = DEM_BREAKAGE_FIELDS + (SURFACE_BREAKAGE_FIELDS if (material.kappa or 0.0) > 0.0 else ())
        try:
            material.require(*fields)
        except MaterialError as exc:
            out.add(f"materials[{index[name]}]", f"material {name!r} cannot break in the DEM: {exc}")
    return out.problems


def check_references(filled: dict, file: str, scene_dir: pathlib.Path) -> list[SceneProblem]:
    """Checks across tables: material names, library rows, files, meshes."""

    out = _Collector(file)
    seen = set()
    for i, entry in enumerate(filled.get("materials", [])):
        if entry and "name" in entry:
            if entry["name"] in seen:
                out.add(f"materials[{i}].name", f"material {entry['name']!r} is defined twice")
            seen.add(entry["name"])

    resolved = {}
    for i, entry in enumerate(filled.get("materials", [])):
        if not entry or "name" not in entry:
            continue
        try:
            resolved[entry["name"]] = material_source.resolve(entry, scene_dir)
        except material_source.MaterialSourceError as exc:
            out.add(f"materials[{i}].{exc.key}", str(exc))

    def check_material(path: str, name: str) -> None:
        if name not in seen:
            out.add(path, f"material {name!r} is not defined in [[materials]]"
                    + (_suggest(name, seen) or (f"; defined: {', '.join(map(repr, sorted(seen)))}" if seen else "")))

    for table in ("particles", "geometry"):
        for i, entry in enumerate(filled.get(table, [])):
            if entry and isinstance(entry.get("material"), str):
                check_material(f"{table}[{i}].material", entry["material"])
    campaign = filled.get("campaign") or {}
    for key in ("material", "device_material"):
        if isinstance(campaign.get(key), str):
            check_material(f"campaign.{key}", campaign[key])
    for i, entry in enumerate(filled.get("contacts", [])):
        if entry and isinstance(entry.get("materials"), list):
            for j, name in enumerate(entry["materials"]):
                check_material(f"contacts[{i}].materials[{j}]", name)

    # Particle materials must give what the DEM needs, finite.
    particle_materials = [(f"particles[{i}].material", entry.get("material"))
                          for i, entry in enumerate(filled.get("particles", [])) if entry]
    if campaign:
        particle_materials.append(("campaign.material", campaign.get("material")))
    for path, name in particle_materials:
        if name not in resolved:
            continue
        props = resolved[name]
        for prop, unit_key in (("density", "density_kg_m3"), ("young_modulus", "young_modulus_Pa"),
                               ("poisson_ratio", "poisson_ratio")):
            value = getattr(props, prop)
            if value is None:
                out.add(path, f"material {name!r} has no {unit_key}: particles need it "
                              f"(set it in its [[materials]] entry)")
            elif not math.isfinite(value):
                out.add(path, f"material {name!r} has {unit_key} = {value}: particles need "
                              "a finite value (only walls may be rigid)")
    if campaign and campaign.get("device_material") in resolved:
        props = resolved[campaign["device_material"]]
        for prop in ("young_modulus", "poisson_ratio"):
            if getattr(props, prop) is None:
                out.add("campaign.device_material", f"material {campaign['device_material']!r} has no "
                        f"{prop}: walls need it (young_modulus_Pa = inf for a rigid wall)")
    if campaign:
        _check_campaign(campaign, filled, out)

    for i, entry in enumerate(filled.get("geometry", [])):
        if entry and entry.get("kind") == "mesh" and isinstance(entry.get("file"), str):
            scale = entry.get("scale") if isinstance(entry.get("scale"), (int, float)) else 1.0
            problem = _mesh_problem(scene_dir / entry["file"], scale)
            if problem:
                out.add(f"geometry[{i}].file", problem)
        if entry and isinstance(entry.get("material"), str) and entry["material"] in resolved:
            props = resolved[entry["material"]]
            for prop in ("young_modulus", "poisson_ratio"):
                if getattr(props, prop) is None:
                    out.add(f"geometry[{i}].material", f"material {entry['material']!r} has no "
                            f"{prop}: walls need it (young_modulus_Pa = inf for a rigid wall)")

    strikers = [i for i, e in enumerate(filled.get("geometry", [])) if e and e.get("kind") == "striker"]
    if len(strikers) > 1:
        out.add(f"geometry[{strikers[1]}].kind", "expected at most one striker per scene")
    gravity = (filled.get("simulation") or {}).get("gravity_m_s2")
    if strikers and isinstance(gravity, list) and len(gravity) == 3 and not gravity[2] < 0:
        out.add("simulation.gravity_m_s2", f"a drop-weight striker falls along -z: expected a "
                                           f"negative z component, got {shown(gravity)}")
    return out.problems


def _check_campaign(campaign: dict, filled: dict, out: _Collector) -> None:
    """What a campaign's test needs: a drop weight a striker mass and gravity along −z; an impact
    test one impact (a projected particle is not shot again)."""
    test = campaign.get("test")
    if test == "drop_weight":
        if campaign.get("striker_mass_kg") is None:
            out.add("campaign.striker_mass_kg", "missing required value for test = 'drop_weight': "
                                                "the mass of each drop weight [kg]")
        gravity = (filled.get("simulation") or {}).get("gravity_m_s2")
        if isinstance(gravity, list) and len(gravity) == 3 and not gravity[2] < 0:
            out.add("simulation.gravity_m_s2", f"a drop-weight striker falls along -z: expected a "
                                               f"negative z component, got {shown(gravity)}")
    elif test == "impact":
        if campaign.get("striker_mass_kg") is not None:
            out.add("campaign.striker_mass_kg", "an impact test has no striker (test = 'impact')")
        if (campaign.get("impacts") or 1) != 1:
            out.add("campaign.impacts", "expected 1 for test = 'impact' (repeated impacts are "
                                        "drop-weight tests here), got " + shown(campaign.get("impacts")))
    if not (filled.get("breakage") or {}).get("enabled"):
        out.add("breakage.enabled", "a campaign measures breakage (eEk, E, t10 per test): expected "
                                    "breakage.enabled = true")
    stop = filled.get("stop") or {}
    if test == "impact" and stop.get("until_striker_rebound"):
        out.add("stop.until_striker_rebound", "an impact test has no striker (test = 'impact'): "
                                              "stop it with duration_s or until_rest")


def _mesh_problem(path: pathlib.Path, scale: float = 1.0) -> str | None:
    """Why ``path`` is not a usable triangle surface (breakdem.geometry.mesh.load_mesh), or None."""

    if not path.is_file():
        return f"mesh file {str(path)!r} does not exist"
    try:
        mesh.load_mesh(path, scale=scale)
    except mesh.MeshError as exc:
        return f"mesh file cannot be used: {exc}"
    return None
