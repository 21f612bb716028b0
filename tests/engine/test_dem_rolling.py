"""Rolling resistance (Ai, Chen, Rotter & Ooi 2011, type A: constant directional torque)."""

import math

import numpy as np
import pytest


@pytest.mark.taichi
def test_rolling_sphere_decelerates_at_five_sevenths_mu_r_g(ti_arch):
    """A sphere rolling without slip on a plane under a constant rolling torque μ_r R |F_n| slows at
    a = (5/7) μ_r g (m a = −F, I α = F R − μ_r R m g, a = α R, I = 2/5 m R²).  The contact springs
    add a small oscillation; over 0.1 s the mean deceleration is within 2 %."""
    from breakdem.engine.simulation import Simulation

    g, R, mu_r, v0 = 9.81, 0.01, 0.05, 0.5
    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0.0, 0.0, -g), dt_safety=0.2)
    rubber = sim.add_material("stiff rubber", 1200.0, 1.0e7, 0.3)
    floor = sim.add_material("floor", 1200.0, math.inf, 0.3)
    sim.set_contact(rubber, floor, restitution=0.3, friction=0.8, rolling_friction=mu_r)
    sim.add_plane((0, 0, 0), (0, 0, 1), floor)
    m = 4.0 / 3.0 * math.pi * R ** 3 * 1200.0
    Y = 1.0e7 / (1 - 0.3 ** 2)
    resting = (m * g / (4.0 / 3.0 * Y * math.sqrt(R))) ** (2.0 / 3.0)  # static Hertz overlap
    sim.add_particles([[0, 0, R - resting]], R, rubber, velocity=[[v0, 0, 0]],
                      angular_velocity=[[0, v0 / R, 0]])
    sim.run(0.02)  # let the contact settle
    t1, v1 = sim.time, sim.particles()["velocity"][0, 0]
    sim.run(0.1)
    t2, v2 = sim.time, sim.particles()["velocity"][0, 0]
    deceleration = (v1 - v2) / (t2 - t1)
    assert deceleration == pytest.approx(5.0 / 7.0 * mu_r * g, rel=0.02)
    assert np.isfinite(v2) and v2 > 0.0
