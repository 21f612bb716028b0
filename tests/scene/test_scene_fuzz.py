"""Property: whatever the input, a scene loads, or it is refused with the project's SceneError.

The bundled scenes are mutated (keys deleted and added, values replaced by
other types, huge and non-finite numbers, integers no float holds, unicode
and NUL strings, nested garbage lists and tables; their TOML text cut,
doubled and spliced; bad ``--set`` key paths and values; garbage material
and mesh files), and every exception other than SceneError fails the test,
as does a SceneError whose problems are not ``file: key path: message``.
The particles of mutated small scenes are placed and checked too
(breakdem.scene.plausibility), with fewer examples: placement is the slow
part.  In all 11 000 examples, deterministic (``derandomize``), about a
minute and a half on one core (scenes/README.md, "What validation checks").
"""

import copy
import datetime
import json
import math
import re
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from breakdem import materials
from breakdem.scene import SceneError, SceneProblem, apply_overrides, load_scene, plausibility, scene_from_dict
from breakdem.scene import schema
from breakdem.scene.loading import key_path_text
from support.paths import REPO

ROOT = REPO
SCENES = sorted((ROOT / "scenes").glob("*.toml"))
RAW = {path.stem: tomllib.loads(path.read_text()) for path in SCENES}
MESHES = ROOT / "scenes" / "meshes"


def _fuzz_settings(examples):
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])


# -- values -------------------------------------------------------------------------------------
_KEYS = sorted({t.name for t in schema.TABLES} | {k.name for t in schema.TABLES for k in t.keys}
               | {k.name for t in schema.TABLES for _, keys in t.kinds.values() for k in keys})
_WORDS = sorted(set(_KEYS) | {kind for t in schema.TABLES for kind in t.kinds}
                | {c for t in schema.TABLES for k in t.keys for c in k.choices}
                | {"granulite", "steel", "glass", "Pedra Sul granulite", "meshes/box_100mm.stl"})
_DEEP = [[[]]]
for _ in range(150):
    _DEEP = [_DEEP]

HUGE_INTS = st.integers(min_value=2 ** 63, max_value=10 ** 400) | st.integers(min_value=-10 ** 400,
                                                                               max_value=-2 ** 63)
NUMBERS = st.one_of(
    st.floats(), HUGE_INTS, st.integers(min_value=-5, max_value=10 ** 6),
    st.sampled_from([0, -1, 1, 1e308, -1e308, 5e-324, math.inf, -math.inf, math.nan, 2 ** 63, 10 ** 400]))
# characters for strings: ASCII, accents, symbols, an astral one, controls and TOML's punctuation
# (a fixed alphabet: hypothesis's full unicode table takes seconds to build in every fresh process)
_CHARACTERS = list("az_09 -é☃𝄞\x00\n\t\\\"'=#{},") + ["\x7f", "\u200b", "\ufeff"]
TEXTS = st.one_of(st.text(st.sampled_from(_CHARACTERS + [".", "[", "]"]), max_size=12), st.sampled_from(_WORDS),
                  st.sampled_from(["", "\x00", "é☃𝄞", "a\nb", "../../x", "x" * 500]))
# keys: no dots or brackets (they would make the key path of a message ambiguous), not empty
KEY_TEXTS = st.sampled_from(_KEYS) | st.text(st.sampled_from(_CHARACTERS), min_size=1, max_size=8)
SCALARS = st.one_of(NUMBERS, TEXTS, st.booleans(), st.dates(), st.datetimes(), st.times(),
                    st.builds(copy.deepcopy, st.just(_DEEP)))   # (a fresh copy: mutations go into it)
GARBAGE = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(KEY_TEXTS, inner, max_size=3), max_leaves=8)


def _toml_literal(value) -> str:
    """A TOML value for ``value`` (dates, strings, numbers, arrays, inline tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (datetime.date, datetime.time)):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(_toml_literal(v) for v in value) + "]"
    return "{ " + ", ".join(f"{json.dumps(str(k))} = {_toml_literal(v)}" for k, v in value.items()) + " }"


# -- checking the outcome -----------------------------------------------------------------------
_KEY_PATH = re.compile(r"[^.\[\]]+(\[\d+\])*(\.[^.\[\]]+(\[\d+\])*)*")


def _check_refusal(error: SceneError, files, roots=None) -> None:
    """A SceneError must list problems of the form ``file: key path: message``, the key path
    starting at a table of the schema or at one of ``roots`` (the tables of the file, if known)."""
    assert error.problems, "a SceneError without problems"
    known = None if roots is None else {t.name for t in schema.TABLES} | set(roots)
    for problem in error.problems:
        assert isinstance(problem, SceneProblem)
        assert problem.file in files, str(problem)
        assert isinstance(problem.message, str) and problem.message.strip(), str(problem)
        assert "\n" not in problem.message, str(problem)
        if problem.path:
            assert _KEY_PATH.fullmatch(problem.path), str(problem)
            if known is not None and problem.file != "--set":
                assert re.split(r"[.\[]", problem.path)[0] in known, str(problem)
            assert str(problem) == f"{problem.file}: {problem.path}: {problem.message}"
        else:
            assert str(problem) == f"{problem.file}: {problem.message}"
    str(error)


def _outcome(load, files, roots=None):
    """Run ``load()``; pass if it returns or refuses properly, fail on anything else."""
    try:
        return load()
    except SceneError as error:
        _check_refusal(error, files, roots)
    return None


# -- mutating a scene dict ----------------------------------------------------------------------

def _places(node, path=(), depth=6):
    """The paths of a dict/list tree down to ``depth`` levels, the root excluded."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    if len(path) >= depth:
        return
    for key, value in items:
        yield path + (key,)
        yield from _places(value, path + (key,), depth)


def _at(node, path):
    for step in path:
        node = node[step]
    return node


@st.composite
def mutated_scenes(draw, values=GARBAGE, max_steps=4):
    name = draw(st.sampled_from(sorted(RAW)))
    raw = copy.deepcopy(RAW[name])
    for _ in range(draw(st.integers(min_value=1, max_value=max_steps))):
        places = list(_places(raw))
        path = draw(st.sampled_from(places))
        parent, last = _at(raw, path[:-1]), path[-1]
        action = draw(st.sampled_from(["delete", "replace", "replace", "wrap", "unwrap", "add", "kind"]))
        if action == "delete":
            del parent[last]
        elif action == "replace":
            parent[last] = draw(values)
        elif action == "wrap":
            parent[last] = draw(st.sampled_from([[parent[last]], {"x": parent[last]}]))
        elif action == "unwrap" and isinstance(parent[last], list) and parent[last]:
            parent[last] = parent[last][0]
        elif action == "add" and isinstance(parent[last], dict):
            parent[last][draw(KEY_TEXTS)] = draw(values)
        elif action == "kind" and isinstance(parent[last], dict):
            parent[last]["kind"] = draw(st.sampled_from(_WORDS))
    return name, raw


@_fuzz_settings(6000)
@given(mutated_scenes())
def test_mutated_scene_tables_load_or_are_refused(case):
    name, raw = case
    _outcome(lambda: scene_from_dict(raw, f"{name}.toml", ROOT / "scenes"), {f"{name}.toml"}, raw)


# -- --set overrides ----------------------------------------------------------------------------

@st.composite
def overrides(draw):
    name = draw(st.sampled_from(sorted(RAW)))
    real = [key_path_text(p) for p in _places(RAW[name])]
    key = draw(st.one_of(
        st.sampled_from(real),
        st.tuples(st.sampled_from(real), st.sampled_from(["[0]", "[7]", ".x", "..y", "[", "]"])).map("".join),
        st.sampled_from(["particles[0][0]", "particles.x", "scene.name.x", "[0]", "", " ", "a b",
                         "particles[99999999999999999999]", "particles[-1].radius_m"]),
        st.text(st.sampled_from(_CHARACTERS + [".", "[", "]"]), max_size=15)))
    value = draw(st.one_of(GARBAGE.map(_toml_literal), st.text(st.sampled_from(_CHARACTERS), max_size=20),
                           st.sampled_from(["1" + "0" * 400, "1" + "0" * 5000, "[" * 700, "{a=", "1\nv = 2"])))
    separator = draw(st.sampled_from(["=", " = ", "", "=="]))
    return name, [key + separator + value], draw(st.booleans())


@_fuzz_settings(2000)
@given(overrides())
def test_set_overrides_apply_or_are_refused(case):
    name, texts, small = case
    path = ROOT / "scenes" / f"{name}.toml"
    roots = set(RAW[name]) | {re.split(r"[.\[=]", texts[0])[0].strip()}   # (an override may add a table)
    _outcome(lambda: load_scene(path, texts, small=small), {str(path), "--set"}, roots)


# -- TOML text ----------------------------------------------------------------------------------
SNIPPETS = ["[", "]", "=", '"', "'", "\n", "{", "}", ",", ".", "#", "-", "inf", "nan", "1e999",
            "1" + "0" * 400, "1" + "0" * 5000, "[" * 700, "\x00", "é", "\t", "[scene]\n",
            "[[particles]]\n", "kind = 1\n", "x = 1\n"]


@st.composite
def mutated_texts(draw):
    name = draw(st.sampled_from(sorted(RAW)))
    text = (ROOT / "scenes" / f"{name}.toml").read_text()
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        lines = text.split("\n")
        action = draw(st.sampled_from(["duplicate", "delete", "insert", "insert", "truncate", "number"]))
        where = draw(st.integers(min_value=0, max_value=len(lines) - 1))
        if action == "duplicate":
            lines.insert(where, lines[where])
        elif action == "delete":
            del lines[where]
        elif action == "insert":
            column = draw(st.integers(min_value=0, max_value=len(lines[where])))
            lines[where] = lines[where][:column] + draw(st.sampled_from(SNIPPETS)) + lines[where][column:]
        elif action == "truncate":
            lines = lines[:where + 1]
            lines[-1] = lines[-1][:draw(st.integers(min_value=0, max_value=len(lines[-1])))]
        else:   # a number replaced by any TOML value
            numbers = list(re.finditer(r"(?<![\w.])-?\d[\d.e+-]*", text))
            if numbers:
                match = draw(st.sampled_from(numbers))
                text = text[:match.start()] + _toml_literal(draw(GARBAGE)) + text[match.end():]
                continue
        text = "\n".join(lines)
    data = text.encode()
    if draw(st.integers(min_value=0, max_value=9)) == 0:   # now and then a byte that is no UTF-8
        cut = draw(st.integers(min_value=0, max_value=len(data)))
        data = data[:cut] + b"\xff" + data[cut:]
    return name, data


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@_fuzz_settings(1500)
@given(case=mutated_texts())
def test_mutated_scene_text_loads_or_is_refused(folder, case):
    name, data = case
    path = folder / f"{name}.toml"
    path.write_bytes(data)
    _outcome(lambda: load_scene(path), {str(path)})   # (a cut header can make any key a table)


# -- material and mesh files --------------------------------------------------------------------
MATERIAL_KEYS = st.sampled_from(sorted(materials.KEY_TO_FIELD) + ["name", "base", "sources", "material"])
_SAMPLE_MESHES = [(MESHES / name).read_bytes() for name in ("box_100mm.stl", "anvil_plate_80mm.stl")]


@st.composite
def material_and_mesh_files(draw):
    table = draw(st.dictionaries(MATERIAL_KEYS, GARBAGE, max_size=5))
    if draw(st.booleans()):
        table.setdefault("base", "Pedra Sul granulite")
    lines = [f"{json.dumps(k)} = {_toml_literal(v)}" for k, v in table.items()]
    material = "\n".join(lines).encode()
    mesh = draw(st.one_of(st.binary(max_size=200),
                          st.sampled_from(_SAMPLE_MESHES).flatmap(
                              lambda b: st.integers(min_value=0, max_value=len(b)).map(lambda n: b[:n]))))
    extension = draw(st.sampled_from(["stl", "obj", "ply", "vtu", "vtk", "off"]))
    return material, mesh, extension


@_fuzz_settings(500)
@given(case=material_and_mesh_files())
def test_garbage_material_and_mesh_files_are_refused(folder, case):
    material, mesh, extension = case
    (folder / "rock.toml").write_bytes(material)
    (folder / f"wall.{extension}").write_bytes(mesh)
    raw = copy.deepcopy(RAW["drop_weight_single"])
    raw["materials"][0] = {"name": "granulite", "file": "rock.toml", "density_kg_m3": 2700.0,
                           "young_modulus_Pa": 7.0e10, "poisson_ratio": 0.25}
    raw["geometry"].append({"kind": "mesh", "material": "steel", "file": f"wall.{extension}",
                            "translate_m": [0.0, 0.0, -0.5]})
    _outcome(lambda: scene_from_dict(raw, "s.toml", folder), {"s.toml"}, raw)


# -- placement and plausibility of mutated small scenes -----------------------------------------
# numbers scaled or replaced (integers scaled at most tenfold: placement of huge counts is slow,
# and counts beyond the bound are refused before placement, which the tests above cover)
FACTORS = st.sampled_from([-1.0, 0.0, 1e-3, 0.5, 0.99, 1.01, 2.0, 10.0, 1e3, 1e6])
SPECIALS = st.sampled_from([0, -1, 1e308, math.nan, math.inf, 10 ** 400, "x", (1.0, 2.0, 3.0)]).map(
    lambda v: list(v) if isinstance(v, tuple) else v)


def _scaled(value, factor):
    if isinstance(value, bool):
        return value
    if isinstance(value, int):   # (in integer arithmetic: an integer may be beyond the float range)
        return value * round(min(abs(factor), 10.0) * 100) // 100
    if isinstance(value, float):
        return value * factor
    if isinstance(value, list):
        return [_scaled(v, factor) for v in value]
    return value


@st.composite
def mutated_small_scenes(draw):
    name = draw(st.sampled_from(sorted(RAW)))
    raw = apply_overrides(RAW[name], RAW[name]["small"]["set"])
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        places = [p for p in _places(raw) if p[0] in ("particles", "geometry", "domain", "simulation")]
        path = draw(st.sampled_from(places))
        parent, last = _at(raw, path[:-1]), path[-1]
        if draw(st.integers(min_value=0, max_value=4)) == 0:
            parent[last] = draw(SPECIALS)
        else:
            parent[last] = _scaled(parent[last], draw(FACTORS))
    return name, raw


@_fuzz_settings(1000)
@given(mutated_small_scenes())
def test_mutated_small_scenes_are_placed_or_refused(case):
    name, raw = case

    def load_and_place():
        return plausibility.place_checked(scene_from_dict(raw, f"{name}.toml", ROOT / "scenes"))

    _outcome(load_and_place, {f"{name}.toml"}, raw)
