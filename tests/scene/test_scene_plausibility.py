"""Physical plausibility of scenes (breakdem.scene.plausibility): each check refuses a scene no lab
test could be, with the key path and the numbers; the bundled scenes pass in both forms. No Taichi
except the one `breakdem run` test, which checks that nothing is created before the refusal."""

import tomllib

import numpy as np
import pytest

from breakdem.scene import SceneError, apply_overrides, load_scene, plausibility, scene_from_dict
from breakdem.scene.loading import check_file
from support.paths import REPO

ROOT = REPO
SCENES = sorted((ROOT / "scenes").glob("*.toml"))
SINGLE = ROOT / "scenes" / "drop_weight_single.toml"
HERTZ = ROOT / "scenes" / "hertz_two_spheres.toml"
BED = ROOT / "scenes" / "drop_weight_bed.toml"
TARGET = ROOT / "scenes" / "projectile_target.toml"
MESHES = ROOT / "scenes" / "meshes"


def _scene(scene_file, overrides=(), mutate=None):
    """``load_scene(scene_file, overrides)``, with ``mutate(raw)`` applied to the parsed file first."""
    raw = apply_overrides(tomllib.loads(scene_file.read_text()), overrides)
    if mutate is not None:
        mutate(raw)
    return scene_from_dict(raw, str(scene_file), scene_file.parent)


def _refused(scene_file, overrides=(), mutate=None, at_load=False):
    """The one problem of the scene: found on loading (``at_load``), or once its particles are placed."""
    with pytest.raises(SceneError) as info:
        scene = _scene(scene_file, overrides, mutate)
        assert not at_load, "expected the value check on loading to refuse it"
        plausibility.place_checked(scene)
    (problem,) = info.value.problems
    assert problem.file == str(scene_file)
    return problem


def _warnings(scene_file, overrides):
    return plausibility.place_checked(_scene(scene_file, overrides))[1]


def _add(table, entry):
    return lambda raw: raw[table].append(entry)


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_bundled_scenes_are_plausible_in_both_forms(path):
    found = check_file(path)
    assert found.problems == [] and found.warnings == []
    assert found.particle_count >= 1
    for small in (False, True):
        plausibility.place_checked(load_scene(path, small=small))   # raises if not


# -- where the particles start ---------------------------------------------------------------

def test_particles_overlapping_each_other_are_refused():
    # the tester's case: two 10 mm spheres 2 mm apart overlap by 18 mm, 180 % of the radius
    problem = _refused(HERTZ, ["particles[0].position_m=[-0.001, 0, 0]", "particles[1].position_m=[0.001, 0, 0]"])
    assert problem.path == "particles[1].position_m"
    assert "overlapping particles[0]" in problem.message
    assert "by 0.018 m = 180% of the smaller radius" in problem.message
    assert "at most 1% of the smaller radius" in problem.message


def test_a_small_overlap_within_the_fraction_is_accepted():
    # 20 µm of overlap = 0.2 % of the radius: accepted (touching up to rounding)
    load = load_scene(HERTZ, ["particles[0].position_m=[-0.00999, 0, 0]", "particles[1].position_m=[0.00999, 0, 0]"])
    plausibility.place_checked(load)


def test_the_cell_list_finds_every_touching_pair():
    rng = np.random.default_rng(5)
    position = rng.uniform(-0.05, 0.05, (400, 3))
    position[:50] *= 1e-3                               # a dense cluster too
    radius = rng.uniform(0.001, 0.006, 400)
    found = {tuple(p) for p in plausibility._touching_pairs(position, radius).tolist()}
    distance = np.linalg.norm(position[:, None] - position[None], axis=2)
    i, j = np.nonzero(np.triu(distance <= radius[:, None] + radius[None], k=1))
    assert found == set(zip(i.tolist(), j.tolist())) and len(found) > 100


def test_a_single_placed_onto_a_population_is_refused():
    # a single sphere put where one of the size class's particles is (singles are placed as given)
    x, y, z = plausibility.place_particles(load_scene(TARGET)).position[3]
    problem = _refused(TARGET, mutate=_add("particles", {
        "kind": "single", "material": "granulite", "position_m": [x, y, z], "radius_m": 0.002}))
    assert problem.path == "particles[1].position_m" and "particle 4 of 10 of particles[0]" in problem.message


def test_a_particle_centred_inside_the_anvil_is_refused():
    # the tester's case ran to exit 0: a 14.45 mm particle centred 1 mm below the anvil face
    problem = _refused(SINGLE, ["particles[0].position_m=[0, 0, -0.001]"])
    assert problem.path == "particles[0].position_m"
    assert "geometry[0] (the anvil face at z = 0 m)" in problem.message
    assert "centred 0.001 m inside it" in problem.message


def test_a_particle_overlapping_the_anvil_is_refused():
    problem = _refused(SINGLE, ["particles[0].position_m=[0, 0, 0.01]"])
    assert "overlapping it by 0.00445 m = 31% of its radius" in problem.message


@pytest.mark.parametrize("wall, words", [
    ({"kind": "plane", "point_m": [0, 0, 0.02], "normal": [0, 0, -1]}, "the plane through [0.0, 0.0, 0.02] m"),
    ({"kind": "box", "lower_m": [-0.1, -0.1, 0], "upper_m": [0.1, 0.1, 0.02]}, "the box face z = 0.02 m"),
    ({"kind": "target", "point_m": [0, 0, 0.02], "normal": [0, 0, -1], "impact_velocity_m_s": 10.0},
     "the target face"),
    ({"kind": "mesh", "file": str(MESHES / "anvil_plate_80mm.stl"), "translate_m": [0, 0, 0.02]}, "the mesh"),
], ids=["plane", "box", "target", "mesh"])
def test_a_particle_overlapping_a_wall_is_refused(wall, words):
    # the particle's top is at 28.9 mm: a wall at 20 mm cuts 8.9 mm (62 % of the radius) into it
    problem = _refused(SINGLE, mutate=_add("geometry", dict(wall, material="steel")))
    assert problem.path == "particles[0].position_m"
    assert "geometry[2]" in problem.message and words in problem.message
    assert "62% of its radius" in problem.message


def test_particles_inside_a_closed_mesh_container_are_accepted():
    # contact with a mesh is two-sided: a particle inside a closed box mesh is in a container
    box = {"kind": "mesh", "material": "steel", "file": str(MESHES / "box_100mm.stl")}
    plausibility.place_checked(_scene(SINGLE, ["particles[0].position_m=[0, 0, 0.05]"], _add("geometry", box)))


def test_particles_outside_the_domain_are_refused():
    problem = _refused(HERTZ, ["particles[0].position_m=[-0.045, 0, 0]"])
    assert problem.path == "particles[0].position_m"
    assert "inside the domain [-0.05, -0.02, -0.02] .. [0.05, 0.02, 0.02] m" in problem.message
    assert "centre [-0.045, 0, 0] m, radius 0.01 m" in problem.message


# -- values no lab test has ------------------------------------------------------------------

@pytest.mark.parametrize("scene_file, override, key, words", [
    # the tester's case ran to exit 0 and reported 2.2e292 J
    (SINGLE, "geometry[1].mass_kg=1e300", "geometry[1].mass_kg",
     "expected a striker mass of 0.001 to 10000 kg"),
    (SINGLE, "materials[0].density_kg_m3=2.7e6", "materials[0].density_kg_m3",
     "expected a density of 1 to 30000 kg/m³"),
    (SINGLE, "materials[1].young_modulus_Pa=2e15", "materials[1].young_modulus_Pa", "got 2e+15 Pa"),
    (HERTZ, "particles[0].velocity_m_s=[600, 0, 0]", "particles[0].velocity_m_s",
     "expected a speed of at most 500 m/s"),
    (HERTZ, "particles[0].angular_velocity_rad_s=[0, 0, 1e5]", "particles[0].angular_velocity_rad_s",
     "a surface speed |ω| r of at most 500 m/s"),
    (HERTZ, "particles[0].radius_m=1e-9", "particles[0].radius_m", "expected a radius of 1e-06 to 1 m"),
    (SINGLE, "geometry[1]={kind = \"striker\", material = \"steel\", mass_kg = 5000.0, drop_height_m = 10.0}",
     "geometry[1].drop_height_m", "a drop energy m g h of at most 100000 J (drop-weight testers give at most "
     "about 0.5 kJ), got 490500 J"),
    (SINGLE, "geometry[1].impact_energy_J_kg=2e5", "geometry[1].impact_energy_J_kg",
     "a specific impact energy of at most 125000 J/kg"),
    (TARGET, "geometry[0].impact_energy_J_kg=1e6", "geometry[0].impact_energy_J_kg", "got 1e+06 J/kg"),
    (SINGLE, "simulation.gravity_m_s2=[0, 0, -1e5]", "simulation.gravity_m_s2", "at most 10000 m/s²"),
    (SINGLE, "particles[0].position_m=[0, 0, 2e3]", "particles[0].position_m", "within ±1000 m"),
    (BED, "particles[0].count=20000000", "particles[0].count", "at most 1e+07 particles"),
    (SINGLE, "simulation.capacity=20000000", "simulation.capacity", "got 2e+07 particles"),
])
def test_values_no_lab_test_has_are_refused_on_loading(scene_file, override, key, words):
    problem = _refused(scene_file, [override], at_load=True)
    assert problem.path == key and words in problem.message, str(problem)


def test_a_bed_given_by_mass_is_bounded_by_its_expected_count():
    def by_mass(raw):
        del raw["particles"][0]["count"]
        raw["particles"][0]["mass_kg"] = 1.0e4
    problem = _refused(BED, mutate=by_mass, at_load=True)
    # 10 t of particles of 0.237 g on average (2700 kg/m³, 4.75-6.3 mm, the two classes of equal mass
    # drawn 40:60 by number, E[d³] of each for d uniform in its class): 4.2e7 of them
    assert problem.path == "particles[0].mass_kg" and "got 4.21165e+07 particles" in problem.message


def test_a_striker_energy_that_needs_a_tower_is_refused_once_the_particle_mass_is_known():
    # Eq. 2 with a 10 g striker: h = Ek m̄p / (m g) = 1e5 J/kg x 34 g / (0.01 kg x 9.81 m/s²) = 35 km
    problem = _refused(SINGLE, ["geometry[1].impact_energy_J_kg=1e5", "geometry[1].mass_kg=0.01"])
    assert problem.path == "geometry[1].impact_energy_J_kg"
    assert "a drop height h = Ek m̄p / (m g) (Eq. 2) of at most 100 m" in problem.message
    assert "got 34784.6 m" in problem.message


# -- a time step set by the user -------------------------------------------------------------

def test_a_time_step_beyond_the_rayleigh_limit_is_refused():
    problem = _refused(HERTZ, ["simulation.dt_s=1e-5"])
    assert problem.path == "simulation.dt_s"
    assert "0.3 x the Rayleigh time 1.293e-05 s" in problem.message and "= 3.879e-06 s" in problem.message


def test_a_time_step_that_cannot_resolve_the_contact_is_refused_or_warned():
    # Hertz (Johnson 1985, §11.4), glass on glass, R* = 5 mm, m* = 5.86 g, Y* = 25 GPa:
    # ±450 m/s: t_c = 2.8683 (m*²/(R* Y*² v))^(1/5) = 18.8 µs, 4.9 steps of 3.87 µs (< 5: refused)
    problem = _refused(HERTZ, ["simulation.dt_s=3.87e-6", "particles[0].velocity_m_s=[450, 0, 0]",
                               "particles[1].velocity_m_s=[-450, 0, 0]"])
    assert problem.path == "simulation.dt_s" and "4.9 steps" in problem.message
    assert "at 900 m/s" in problem.message and "duration 1.884e-05 s" in problem.message
    assert "at least 5 steps" in problem.message
    # ±30 m/s: 32.4 µs, 8.4 steps (5 to 10: a warning, the run goes on)
    (warning,) = _warnings(HERTZ, ["simulation.dt_s=3.87e-6", "particles[0].velocity_m_s=[30, 0, 0]",
                                   "particles[1].velocity_m_s=[-30, 0, 0]"])
    assert warning.path == "simulation.dt_s" and "8.4 steps" in warning.message
    assert _warnings(HERTZ, ["simulation.dt_s=1e-6"]) == []   # 40 steps at the scene's ±10 m/s


def test_an_impact_beyond_the_engine_overlap_limit_is_warned_of():
    # ±100 m/s, glass on glass: δmax = (15 m* v² / (16 Y* √R*))^(2/5) = 1.73 mm, 17 % of the radius;
    # the engine stops a run at 10 % (a warning: damping makes the peak smaller)
    (warning,) = _warnings(HERTZ, ["particles[0].velocity_m_s=[100, 0, 0]", "particles[1].velocity_m_s=[-100, 0, 0]"])
    assert warning.path == "particles[0].velocity_m_s"
    assert "at 200 m/s compressing the smallest particles of 'glass' and 'glass' by 17%" in warning.message
    # the striker of a drop weight, at its exact impact speed, on a particle as soft as rubber
    (warning,) = _warnings(SINGLE, ["materials[0].young_modulus_Pa=1e6"])
    assert warning.path == "geometry[1].impact_energy_J_kg"
    assert "the striker's impact, sqrt(2 g h) at 1.652 m/s compressing the smallest particle of 'granulite' " \
           "on the striker by 24%" in warning.message


def test_validate_prints_a_warning_and_passes(capsys):
    from breakdem.cli import main

    code = main(["validate", str(HERTZ), "--set", "simulation.dt_s=3.87e-6",
                 "--set", "particles[0].velocity_m_s=[100, 0, 0]"])
    err = capsys.readouterr().err
    assert code == 0 and f"warning: {HERTZ}: simulation.dt_s: expected a time step" in err


def test_validate_refuses_with_exit_2(capsys):
    from breakdem.cli import main

    code = main(["validate", str(SINGLE), "--set", "particles[0].position_m=[0, 0, -0.001]"])
    err = capsys.readouterr().err
    assert code == 2 and f"{SINGLE}: particles[0].position_m: expected particles on the inner side" in err


def test_run_refuses_an_implausible_scene_before_making_its_output_folder(tmp_path, capsys):
    from breakdem.cli import main

    out = tmp_path / "out"
    code = main(["run", str(SINGLE), "--out", str(out), "--quiet",
                 "--set", "particles[0].position_m=[0, 0, -0.001]"])
    assert code == 2 and not out.exists()
    assert "particles[0].position_m: expected particles on the inner side" in capsys.readouterr().err


def test_the_readme_lists_the_bounds_of_the_code():
    readme = (ROOT / "scenes" / "README.md").read_text()
    section = readme.split("## What validation checks")[1].split("\n## ")[0]
    p = plausibility
    for text in (f"at most {p.MAX_SPEED_M_S:g} m/s", f"at most {p.MAX_DROP_HEIGHT_M:g} m",
                 f"at most {p.MAX_INITIAL_OVERLAP * 100:g} % of the smaller radius",
                 f"at most {p.MAX_DT_RAYLEIGH_FRACTION:g} Rayleigh times",
                 f"at least {p.MIN_STEPS_PER_CONTACT} steps",
                 f"{p.MIN_STEPS_PER_CONTACT} to {p.WARN_STEPS_PER_CONTACT} steps",
                 f"at most {p.MAX_SPECIFIC_ENERGY_J_KG / 1e3:g} kJ/kg", f"at most {p.MAX_DROP_ENERGY_J / 1e3:g} kJ"):
        assert text in section, text
