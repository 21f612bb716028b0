"""Particle–rigid-body contacts damp with the reduced mass m* = m M / (m + M).

The Tsuji/LIGGGHTS damping γ = −2 √(5/6) β √(S m*) (kernels/contact_laws.py)
gives the set restitution e only with the m* of the two bodies in contact.
Against a fixed or prescribed wall m* = m (M infinite); against a free rigid
body (a striker, a plate) free along the contact normal m* = m M / (m + M),
and m again where the body is locked along the normal.  Checked here in the two-body
centre-of-mass frame: a sphere hits a free plate of comparable mass, and the
relative rebound speed over the approach speed must be e, within the 2 % of
Chung & Ooi's restitution test (tests/contact/test_chung_ooi.py, same dt = t_c/100).
With m* = m the damping is √(1 + m/M) too strong (e = 0.5, M = m: 0.39).
"""

import math

import numpy as np
import pytest

from breakdem.contact import laws as cl
from breakdem.contact import theory as ct
from breakdem.engine.simulation import Simulation

pytestmark = pytest.mark.taichi

RADIUS = 2.5e-3
DENSITY, YOUNG, POISSON = 3900.0, 3.8e11, 0.23      # aluminium oxide (tests/contact/test_chung_ooi.py)
SPEED = 3.9


@pytest.mark.parametrize("restitution", [0.3, 0.7])
def test_sphere_on_free_plate_rebounds_with_e_in_the_centre_of_mass_frame(ti_arch, restitution):
    m = 4.0 / 3.0 * math.pi * RADIUS ** 3 * DENSITY
    masses = (m, 4.0 * m)
    Y_eff = cl.effective_youngs_modulus(YOUNG, POISSON, math.inf, 0.25)
    t_c = ct.hertz_contact_time(Y_eff, RADIUS, m * masses[0] / (m + masses[0]), SPEED)
    sim = Simulation(arch=ti_arch, gravity=(0.0, 0.0, 0.0), capacity=16, dt=t_c / 100, seed=0)
    plate = sim.add_material("plate", density=7000.0, young_modulus=math.inf, poisson_ratio=0.25)
    sphere = sim.add_material("sphere", density=DENSITY, young_modulus=YOUNG, poisson_ratio=POISSON)
    sim.set_contact(sphere, plate, restitution=restitution, friction=0.0)
    sim.set_contact(sphere, sphere, restitution=restitution, friction=0.0)
    bodies = []
    for k, M in enumerate(masses):
        # one plate per sphere, stacked along z: a sphere is behind every plate but its own
        # (a centre behind a plane is no contact of it), and 10 r from the others
        body = sim.add_body("rigid", mass=M, free_axes=(0, 0, 1))
        z0 = 10.0 * RADIUS * k
        sim.add_plane((0.0, 0.0, z0), (0.0, 0.0, 1.0), plate, body=body)
        sim.add_particles(np.array([[0.0, 0.0, z0 + RADIUS]]), RADIUS, sphere, velocity=np.array([[0, 0, -SPEED]]))
        bodies.append(body)
    sim.step(int(math.ceil(1.6 * ct.hertz_contact_time(Y_eff, RADIUS, m, SPEED) / sim.dt)) + 10)
    assert len(sim.contacts()["i"]) == 0, "still in contact: run longer"
    p = sim.particles()
    order = np.argsort(p["id"])
    v_sphere = p["velocity"][order][:, 2]
    for k, (M, body) in enumerate(zip(masses, bodies)):
        v_plate = sim.body(body)["velocity"][2]
        # momentum of the pair is conserved (the contact force acts on both)
        assert m * v_sphere[k] + M * v_plate == pytest.approx(-m * SPEED, rel=1e-9)
        e = (v_sphere[k] - v_plate) / SPEED
        assert e == pytest.approx(restitution, rel=0.02), (M / m, e)


def test_rigid_plate_locked_along_the_normal_damps_like_a_fixed_wall(ti_arch):
    """A rigid plate free only along x (perpendicular to the normal z): the sphere cannot move it
    along the normal, so m* = m (mobility f = Σ a_k n_k² = 0) and the rebound is e against the
    plate, as against a fixed wall (2 %, as above); with m M/(m + M) it would be
    e = 0.62 instead of the 0.5 set (M = m, measured)."""
    restitution = 0.5
    m = 4.0 / 3.0 * math.pi * RADIUS ** 3 * DENSITY
    Y_eff = cl.effective_youngs_modulus(YOUNG, POISSON, math.inf, 0.25)
    t_c = ct.hertz_contact_time(Y_eff, RADIUS, m, SPEED)
    sim = Simulation(arch=ti_arch, gravity=(0.0, 0.0, 0.0), capacity=16, dt=t_c / 100, seed=0)
    plate = sim.add_material("plate", density=7000.0, young_modulus=math.inf, poisson_ratio=0.25)
    sphere = sim.add_material("sphere", density=DENSITY, young_modulus=YOUNG, poisson_ratio=POISSON)
    sim.set_contact(sphere, plate, restitution=restitution, friction=0.0)
    body = sim.add_body("rigid", mass=m, free_axes=(1, 0, 0))
    sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), plate, body=body)
    sim.add_particles(np.array([[0.0, 0.0, RADIUS]]), RADIUS, sphere, velocity=np.array([[0, 0, -SPEED]]))
    sim.step(int(math.ceil(1.6 * t_c / sim.dt)) + 10)
    assert len(sim.contacts()["i"]) == 0, "still in contact: run longer"
    assert sim.body(body)["velocity"][2] == 0.0                 # locked along z
    e = sim.particles()["velocity"][0, 2] / SPEED
    assert e == pytest.approx(restitution, rel=0.02)
