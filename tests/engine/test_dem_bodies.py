"""Wall bodies: a rigid flat-faced striker (drop weight), a prescribed-velocity plane, a free-falling body."""

import math

import numpy as np
import pytest
from support.materials import STEEL


def _sim(ti_arch, gravity=(0.0, 0.0, 0.0)):
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=4, gravity=gravity, dt_safety=0.1)
    steel = sim.add_material(*STEEL)
    rock = sim.add_material("limestone", 2500.0, 2.0e10, 0.25)
    sim.set_contact(steel, rock, restitution=1.0, friction=0.0)
    sim.set_contact(rock, rock, restitution=1.0, friction=0.0)
    return sim, steel, rock


@pytest.mark.taichi
def test_rigid_striker_hits_a_free_sphere_like_a_1d_elastic_collision(ti_arch):
    """Striker of mass M (one plane facing down, guided along z) at v0 onto a free sphere of mass m,
    e = 1: after the impact v_M = (M − m)/(M + m) v0 and v_m = 2M/(M + m) v0 (momentum and energy
    conservation).  Velocity Verlet conserves momentum exactly (equal and opposite forces) and the
    energy to O(dt²) (~0.1 % here), hence the 0.5 % tolerance."""
    sim, steel, rock = _sim(ti_arch)
    R, v0 = 0.01, -1.0
    m = 4.0 / 3.0 * math.pi * R ** 3 * 2500.0
    M = 3.0 * m
    striker = sim.add_plane((0.0, 0.0, R + 1e-5), (0.0, 0.0, -1.0), steel, kinematics="rigid", mass=M,
                            velocity=(0.0, 0.0, v0), free_axes=(0, 0, 1))
    sim.add_particles([[0.0, 0.0, 0.0]], R, rock)
    sim.run(3e-4)  # the contact lasts ~8e-5 s
    assert len(sim.contacts()["i"]) == 0  # the impact is over
    v_striker = sim.body(striker)["velocity"][2]
    v_sphere = sim.particles()["velocity"][0, 2]
    assert v_striker == pytest.approx((M - m) / (M + m) * v0, rel=5e-3)
    assert v_sphere == pytest.approx(2.0 * M / (M + m) * v0, rel=5e-3)
    # momentum exactly (to rounding): the body force is the reaction of the particle's contact force
    assert M * v_striker + m * v_sphere == pytest.approx(M * v0, rel=1e-9)


@pytest.mark.taichi
def test_rigid_body_falls_freely_and_a_prescribed_plane_moves_at_its_velocity(ti_arch):
    sim, steel, rock = _sim(ti_arch, gravity=(0.0, 0.0, -9.81))
    weight = sim.add_plane((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), steel, kinematics="rigid", mass=2.0)
    piston = sim.add_plane((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), steel, velocity=(-0.5, 0.0, 0.0))
    sim.add_particles([[-1.0, 0.0, 0.0]], 0.01, rock)  # far from both
    sim.step(1000 if ti_arch == "cpu" else 50)
    t = sim.time
    # velocity Verlet is exact for a constant acceleration
    np.testing.assert_allclose(sim.body(weight)["displacement"], [0.0, 0.0, -0.5 * 9.81 * t * t], rtol=1e-9)
    np.testing.assert_allclose(sim.body(weight)["velocity"], [0.0, 0.0, -9.81 * t], rtol=1e-9)
    np.testing.assert_allclose(sim.body(piston)["position"], [1.0 - 0.5 * t, 0.0, 0.0], rtol=1e-12)
    assert sim.body(piston)["kinematics"] == "prescribed"
    assert np.all(sim.body(weight)["force"] == 0.0)


@pytest.mark.taichi
def test_a_rebuild_clears_the_history_of_a_plane_left_out_of_reach(ti_arch):
    """A fixed plane farther than r + skin from a particle is skipped by the step until the next
    rebuild (kernels/wall_contacts.py, mark_far_walls), so the rebuild must leave the pair's history
    at zero: here a sphere pressed on a frictional floor (history: F_n, F_t, ξ, W all nonzero) is
    moved 10 radii up between two steps, as a particle that jumped by more than a skin would be."""
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0.0, 0.0, -9.81))
    rock = sim.add_material("limestone", 2500.0, 2.0e10, 0.25)
    sim.set_contact(rock, rock, restitution=0.5, friction=0.5)
    R = 0.01
    sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), rock)
    sim.add_particles([[0.0, 0.0, R - 1e-6]], R, rock, velocity=[[0.1, 0.0, 0.0]])
    sim.step(20)
    H = sim.H
    history = {name: getattr(H, name).to_numpy()[0, 0] for name in
               ("xi", "tangential_force", "force", "delta_prev", "normal_force_prev", "work")}
    assert all(np.any(value != 0.0) for value in history.values()), history
    for parity in (0, 1):
        sim.P.x[parity, 0] = [0.0, 0.0, 10.0 * R]
    sim._rebuild()
    assert H.far.to_numpy()[0] & 1 == 1
    for name in history:
        assert np.all(getattr(H, name).to_numpy()[0, 0] == 0.0), name
