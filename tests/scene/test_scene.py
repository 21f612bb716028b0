"""Scene files: the bundled scenes load, bad scenes are refused with the key path and what was
expected (all problems at once), overrides, SI conversion, the generated format reference."""

import math
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from breakdem.scene import SceneError, apply_overrides, load_scene, schema, validate_file
from breakdem.scene import model as scene_model
from breakdem.scene import reference
from support.paths import REPO

ROOT = REPO
SCENES = sorted((ROOT / "scenes").glob("*.toml"))
BASE = ROOT / "scenes" / "drop_weight_single.toml"


def _base():
    return tomllib.loads(BASE.read_text())


def _write(tmp_path, raw, name="scene.toml"):
    """Write a scene dict as TOML (tests build scenes as dicts; tomllib cannot write)."""
    path = tmp_path / name
    path.write_text(_dumps(raw))
    return path


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float) and v == float("inf"):
        return "inf"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return repr(v)


def _dumps(raw):
    lines = []
    for name, value in raw.items():
        if isinstance(value, list) and value and all(isinstance(e, dict) for e in value):
            for entry in value:
                lines.append(f"[[{name}]]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in entry.items()]
        elif isinstance(value, dict):
            lines.append(f"[{name}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in value.items()]
        else:
            lines.insert(0, f"{name} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_bundled_scene_is_valid_in_both_forms(path):
    assert validate_file(path) == []
    scene = load_scene(path)
    small = load_scene(path, small=True)
    assert scene.name == path.stem == small.name
    assert scene.raw.get("small", {}).get("set"), "every bundled scene has a small (CI) form"
    from breakdem.scene.placement import place_particles

    assert len(place_particles(scene)) >= len(place_particles(small)) >= 1   # both forms fit


def test_dumps_round_trips_the_base_scene():
    assert tomllib.loads(_dumps(_base())) == _base()


# (description, mutation of the base scene dict, expected key path, text the message must contain)
def _set(path, value):
    def mutate(raw):
        node = raw
        for step in path[:-1]:
            node = node[step]
        node[path[-1]] = value
    return mutate


def _delete(path):
    def mutate(raw):
        node = raw
        for step in path[:-1]:
            node = node[step]
        del node[path[-1]]
    return mutate


def _mesh(file):
    def mutate(raw):
        raw["geometry"].append({"kind": "mesh", "material": "steel", "file": file})
    return mutate


BAD_SCENES = [
    ("typo in a key", lambda r: r["particles"][0].update(radius_mm=0.01),
     "particles[0].radius_mm", "did you mean 'radius_m'"),
    ("unknown table", lambda r: r.update(stopp={"duration_s": 1.0}), "stopp", "did you mean 'stop'"),
    ("wrong type", _set(["particles", 0, "radius_m"], "big"), "particles[0].radius_m",
     "expected a number"),
    ("missing required value", _delete(["particles", 0, "position_m"]), "particles[0].position_m",
     "missing required value: a list of 3 numbers [m]"),
    ("negative radius", _set(["particles", 0, "radius_m"], -0.01), "particles[0].radius_m",
     "expected a number > 0 [m], got -0.01"),
    ("Poisson ratio out of range", _set(["materials", 1, "poisson_ratio"], 0.7),
     "materials[1].poisson_ratio", "<= 0.5"),
    ("restitution above 1", _set(["contact_model", "restitution"], 1.5),
     "contact_model.restitution", "<= 1"),
    ("choice typo", _set(["simulation", "backend"], "gpuu"), "simulation.backend",
     "did you mean 'gpu'"),
    ("vector of wrong length", _set(["particles", 0, "position_m"], [0.0, 0.0]),
     "particles[0].position_m", "expected a list of 3 finite numbers"),
    ("undefined material", _set(["particles", 0, "material"], "granulit"), "particles[0].material",
     "did you mean 'granulite'"),
    ("library row that does not exist", _set(["materials", 0, "table"], "Pedra Sul granit"),
     "materials[0].table", "unknown material 'Pedra Sul granit'"),
    ("mesh file missing", _mesh("nowhere.stl"), "geometry[2].file", "does not exist"),
    ("mesh file unreadable", _mesh("garbage.stl"), "geometry[2].file", "mesh file cannot be used"),
    ("material file missing", _set(["materials", 1, "file"], "steel.toml"), "materials[1].file",
     "does not exist"),
    ("striker given two ways", lambda r: r["geometry"][1].update(drop_height_m=0.1), "geometry[1]",
     "exactly one of drop_height_m, impact_energy_J_kg"),
    ("unknown kind", _set(["particles", 0, "kind"], "singel"), "particles[0].kind",
     "did you mean 'single'"),
    ("no stop condition", _set(["stop"], {"until_rest": False}), "stop",
     "at least one of duration_s, until_rest, until_striker_rebound"),
    ("missing required table", _delete(["stop"]), "stop", "missing required [stop] table"),
    ("rigid particle material", _set(["materials", 0, "young_modulus_Pa"], float("inf")),
     "particles[0].material", "only walls may be rigid"),
    ("unknown breakage parameter", _set(["materials", 0, "breakage"], {"sigmaa": 0.8}),
     "materials[0].breakage.sigmaa", "did you mean 'sigma'"),
    ("duplicate material", lambda r: r["materials"].append(dict(r["materials"][1])),
     "materials[2].name", "defined twice"),
    ("domain upside down", _set(["domain"], {"lower_m": [0, 0, 1], "upper_m": [1, 1, 0]}),
     "domain.upper_m", "greater than lower_m"),
    ("bed fractions not summing to 1", lambda r: r["particles"].append(
        {"kind": "bed", "material": "granulite", "sieves_mm": [6.3, 5.6, 4.75],
         "mass_fractions": [0.5, 0.4], "count": 3, "region_lower_m": [0, 0, 0],
         "region_upper_m": [0.1, 0.1, 0.1]}), "particles[1].mass_fractions", "summing to 1"),
    ("sieves not coarsest first", _set(["output", "sieves_mm"], [1.0, 2.0]), "output.sieves_mm",
     "strictly decreasing"),
    ("integer expected", _set(["simulation", "seed"], 1.5), "simulation.seed", "expected an integer"),
    ("striker without gravity", _set(["simulation", "gravity_m_s2"], [0.0, 0.0, 0.0]),
     "simulation.gravity_m_s2", "falls along -z"),
    ("replacement mode typo", _set(["breakage"], {"enabled": True, "replace_at": "end_of_load"}),
     "breakage.replace_at", "did you mean 'end_of_loading'"),
]


@pytest.mark.parametrize("description, mutate, path, text", BAD_SCENES,
                         ids=[c[0].replace(" ", "_") for c in BAD_SCENES])
def test_bad_scene_is_refused_with_path_and_expectation(tmp_path, description, mutate, path, text):
    (tmp_path / "garbage.stl").write_bytes(b"\x00\x01 this is not a mesh \xff" * 10)
    raw = _base()
    mutate(raw)
    scene_file = _write(tmp_path, raw, "bad.toml")
    with pytest.raises(SceneError) as info:
        load_scene(scene_file)
    messages = [str(p) for p in info.value.problems]
    assert any(p.file == str(scene_file) and p.path == path and text in p.message
               for p in info.value.problems), messages
    assert f"{scene_file}: {path}: " in str(info.value)   # "file: key path: what was expected"


def test_replacement_mode_reaches_the_breakage_settings(tmp_path):
    """``breakage.replace_at`` chooses when a broken particle is replaced; "fracture" when not set."""
    from breakdem.breakage.coupling import settings_from_scene

    for given, want in ((None, "fracture"), ("end_of_loading", "end_of_loading")):
        raw = _base()
        raw["breakage"] = {"enabled": True} | ({} if given is None else {"replace_at": given})
        scene = load_scene(_write(tmp_path, raw, f"mode_{want}.toml"))
        assert scene.breakage.replace_at == want
        assert settings_from_scene(scene).replace_at == want


def test_at_least_a_dozen_kinds_of_mistake():
    assert len({c[0] for c in BAD_SCENES}) >= 12


def test_all_problems_are_reported_at_once(tmp_path):
    raw = _base()
    raw["particles"][0]["radius_m"] = -1.0
    raw["particles"][0]["colour"] = "red"
    raw["simulation"]["precision"] = "f16"
    raw["geometry"][1]["mass_kg"] = "heavy"
    raw["stop"]["max_duration_s"] = 0.0
    with pytest.raises(SceneError) as info:
        load_scene(_write(tmp_path, raw))
    assert sorted(p.path for p in info.value.problems) == [
        "geometry[1].mass_kg", "particles[0].colour", "particles[0].radius_m",
        "simulation.precision", "stop.max_duration_s"]


def test_not_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[scene\nname = 1\n")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(bad)
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "none.toml")


def test_si_conversion_and_defaults():
    scene = load_scene(ROOT / "scenes" / "drop_weight_bed.toml")
    bed = scene.particles[0]
    assert isinstance(bed, scene_model.Bed)
    assert bed.sieves == pytest.approx((6.3e-3, 5.6e-3, 4.75e-3), rel=1e-15)   # mm -> m
    assert scene.breakage.min_resolved_size == pytest.approx(1e-3)
    assert scene.simulation.backend == "cpu" and scene.simulation.precision == "f64"   # defaults
    assert scene.output.sieves[0] == pytest.approx(8e-3)
    assert scene.contact("steel", "granulite") == (0.6, 0.4, 0.05)   # pair, rolling from defaults
    assert scene.contact("granulite", "granulite") == (0.5, 0.5, 0.05)
    assert scene.materials["granulite"].model.density == 2700.0   # the scene overrides the row
    assert "scene file" in scene.materials["granulite"].model.provenance("density")
    target = load_scene(ROOT / "scenes" / "projectile_target.toml").target()
    assert target.normal == (0.0, 0.0, 1.0)
    assert load_scene(ROOT / "scenes" / "projectile_target.toml").materials["steel"].young_modulus \
        == float("inf")


def test_overrides_and_small_form():
    scene = load_scene(BASE, overrides=["particles[0].radius_m=0.01", "stop.duration_s = 1e-3",
                                        'simulation.backend="gpu"'])
    assert scene.particles[0].radius == 0.01
    assert scene.stop.duration == 1e-3
    assert scene.simulation.backend == "gpu"
    assert load_scene(BASE, small=True).stop.max_duration == 6e-4 != load_scene(BASE).stop.max_duration
    with pytest.raises(SceneError, match="no such entry"):
        apply_overrides(_base(), ["particles[5].radius_m=1"])
    with pytest.raises(SceneError, match="expected a number > 0"):
        load_scene(BASE, overrides=["particles[0].radius_m=-1"])


def test_every_schema_key_is_a_scene_attribute():
    for name, cls in scene_model.TABLE_CLASSES.items():
        assert {k.attr for k in schema.TABLES_BY_NAME[name].keys} == scene_model.dataclass_attrs(cls)
    for group, classes in ((schema.PARTICLES, scene_model.PARTICLE_CLASSES),
                           (schema.GEOMETRY, scene_model.GEOMETRY_CLASSES)):
        assert set(group.kinds) == set(classes)
        for kind, cls in classes.items():
            assert {k.attr for k in group.keys_for(kind)} == scene_model.dataclass_attrs(cls)
    assert {k.attr for k in schema.MATERIALS.keys} | {"source", "model"} == \
        scene_model.dataclass_attrs(scene_model.MaterialSpec)


def test_every_key_has_units_in_its_name_or_is_dimensionless():
    unit_suffix = {"m": "_m", "mm": "_mm", "m/s": "_m_s", "rad/s": "_rad_s", "m/s²": "_m_s2",
                   "s": "_s", "kg": "_kg", "kg/m³": "_kg_m3", "Pa": "_Pa", "J/kg": "_J_kg"}
    for spec in schema.TABLES:
        keys = list(spec.keys) + [k for _, ks in spec.kinds.values() for k in ks]
        for key in keys:
            if key.unit:
                assert key.name.endswith(unit_suffix[key.unit]), key.name


def test_readme_format_reference_is_generated_from_the_schema():
    readme = (ROOT / "scenes" / "README.md").read_text()
    assert reference.splice(readme) == readme, \
        "scenes/README.md is out of date: python -m breakdem.scene.reference scenes/README.md"
    for spec in schema.TABLES:
        for key in list(spec.keys) + [k for _, ks in spec.kinds.values() for k in ks]:
            assert f"`{key.name}`" in readme


def test_loading_a_scene_does_not_import_taichi():
    code = ("import sys; from breakdem.scene import load_scene, validate_file; "
            f"load_scene({str(BASE)!r}); assert validate_file({str(BASE)!r}) == []; "
            "assert 'taichi' not in sys.modules, 'taichi imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def _validate_cli(argv, capsys):
    from breakdem.cli import main

    code = main(["validate"] + argv)
    return code, capsys.readouterr()


def test_validate_command_exit_status_and_messages(tmp_path, capsys):
    code, out = _validate_cli([str(BASE)], capsys)
    assert code == 0 and "OK" in out.out and "1 particles" in out.out
    code, out = _validate_cli([str(ROOT / "scenes" / "repeated_impact_campaign.toml")], capsys)
    assert code == 0 and ("a drop-weight campaign of 400 tests (1 size class(es) x 2 energies x 200, "
                          "4 impact(s) each)") in out.out
    raw = _base()
    raw["particles"][0]["radius_m"] = -1.0
    raw["simulation"]["backend"] = "cuda"
    code, out = _validate_cli([str(_write(tmp_path, raw, "bad.toml"))], capsys)
    assert code == 2
    assert "2 problems in the scene file" in out.err
    assert "bad.toml: particles[0].radius_m: expected a number > 0 [m], got -1.0" in out.err
    assert "bad.toml: simulation.backend: expected one of 'cpu', 'gpu', 'auto', got 'cuda'" in out.err
    # a region too small for its particles is found by validate too (placement is checked)
    code, out = _validate_cli([str(ROOT / "scenes" / "projectile_target.toml"), "--set",
                               "particles[0].count=900"], capsys)
    assert code == 2 and "enlarge the region" in out.err


# -- every scene error is a scene error: one test per kind of defect ------------

HUGE = "1" + "0" * 400          # an integer no float holds (the float range ends near 1.8e308)


def _problems_of(text, tmp_path, name="scene.toml", **load):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(SceneError) as info:
        load_scene(path, **load)
    return info.value.problems


def _base_text():
    return BASE.read_text()


@pytest.mark.parametrize("place, text_from, text_to, key", [
    ("a number", "radius_m = 0.01445", f"radius_m = {HUGE}", "particles[0].radius_m"),
    ("a 3-vector", "position_m = [0.0, 0.0, 0.01445]", f"position_m = [0.0, {HUGE}, 0.01445]",
     "particles[0].position_m"),
    ("a list", "gravity_m_s2 = [0.0, 0.0, -9.81]", f"gravity_m_s2 = [0.0, 0.0, -{HUGE}]",
     "simulation.gravity_m_s2"),
    ("a breakage inline table", "breakage = { gamma = 3.5 }", f"breakage = {{ gamma = {HUGE} }}",
     "materials[0].breakage"),
])
def test_defect_1_integer_too_large_for_a_float_is_a_scene_error(tmp_path, place, text_from, text_to, key):
    text = _base_text()
    assert text_from in text
    problems = _problems_of(text.replace(text_from, text_to), tmp_path)
    assert [p.path for p in problems] == [key]
    assert "integer" in problems[0].message or "number" in problems[0].message


def test_defect_1_integer_too_large_in_a_material_file_and_a_set_value(tmp_path):
    (tmp_path / "rock.toml").write_text(f'name = "rock"\nsigma = {HUGE}\n')
    text = _base_text().replace('table = "Pedra Sul granulite"', 'file = "rock.toml"')
    problems = _problems_of(text, tmp_path)
    assert [p.path for p in problems] == ["materials[0].file"]
    assert "sigma" in problems[0].message and "beyond the float range" in problems[0].message
    with pytest.raises(SceneError) as info:
        load_scene(BASE, overrides=[f"stop.max_duration_s={HUGE}"])
    assert [str(p) for p in info.value.problems] == [
        f"{BASE}: stop.max_duration_s: expected a number > 0 [s], got an integer beyond the float "
        "range (<an integer of about 401 digits>)"]


@pytest.mark.parametrize("value", ['["single"]', "{}"])
def test_defect_2_a_list_or_table_for_a_string_choice_is_a_scene_error(tmp_path, value):
    text = _base_text()
    problems = _problems_of(text.replace('kind = "single"', f"kind = {value}"), tmp_path)
    assert [p.path for p in problems] == ["particles[0].kind"]
    assert problems[0].message.startswith("expected one of 'single', 'size_class', 'bed', got ")
    problems = _problems_of(text.replace('kind = "anvil"', f"kind = {value}")
                            .replace('damping = "tsuji"', f"damping = {value}"), tmp_path)
    assert sorted(p.path for p in problems) == ["contact_model.damping", "geometry[0].kind"]


@pytest.mark.parametrize("override, key, text", [
    ("particles[0][0]=1", "particles[0][0]", "particles[0] is not an array"),
    ("particles.radius_m=1", "particles.radius_m", "particles is not a table"),
    ("scene.name.x=1", "scene.name.x", "scene.name is not a table"),
    ("particles[3].radius_m=1", "particles[3].radius_m", "particles has 1 entry"),
    ("particles[0]..radius_m=1", "", "expected a key path like table.key or table[0].key, got "
                                     "'particles[0]..radius_m'"),
    ("=1", "", "empty key path"),
])
def test_defect_3_a_bad_set_key_path_is_a_scene_error(override, key, text):
    with pytest.raises(SceneError) as info:
        load_scene(BASE, overrides=[override])
    (problem,) = info.value.problems
    assert (problem.file, problem.path) == ("--set", key) and text in problem.message


def test_defect_3_a_bad_small_form_override_names_its_entry(tmp_path):
    text = _base_text().replace('set = ["stop.max_duration_s = 6.0e-4"', 'set = ["particles[0][0] = 1"')
    problems = _problems_of(text, tmp_path, small=True)
    assert [(p.path, "particles[0] is not an array" in p.message) for p in problems] == [("small.set[0]", True)]


def test_defect_4_a_corrupt_mesh_file_is_a_scene_error_naming_file_and_key(tmp_path):
    # meshio prints the reader's complaint and calls sys.exit(1) for this file (SystemExit)
    (tmp_path / "plate.vtu").write_bytes(b"xx")
    text = _base_text().replace("[breakage]", '[[geometry]]\nkind = "mesh"\nmaterial = "steel"\n'
                                               'file = "plate.vtu"\n\n[breakage]')
    problems = _problems_of(text, tmp_path)
    assert [p.path for p in problems] == ["geometry[2].file"]
    assert "plate.vtu" in problems[0].message and "could not read" in problems[0].message


def test_defect_5_a_duplicate_key_is_named(tmp_path):
    text = _base_text().replace("seed = 1\n", "seed = 1\nseed = 2\n")
    (problem,) = _problems_of(text, tmp_path)
    assert problem.path == "simulation.seed"
    assert "not valid TOML at line" in problem.message and "given twice" in problem.message
    text = _base_text() + "\n[[particles]]\nkind = \"single\"\nradius_m = 0.01\nradius_m = 0.02\n"
    (problem,) = _problems_of(text, tmp_path)
    assert problem.path == "particles[1].radius_m"
    (problem,) = _problems_of(_base_text() + "\n[stop]\n", tmp_path)
    assert problem.path == "stop" and "declare" in problem.message


def test_defect_6_parse_and_schema_errors_name_the_file_as_typed(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "bad.toml").write_text(_base_text().replace("radius_m = 0.01445", "radius_m = -1"))
    (tmp_path / "sub" / "broken.toml").write_text("[scene\n")
    for name in ("sub/bad.toml", "sub/broken.toml"):
        problems = validate_file(name)
        assert problems and all(p.file == name for p in problems)
        assert str(problems[0]).startswith(name + ": ")


@pytest.mark.parametrize("text_from, text_to, key", [
    ("seed = 1", "seed = 18446744073709551616", "simulation.seed"),      # 2**64: no 64-bit integer
    ('name = "drop_weight_single"', 'name = "a\\u0000b"', "scene.name"),  # NUL: no file name takes it
])
def test_an_integer_beyond_64_bits_or_a_nul_character_is_a_scene_error(tmp_path, text_from, text_to, key):
    problems = _problems_of(_base_text().replace(text_from, text_to), tmp_path)
    assert [p.path for p in problems] == [key]


def test_a_direction_near_the_float_limit_is_normalised_without_overflow():
    from breakdem.scene import scene_from_dict

    raw = _base()
    raw["geometry"].append({"kind": "plane", "material": "steel", "point_m": [0, 0, 0],
                            "normal": [1e308, 1e308, 1e308]})
    scene = scene_from_dict(raw, "s.toml", BASE.parent)
    assert scene.geometry[2].normal == pytest.approx((3 ** -0.5,) * 3)


@pytest.mark.parametrize("text, key, words", [
    ("v = " + "[" * 600 + "]" * 600, "v", "nested too deeply"),
    ("v = 1" + "0" * 5000, "v", "more than 4300 digits"),
    (b"v = 1\n\xff\xfe\n", "", "not a UTF-8 text file"),
])
def test_text_tomllib_cannot_read_is_a_scene_error(tmp_path, text, key, words):
    path = tmp_path / "s.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(SceneError) as info:
        load_scene(path)
    (problem,) = info.value.problems
    assert problem.path == key and words in problem.message


def test_cross_key_rules_see_only_checked_values(tmp_path):
    raw = _base()
    raw["particles"][0] = {"kind": "bed", "material": "granulite", "sieves_mm": [6.3, 4.75],
                           "mass_fractions": [10 ** 400], "count": 3, "region_lower_m": [0, 0, 0],
                           "region_upper_m": [0.1, 0.1, 0.1]}
    with pytest.raises(SceneError) as info:
        load_scene(_write(tmp_path, raw))
    assert [p.path for p in info.value.problems] == ["particles[0].mass_fractions"]


def test_an_empty_particles_array_is_a_scene_error():
    from breakdem.scene import scene_from_dict

    raw = _base()
    raw["particles"] = []
    with pytest.raises(SceneError, match=r"particles: expected at least one \[\[particles\]\] entry"):
        scene_from_dict(raw, "s.toml", BASE.parent)


def test_a_breakable_material_without_what_the_dem_coupling_needs_is_refused_before_running():
    """Pedra Sul granulite's library row has no damage coefficient (the scene assumes γ = 3.5):
    without it, with breakage on, the scene is refused naming the material and the parameter,
    not found when the run builds its breakage state."""
    with pytest.raises(SceneError) as refused:
        load_scene(ROOT / "scenes" / "drop_weight_single.toml", ["materials[0].breakage={}"])
    (problem,) = refused.value.problems
    assert problem.path == "materials[0]" and "gamma" in problem.message and "'granulite'" in problem.message
    # breakage off: the same material is a valid (unbreakable) DEM material
    load_scene(ROOT / "scenes" / "drop_weight_single.toml", ["materials[0].breakage={}", "breakage.enabled=false"])


# -- campaigns -------------------------------------------------------------------------

CAMPAIGN = ROOT / "scenes" / "drop_weight_campaign.toml"


def test_a_campaign_places_one_particle_per_test_in_its_own_cell():
    from breakdem.scene.placement import place_particles

    scene = load_scene(CAMPAIGN, overrides=["campaign.size_classes_mm = [[31.5, 26.5], [22.4, 19.0]]",
                                            "campaign.replicates = 3"])
    placed = place_particles(scene)
    grid = placed.grid
    assert len(placed) == len(grid) == 2 * 3 * 3
    np.testing.assert_array_equal(placed.cell, np.arange(18))
    # cell order: size class, then energy, then replicate
    np.testing.assert_array_equal(grid.size_class, np.repeat([0, 1], 9))
    np.testing.assert_array_equal(grid.specific_energy[:9], np.repeat([60.0, 120.0, 250.0], 3))
    np.testing.assert_array_equal(grid.replicate[:3], [0, 1, 2])
    np.testing.assert_allclose(placed.radius[:9], 0.5e-3 * math.sqrt(31.5 * 26.5), rtol=1e-15)
    np.testing.assert_allclose(placed.radius[9:], 0.5e-3 * math.sqrt(22.4 * 19.0), rtol=1e-15)
    # drop weight: resting on the anvil z = 0, at rest; cells 2.5 largest diameters apart
    np.testing.assert_allclose(placed.position[:, 2], placed.radius, rtol=1e-15)
    assert not placed.velocity.any()
    pitch = np.diff(np.unique(placed.position[:, 0]))
    np.testing.assert_allclose(pitch, 2.5 * 31.5e-3, rtol=1e-12)


def test_an_impact_campaign_starts_each_particle_at_its_energys_speed(tmp_path):
    from breakdem.scene.placement import place_particles

    text = CAMPAIGN.read_text().replace('test = "drop_weight"', 'test = "impact"').replace(
        "striker_mass_kg = 5.0", "gap_m = 1.0e-4").replace("until_striker_rebound = true", "duration_s = 1.0e-3")
    path = tmp_path / "impact.toml"
    path.write_text(text)
    placed = place_particles(load_scene(path))
    np.testing.assert_allclose(placed.position[:, 2], placed.radius + 1e-4, rtol=1e-15)
    speed = -placed.velocity[:, 2]
    np.testing.assert_allclose(speed, np.sqrt(2.0 * placed.grid.specific_energy), rtol=1e-15)


@pytest.mark.parametrize("change, key, words", [
    (('striker_mass_kg = 5.0', ''), "campaign.striker_mass_kg", "missing required value for test = 'drop_weight'"),
    (("size_classes_mm = [[31.5, 26.5]]", "size_classes_mm = [[26.5, 31.5]]"), "campaign.size_classes_mm",
     "upper > lower"),
    (("size_classes_mm = [[31.5, 26.5]]", "size_classes_mm = [31.5, 26.5]"), "campaign.size_classes_mm",
     "[upper, lower] pairs"),
    (("replicates = 200", "replicates = 0"), "campaign.replicates", ">= 1"),
    (('material = "granulite"\ndevice', 'material = "granit"\ndevice'), "campaign.material", "did you mean"),
    (("enabled = true", "enabled = false"), "breakage.enabled", "a campaign measures breakage"),
    (("[campaign]", '[[particles]]\nkind = "single"\nmaterial = "granulite"\nposition_m = [0, 0, 0.01]\n'
                    'radius_m = 0.01\n\n[campaign]'), "particles", "a campaign scene has no [[particles]]"),
])
def test_a_bad_campaign_is_refused_with_path_and_expectation(tmp_path, change, key, words):
    text = CAMPAIGN.read_text()
    assert change[0] in text
    problems = _problems_of(text.replace(change[0], change[1], 1), tmp_path)
    assert any(p.path == key and words in p.message for p in problems), [str(p) for p in problems]
