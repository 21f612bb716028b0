"""Checks a parsed scene file against the schema and reports every problem at once.

The walk is driven by :mod:`breakdem.scene.schema`: for each table it
reports unknown keys (with a close match from ``difflib``), missing required
keys, wrong types, values out of range or not among the choices, and the
table's cross-key rules.  Then the checks that need the whole scene:
material names referred to but not defined, library rows that do not exist,
material or mesh files that are missing or unreadable, particle materials
without density or elastic constants.  Nothing here simulates or imports
Taichi.
"""

from __future__ import annotations

import copy
import difflib
import math
import pathlib
from typing import Any

from breakdem.scene import schema
from breakdem.scene.errors import SceneProblem
from breakdem.scene.schema import Key, TableSpec

_MISSING = object()


class _Collector:
    def __init__(self, file: str):
        self.file = file
        self.problems: list[SceneProblem] = []

    def add(self, path: str, message: str) -> None:
        self.problems.append(SceneProblem(self.file, path, message))


def _suggest(word: str, options) -> str:
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _type_problem(key: Key, value) -> str | None:
    """Why ``value`` is not of ``key``'s type, or None."""
    t = key.type
    if t == schema.FLOAT:
        if not _is_number(value) or math.isnan(value):
            return f"expected {key.expected()}, got {value!r}"
        if math.isinf(value) and key.maximum != schema.INF:
            return f"expected a finite number, got {value!r}"
    elif t == schema.INT:
        if not isinstance(value, int) or isinstance(value, bool):
            return f"expected {key.expected()}, got {value!r}"
    elif t == schema.BOOL:
        if not isinstance(value, bool):
            return f"expected true or false, got {value!r}"
    elif t in (schema.STR, schema.MATERIAL, schema.PATH, schema.MESH_FILE):
        if not isinstance(value, str) or not value:
            return f"expected {key.expected()} (a non-empty string), got {value!r}"
    elif t in (schema.VEC3, schema.DIRECTION):
        if (not isinstance(value, list) or len(value) != 3
                or not all(_is_number(v) and math.isfinite(v) for v in value)):
            return f"expected a list of 3 finite numbers, got {value!r}"
        if t == schema.DIRECTION and all(v == 0 for v in value):
            return "expected a direction, got the zero vector"
    elif t == schema.FLOAT_LIST:
        if (not isinstance(value, list) or not value
                or not all(_is_number(v) and math.isfinite(v) for v in value)):
            return f"expected a non-empty list of finite numbers, got {value!r}"
    elif t == schema.STR_LIST:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            return f"expected a list of strings, got {value!r}"
    elif t == schema.MATERIAL_PAIR:
        if (not isinstance(value, list) or len(value) != 2
                or not all(isinstance(v, str) and v for v in value)):
            return f"expected a list of 2 material names, got {value!r}"
    elif t == schema.NUMBER_TABLE:
        if not isinstance(value, dict) or not all(
                _is_number(v) or (isinstance(v, list) and all(_is_number(x) for x in v))
                for v in value.values()):
            return f"expected a table of name = number (or list of numbers), got {value!r}"
    return None


def _range_problem(key: Key, value) -> str | None:
    """Why ``value`` (already of the right type) is out of range or not a choice, or None."""
    if key.choices and value not in key.choices:
        return f"expected one of {', '.join(repr(c) for c in key.choices)}, got {value!r}" + \
            _suggest(str(value), key.choices)
    if key.type in (schema.FLOAT, schema.INT):
        values = [value]
    elif key.type == schema.FLOAT_LIST:
        values = list(value)
    else:
        return None
    for v in values:
        too_low = key.minimum is not None and (v <= key.minimum if key.exclusive_minimum
                                               else v < key.minimum)
        too_high = key.maximum is not None and v > key.maximum
        if too_low or too_high:
            return f"expected {key.expected()}, got {v!r}"
    return None


def _given(entry: dict, name: str) -> bool:
    """A key counts as given when present (booleans: when true)."""
    value = entry.get(name, _MISSING)
    if value is _MISSING:
        return False
    return value is not False


def _check_descending(entry, path, out, name):
    values = entry.get(name)
    if isinstance(values, list) and all(_is_number(v) for v in values):
        if any(b >= a for a, b in zip(values, values[1:])):
            out.add(f"{path}.{name}", f"expected sieves from coarsest to finest (strictly "
                                      f"decreasing), got {values!r}")


def _check_fractions_of(entry, path, out, fractions, sieves):
    f = entry.get(fractions)
    s = entry.get(sieves)
    if not (isinstance(f, list) and isinstance(s, list) and all(_is_number(v) for v in f)):
        return
    if len(f) != len(s) - 1:
        out.add(f"{path}.{fractions}", f"expected {len(s) - 1} mass fractions (one per class "
                                       f"between the {len(s)} sieves), got {len(f)}")
    elif abs(sum(f) - 1.0) > 1e-6:
        out.add(f"{path}.{fractions}", f"expected mass fractions summing to 1, got {sum(f):g}")


# Named cross-key checks used by TableSpec.checks / kind_rules["checks"]: "name:arg:arg".
CHECKS = {"descending": _check_descending, "fractions_of": _check_fractions_of}


def _check_entry(spec: TableSpec, entry: Any, path: str, out: _Collector) -> dict | None:
    """Check one table (or one entry of an array of tables); return it with defaults filled."""
    if not isinstance(entry, dict):
        out.add(path, f"expected a table, got {entry!r}")
        return None
    kind = None
    if spec.kinds:
        kind = entry.get("kind", _MISSING)
        choices = tuple(spec.kinds)
        if kind is _MISSING:
            out.add(f"{path}.kind", f"missing required value: one of {', '.join(map(repr, choices))}")
            return None
        if kind not in spec.kinds:
            out.add(f"{path}.kind", f"expected one of {', '.join(map(repr, choices))}, got {kind!r}"
                    + _suggest(str(kind), choices))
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
                                   f"{a} = {va!r}, {b} = {vb!r}")
    for check in spec.rules_for(kind, "checks"):
        name, *args = check.split(":")
        CHECKS[name](entry, path, out, *args)
    return filled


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
        if value is _MISSING:
            if spec.required:
                out.add(spec.name, f"missing required {'[[' if spec.array else '['}{spec.name}"
                                   f"{']]' if spec.array else ']'} table: {spec.doc.split('.')[0]}")
            filled[spec.name] = [] if spec.array else _check_entry(spec, {}, spec.name, _Collector(file))
            continue
        if spec.array:
            if not isinstance(value, list):
                out.add(spec.name, f"expected an array of tables [[{spec.name}]], got {value!r}")
                filled[spec.name] = []
                continue
            filled[spec.name] = [_check_entry(spec, e, f"{spec.name}[{i}]", out)
                                 for i, e in enumerate(value)]
        else:
            filled[spec.name] = _check_entry(spec, value, spec.name, out)
    return out.problems, filled


def check_references(filled: dict, file: str, scene_dir: pathlib.Path) -> list[SceneProblem]:
    """Checks across tables: material names, library rows, files, meshes."""
    from breakdem.scene import material_source

    out = _Collector(file)
    materials = [m for m in filled.get("materials", []) if m]
    names = [m["name"] for m in materials if "name" in m]
    seen = set()
    for i, name in enumerate(names):
        if name in seen:
            out.add(f"materials[{i}].name", f"material {name!r} is defined twice")
        seen.add(name)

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
                    + (_suggest(name, seen) or (f"; defined: {', '.join(sorted(seen))}" if seen else "")))

    for table in ("particles", "geometry"):
        for i, entry in enumerate(filled.get(table, [])):
            if entry and isinstance(entry.get("material"), str):
                check_material(f"{table}[{i}].material", entry["material"])
    for i, entry in enumerate(filled.get("contacts", [])):
        if entry and isinstance(entry.get("materials"), list):
            for j, name in enumerate(entry["materials"]):
                check_material(f"contacts[{i}].materials[{j}]", name)

    # Particle materials must give what the DEM needs, finite.
    for i, entry in enumerate(filled.get("particles", [])):
        if not entry or entry.get("material") not in resolved:
            continue
        props = resolved[entry["material"]]
        for prop, unit_key in (("density", "density_kg_m3"), ("young_modulus", "young_modulus_Pa"),
                               ("poisson_ratio", "poisson_ratio")):
            value = getattr(props, prop)
            if value is None:
                out.add(f"particles[{i}].material",
                        f"material {entry['material']!r} has no {unit_key}: particles need it "
                        f"(set it in its [[materials]] entry)")
            elif not math.isfinite(value):
                out.add(f"particles[{i}].material",
                        f"material {entry['material']!r} has {unit_key} = {value}: particles need "
                        "a finite value (only walls may be rigid)")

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
                                           f"negative z component, got {gravity!r}")
    return out.problems


def _mesh_problem(path: pathlib.Path, scale: float = 1.0) -> str | None:
    """Why ``path`` is not a usable triangle surface (breakdem.mesh.load_mesh), or None."""
    from breakdem import mesh

    if not path.is_file():
        return f"mesh file {str(path)!r} does not exist"
    try:
        mesh.load_mesh(path, scale=scale)
    except mesh.MeshError as exc:
        return f"mesh file cannot be used: {exc}"
    return None
