"""Chung & Ooi (2011) tests 1 and 2: elastic normal impacts against Hertz theory.

C.Y. Chung, J.Y. Ooi, Granular Matter 13 (2011) 643–656 (parameters in
docs/contact.md).  e = 1, μ = 0, no gravity.  Theory (Hertz,
Johnson 1985 §11.4): δ_max = (15 m* v0² / (16 Y* √R*))^(2/5),
F_max = 4/3 Y* √R* δ_max^(3/2), t_c = 2.9432 δ_max / v0 (v0 the approach
speed).  The time step is t_c/400: the peak
force and overlap are then sampled within (π/400)²/2 ≈ 3e-5 of their maxima
and the duration, counted in whole steps, within 1/400 = 0.25 %; the
1 % tolerance of the benchmark leaves room for the integration error of
velocity Verlet.
"""

import math

import numpy as np
import pytest

from breakdem.contact.timestep import hertz_contact_duration, hertz_peak_overlap

STEPS_PER_CONTACT = 400


def _impact(ti_arch, material, R, speeds, wall):
    """Run one impact; returns (peak force, peak overlap, duration, Y*, R*, m*, v0)."""
    from breakdem.engine.simulation import Simulation

    name, E, nu, rho = material
    m = 4.0 / 3.0 * math.pi * R ** 3 * rho
    if wall:
        Y, R_eff, m_eff, v0 = E / (1.0 - nu ** 2), R, m, speeds
    else:
        Y, R_eff, m_eff, v0 = E / (2.0 * (1.0 - nu ** 2)), R / 2.0, m / 2.0, 2.0 * speeds
    t_c = hertz_contact_duration(Y, R_eff, m_eff, v0)
    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0.0, 0.0, 0.0), dt=t_c / STEPS_PER_CONTACT)
    mat = sim.add_material(name, rho, E, nu)
    gap = 2.0 * v0 * sim.dt  # contact starts after a couple of steps
    if wall:
        rigid = sim.add_material("rigid", rho, math.inf, 0.3)
        sim.set_contact(mat, rigid, restitution=1.0, friction=0.0)
        sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), rigid)
        sim.add_particles([[0.0, 0.0, R + gap]], R, mat, velocity=[[0.0, 0.0, -speeds]])
    else:
        sim.set_contact(mat, mat, restitution=1.0, friction=0.0)
        sim.add_particles([[-R - gap / 2, 0, 0], [R + gap / 2, 0, 0]], R, mat,
                          velocity=[[speeds, 0, 0], [-speeds, 0, 0]])
    peak_force = peak_overlap = 0.0
    steps_in_contact = 0
    for _ in range(3 * STEPS_PER_CONTACT):
        sim.step(1)
        c = sim.contacts()
        if len(c["i"]):
            steps_in_contact += 1
            peak_force = max(peak_force, float(c["normal_force"].max()))
            peak_overlap = max(peak_overlap, float(c["overlap"].max()))
        elif steps_in_contact:
            break
    return peak_force, peak_overlap, steps_in_contact * sim.dt, Y, R_eff, m_eff, v0


GLASS = ("glass", 4.8e10, 0.20, 2800.0)
LIMESTONE = ("limestone", 2.0e10, 0.25, 2500.0)
AL_ALLOY = ("Al alloy", 7.0e10, 0.30, 2699.0)
MG_ALLOY = ("Mg alloy", 4.0e10, 0.35, 1800.0)


@pytest.mark.taichi
@pytest.mark.parametrize("material, wall, R, speed", [
    (GLASS, False, 0.010, 10.0),       # test 1: two spheres, ±10 m/s each
    (LIMESTONE, False, 0.010, 10.0),
    (AL_ALLOY, True, 0.10, 0.2),       # test 2: sphere on a rigid plane at 0.2 m/s
    (MG_ALLOY, True, 0.10, 0.2),
])
def test_hertz_peak_force_overlap_and_duration(ti_arch, material, wall, R, speed):
    force, overlap, duration, Y, R_eff, m_eff, v0 = _impact(ti_arch, material, R, speed, wall)
    delta_max = hertz_peak_overlap(Y, R_eff, m_eff, v0)
    force_max = 4.0 / 3.0 * Y * math.sqrt(R_eff) * delta_max ** 1.5
    t_c = 2.9432 * delta_max / v0
    # the closed forms are consistent with each other (2.8683 vs 2.9432 form of t_c)
    assert hertz_contact_duration(Y, R_eff, m_eff, v0) == pytest.approx(t_c, rel=1e-3)
    assert force == pytest.approx(force_max, rel=0.01)
    assert overlap == pytest.approx(delta_max, rel=0.01)
    assert duration == pytest.approx(t_c, rel=0.01)


def test_published_values_of_test_1():
    """Chung & Ooi (2011) Table 3 orders of magnitude for glass: δ_max ≈ 2.7e-4 m, F_max ≈ 1.1e4 N, t_c ≈ 4e-5 s."""
    E, nu, rho, R = GLASS[1], GLASS[2], GLASS[3], 0.010
    m = 4.0 / 3.0 * math.pi * R ** 3 * rho
    Y = E / (2.0 * (1.0 - nu ** 2))
    delta = hertz_peak_overlap(Y, R / 2, m / 2, 20.0)
    assert delta == pytest.approx(2.741e-4, rel=1e-3)
    assert 4.0 / 3.0 * Y * math.sqrt(R / 2) * delta ** 1.5 == pytest.approx(1.0697e4, rel=1e-3)
    assert hertz_contact_duration(Y, R / 2, m / 2, 20.0) == pytest.approx(4.03e-5, rel=2e-3)
    assert np.isfinite(delta)
