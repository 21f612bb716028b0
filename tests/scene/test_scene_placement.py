"""Initial particles of scene populations and the test devices (Tavares 2022, Eqs. 1-2). No Taichi."""

import math

import meshio
import numpy as np
import pytest

from breakdem.scene import load_scene, validate_file
from breakdem.scene.devices import (drop_height_for_energy, projection_speed, specific_energy_of_drop,
                                    striker_start, target_velocity)
from breakdem.scene.placement import PlacementError, place_particles
from support.paths import REPO, SCENES

ROOT = REPO


def _no_overlap(placed):
    d = np.linalg.norm(placed.position[:, None] - placed.position[None], axis=2)
    gap = d - (placed.radius[:, None] + placed.radius[None])
    np.fill_diagonal(gap, np.inf)
    return gap.min() >= 0.0


def test_eq2_drop_height_round_trip():
    # 36 J/kg on a 28.9 mm granulite sphere (2700 kg/m³: 34.1 g) by a 5 kg striker:
    # h = Ek mp / (m g) = 36 * 0.0341 / (5 * 9.81) = 25.0 mm
    mp = 2700 * math.pi / 6 * 0.0289 ** 3
    h = drop_height_for_energy(36.0, 5.0, mp, 9.81)
    assert h == pytest.approx(36.0 * mp / (5.0 * 9.81), rel=1e-15)
    assert specific_energy_of_drop(h, 5.0, mp, 9.81) == pytest.approx(36.0, rel=1e-14)
    assert projection_speed(100.0) == pytest.approx(math.sqrt(200.0), rel=1e-15)   # Eq. 1


def test_striker_starts_above_the_particle_with_its_impact_speed():
    scene = load_scene(SCENES / "drop_weight_single.toml")
    placed = place_particles(scene)
    masses = placed.mass({n: m.density for n, m in scene.materials.items()})
    start = striker_start(scene.striker(), placed.position, placed.radius, masses,
                          scene.simulation.gravity)
    top = placed.position[0, 2] + placed.radius[0]
    gap = 0.01 * placed.radius[0]       # the documented default gap
    assert start.face_height == pytest.approx(top + gap, rel=1e-15)
    # the scene gives the striker by its Eq. 2 specific energy: the start reproduces it
    assert scene.striker().impact_energy == pytest.approx(200.0, rel=1e-15)
    assert start.specific_energy == pytest.approx(scene.striker().impact_energy, rel=1e-12)
    # falling the gap from the start speed gives exactly the free-fall speed sqrt(2 g h)
    g = 9.81
    assert math.sqrt(start.velocity ** 2 + 2 * g * gap) == pytest.approx(
        math.sqrt(2 * g * start.drop_height), rel=1e-12)
    assert start.velocity < 0.0


def test_target_velocity_points_at_the_target():
    target = load_scene(SCENES / "projectile_target.toml").target()
    np.testing.assert_allclose(target_velocity(target), [0, 0, -math.sqrt(200.0)], rtol=1e-15)


def test_size_class_particles_fit_their_region_without_overlap():
    scene = load_scene(SCENES / "projectile_target.toml")
    placed = place_particles(scene)
    pop = scene.particles[0]
    assert len(placed) == pop.count
    d = 2 * placed.radius
    assert np.all((d >= pop.sieve_lower) & (d <= pop.sieve_upper))
    assert np.all(placed.position - placed.radius[:, None] >= np.array(pop.region_lower))
    assert np.all(placed.position + placed.radius[:, None] <= np.array(pop.region_upper))
    assert _no_overlap(placed)


def test_placement_is_deterministic_for_a_seed():
    scene = load_scene(SCENES / "drop_weight_bed.toml", small=True)
    a, b = place_particles(scene), place_particles(scene)
    np.testing.assert_array_equal(a.position, b.position)
    other = load_scene(SCENES / "drop_weight_bed.toml", small=True, overrides=["simulation.seed=8"])
    assert not np.array_equal(place_particles(other).position, a.position)


@pytest.mark.parametrize("placement", ["packed", "poured"])
def test_bed_size_distribution_follows_the_mass_fractions(placement):
    # 2000 particles in two classes of equal mass fraction: each class's share of the mass is 1/2
    # within sampling error (binomial-like scatter of a few %; 0.05 is > 3 standard deviations)
    scene = load_scene(SCENES / "drop_weight_bed.toml", overrides=[
        "particles[0].count=2000", f'particles[0].placement="{placement}"',
        "particles[0].region_upper_m=[0.2, 0.2, 0.2]", "particles[0].region_lower_m=[-0.2,-0.2,0]"])
    placed = place_particles(scene)
    d = 2 * placed.radius
    mass = d ** 3
    coarse = mass[d >= 5.6e-3].sum() / mass.sum()
    assert coarse == pytest.approx(0.5, abs=0.05)
    assert np.all((d >= 4.75e-3) & (d <= 6.3e-3))
    assert _no_overlap(placed)


def test_bed_by_mass_reaches_the_mass():
    import tomllib
    from breakdem.scene import SceneError, scene_from_dict

    raw = tomllib.loads((SCENES / "drop_weight_bed.toml").read_text())
    bed = raw["particles"][0]
    bed["mass_kg"] = 0.05
    with pytest.raises(SceneError, match="exactly one of count, mass_kg"):
        scene_from_dict(raw, "bed.toml", SCENES)
    del bed["count"]
    bed["region_lower_m"], bed["region_upper_m"] = [-0.1, -0.1, 0.0], [0.1, 0.1, 0.1]
    scene = scene_from_dict(raw, "bed.toml", SCENES)
    placed = place_particles(scene)
    mass = placed.mass({"granulite": 2700.0})
    # particles are added until the mass is reached: it is exceeded by less than one particle
    assert 0.05 <= mass.sum() < 0.05 + mass.max()


def test_region_too_small_is_a_clear_error():
    scene = load_scene(SCENES / "projectile_target.toml", overrides=[
        "particles[0].count=500", "particles[0].region_upper_m=[0.02, 0.02, 0.008]"])
    with pytest.raises(PlacementError, match=r"particles\[0\].*enlarge the region"):
        place_particles(scene)


def test_a_region_too_small_is_a_scene_error_at_the_population(capsys):
    # what `breakdem validate` and `breakdem run` report: file, key path of the population, why
    from breakdem.cli import main
    from breakdem.scene import SceneError
    from breakdem.scene.plausibility import place_checked

    path = SCENES / "projectile_target.toml"
    scene = load_scene(path, overrides=["particles[0].count=500",
                                        "particles[0].region_upper_m=[0.02, 0.02, 0.008]"])
    with pytest.raises(SceneError) as info:
        place_checked(scene)
    (problem,) = info.value.problems
    assert (problem.file, problem.path) == (str(path), "particles[0]")
    assert problem.message.startswith("could not place particle") and "enlarge the region" in problem.message
    assert main(["validate", str(path), "--set", "particles[0].count=500", "--set",
                 "particles[0].region_upper_m=[0.02, 0.02, 0.008]"]) == 2
    assert f"{path}: particles[0]: could not place particle" in capsys.readouterr().err


def test_a_readable_mesh_file_is_accepted(tmp_path):
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    meshio.write(tmp_path / "plate.stl", meshio.Mesh(points, [("triangle", np.array([[0, 1, 2]]))]))
    text = (SCENES / "hertz_two_spheres.toml").read_text()
    text += '\n[[geometry]]\nkind = "mesh"\nmaterial = "glass"\nfile = "plate.stl"\nscale = 0.01\n'
    (tmp_path / "s.toml").write_text(text)
    assert validate_file(tmp_path / "s.toml") == []
    mesh = load_scene(tmp_path / "s.toml").geometry[0]
    assert mesh.file == str((tmp_path / "plate.stl").resolve()) and mesh.scale == 0.01
