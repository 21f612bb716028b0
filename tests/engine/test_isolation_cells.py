"""Isolation cells: independent tests side by side in one simulation (kernels/particles.py, bodies.py).

Two checks: particles of different cells never touch, even when they
overlap in space; and a campaign of per-cell strikers (``add_cell_planes``)
reproduces, cell by cell, the same drop weights simulated one at a time.
The second is an identity of the physics, not an approximation: each cell
sees exactly the forces of its own test.  The arithmetic differs only in
where a plane's point is stored (its body's displacement instead of the
wall's point), so the tolerance is round-off: 1e-12 relative in f64 after
hundreds of steps; 1e-5 in f32.
"""

import numpy as np
import pytest

pytestmark = pytest.mark.taichi

R = 0.01


def _rtol():
    import os

    return 1e-5 if os.environ.get("BREAKDEM_TEST_PRECISION", "f64") == "f32" else 1e-12


def _simulation(ti_arch, max_bodies=16):
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, gravity=(0, 0, -9.81), capacity=16, dt_safety=0.2, seed=1,
                     max_bodies=max_bodies)
    rock = sim.add_material("rock", 2700.0, 7.0e10, 0.25)
    steel = sim.add_material("steel", 7850.0, 2.08e11, 0.3)
    for a, b in ((rock, rock), (rock, steel), (steel, steel)):
        sim.set_contact(a, b, restitution=0.5, friction=0.5)
    sim.add_plane((0, 0, 0), (0, 0, 1), steel)   # the anvil of every cell
    return sim, rock, steel


def test_particles_of_different_cells_do_not_touch(ti_arch):
    sim, rock, _ = _simulation(ti_arch)
    # two spheres overlapping by 5 % of a radius, at rest above the anvil
    sim.add_particles([[0.0, 0.0, 0.05], [0.0, 0.0, 0.05 + 1.95 * R]], R, rock, cell=[0, 1])
    sim.step(1)
    assert len(sim.contacts()["i"]) == 0
    force = sim.particles()["force"]
    np.testing.assert_allclose(force[:, :2], 0.0, atol=0.0)
    # in one cell the same two spheres push each other apart
    same, rock2, _ = _simulation(ti_arch)
    same.add_particles([[0.0, 0.0, 0.05], [0.0, 0.0, 0.05 + 1.95 * R]], R, rock2)
    same.step(1)
    assert len(same.contacts()["i"]) == 1


def test_per_cell_strikers_reproduce_the_tests_run_one_at_a_time(ti_arch):
    speeds = (-2.0, -3.0, -1.2)
    face = 2 * R + 1e-5
    campaign, rock, steel = _simulation(ti_arch)
    # every cell at the same place: only the cells keep the tests apart
    campaign.add_particles(np.tile([0.0, 0.0, R], (3, 1)), R, rock, cell=[0, 1, 2])
    strikers = campaign.add_cell_planes(np.tile([0.0, 0.0, face], (3, 1)), (0, 0, -1), steel, [5.0, 5.0, 1.0],
                                        velocities=[[0, 0, v] for v in speeds])
    singles = []
    for v, mass in zip(speeds, (5.0, 5.0, 1.0)):
        sim, rock1, steel1 = _simulation(ti_arch)
        sim.add_particles([[0.0, 0.0, R]], R, rock1)
        singles.append((sim, sim.add_plane((0, 0, face), (0, 0, -1), steel1, kinematics="rigid", mass=mass,
                                           free_axes=(0, 0, 1), velocity=(0, 0, v))))
    peak = np.zeros(3)
    for _ in range(8):
        campaign.step(40)
        for sim, _ in singles:
            sim.step(40)
        bodies = campaign.cell_bodies(strikers)
        p = campaign.particles()
        order = np.argsort(p["cell"])
        for c, (sim, handle) in enumerate(singles):
            one = sim.body(handle)
            q = sim.particles()
            np.testing.assert_allclose(p["position"][order][c], q["position"][0], rtol=_rtol(), atol=1e-15)
            np.testing.assert_allclose(p["velocity"][order][c], q["velocity"][0], rtol=_rtol(), atol=1e-12)
            np.testing.assert_allclose(bodies["velocity"][c], one["velocity"], rtol=_rtol(), atol=1e-12)
            np.testing.assert_allclose(bodies["force"][c], one["force"], rtol=_rtol(), atol=1e-9)
            peak[c] = max(peak[c], bodies["force"][c, 2])
    assert np.all(peak > 0.0), peak                                    # every striker hit its particle
    assert np.all(campaign.cell_bodies(strikers)["velocity"][:, 2] > 0.0)   # and rebounded


def test_a_parked_striker_holds_still_and_a_cell_without_its_body_is_refused(ti_arch):
    sim, rock, steel = _simulation(ti_arch)
    sim.add_particles([[0.0, 0.0, R], [0.1, 0.0, R]], R, rock, cell=[0, 1])
    strikers = sim.add_cell_planes([[0.0, 0.0, 3 * R], [0.1, 0.0, 3 * R]], (0, 0, -1), steel, 2.0)
    sim.set_cell_bodies(strikers, positions=[[0.1, 0.0, 5 * R]], velocities=[[0, 0, 0]],
                        free_axes=[[0, 0, 0]], cells=[1])
    sim.step(200)
    z = sim.cell_bodies(strikers)["position"][:, 2]
    assert z[0] < 3 * R and z[1] == 5 * R, z          # cell 0's striker falls, cell 1's is held
    other, rock2, steel2 = _simulation(ti_arch)
    other.add_particles([[0.0, 0.0, R]], R, rock2, cell=[2])
    other.add_cell_planes([[0.0, 0.0, 3 * R]] * 2, (0, 0, -1), steel2, 2.0)
    with pytest.raises(ValueError, match="isolation cell 2 meets a per-cell wall of 2 cells"):
        other.step(1)
    with pytest.raises(ValueError, match="at most 16 bodies"):
        other.add_cell_planes(np.zeros((20, 3)), (0, 0, -1), steel2, 2.0)


def test_particles_per_cell_counts_the_live_particles_of_each_cell(ti_arch):
    """The device count (kernels/particle_views.py) against the host copy of every particle,
    before and after a removal and a set-up (removed particles move behind the live ones)."""
    sim, rock, _ = _simulation(ti_arch)
    cells = [0, 2, 2, 5, 2, 0]
    ids = sim.add_particles(np.c_[np.arange(6) * 3 * R, np.zeros(6), np.full(6, 2 * R)], R, rock, cell=cells)
    np.testing.assert_array_equal(sim.particles_per_cell(7), np.bincount(cells, minlength=7))
    sim.remove_particles(ids[[1, 3]])
    sim.step(1)
    expected = np.bincount(sim.particles()["cell"], minlength=7)
    np.testing.assert_array_equal(expected, [2, 0, 2, 0, 0, 0, 0])
    np.testing.assert_array_equal(sim.particles_per_cell(7), expected)
    np.testing.assert_array_equal(sim.particles_per_cell(2), [2, 0])     # cells past the array: not counted


def test_place_particles_puts_a_particle_back_at_rest_with_a_fresh_wall_history(ti_arch):
    """A campaign's survivor is put back on its anvil before its next impact: position and both
    velocities as given, its wall contact starting afresh (no tangential spring, no remembered
    overlap): it then rests like a particle just placed there; an id that is not live is refused."""
    sim, rock, _ = _simulation(ti_arch)
    a, _ = sim.add_particles([[0.0, 0.0, R], [0.1, 0.0, R]], R, rock, cell=[0, 1])
    # sliding on the anvil at its resting overlap under gravity (4.4e-8 m): a tangential spring
    sim.place_particles([a], [[0.0, 0.0, R - 4.4e-8]], velocity=[[0.3, 0.0, 0.0]])
    sim.step(200)
    # pressed 1e-6 m into the anvil, so that the contact goes on: its history must restart
    sim.place_particles([a], [[0.02, 0.01, R - 1e-6]])
    c = sim.add_particles([[0.2, 0.0, R - 1e-6]], R, rock, cell=[2])[0]     # just placed, for comparison
    p = sim.particles()
    k = int(np.flatnonzero(p["id"] == a)[0])
    np.testing.assert_array_equal(p["position"][k], [0.02, 0.01, R - 1e-6])
    np.testing.assert_array_equal(p["velocity"][k], 0.0)
    np.testing.assert_array_equal(p["angular_velocity"][k], 0.0)
    sim.step(50)
    p = sim.particles()
    moved, fresh = (int(np.flatnonzero(p["id"] == i)[0]) for i in (a, c))
    # both settle on the anvil alike: no force left from the earlier sliding contact (round-off:
    # the positions differ in x and y)
    np.testing.assert_allclose(p["velocity"][moved], p["velocity"][fresh], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(p["angular_velocity"][moved], p["angular_velocity"][fresh], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(p["position"][moved] - [0.02, 0.01, 0.0], p["position"][fresh] - [0.2, 0.0, 0.0],
                               rtol=0.0, atol=1e-12)
    with pytest.raises(ValueError, match="no live particle"):
        sim.place_particles([a + 100], [[0.0, 0.0, R]])
