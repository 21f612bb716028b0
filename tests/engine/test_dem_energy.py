"""Energy conservation and the per-contact normal-work bookkeeping of the engine."""

import math

import numpy as np
import pytest
from support.loading_work import peak_sampling_bound


def _bouncing_sphere(ti_arch, dt_safety):
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0.0, 0.0, -9.81), dt_safety=dt_safety)
    ball = sim.add_material("ball", 2500.0, 1.0e7, 0.3)
    rigid = sim.add_material("rigid", 2500.0, math.inf, 0.3)
    sim.set_contact(ball, rigid, restitution=1.0, friction=0.0)
    sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), rigid)
    R = 0.01
    sim.add_particles([[0.0, 0.0, 3.0 * R]], R, ball)
    return sim


@pytest.mark.taichi
def test_total_energy_drift_of_elastic_bouncing_below_0_1_percent(ti_arch):
    """e = 1, μ = 0: kinetic + gravitational + elastic energy over 10 bounces drifts < 0.1 %.

    Velocity Verlet is symplectic: the energy error stays bounded (it
    oscillates within a contact, O(dt²)) and does not accumulate.  dt =
    0.05 T_R gives ~45 steps per contact (at 0.1 T_R the drift is 0.13 %) at the impact speed of 0.63 m/s.
    """
    if ti_arch != "cpu":
        pytest.skip("30000 steps: CPU only (CI time); the kernels are those of the other Vulkan tests")
    sim = _bouncing_sphere(ti_arch, dt_safety=0.05)
    e0 = sim.energy()["total"]
    bounce_period = 2.0 * math.sqrt(2.0 * 0.02 / 9.81)
    n_steps = int(10 * bounce_period / sim.dt)
    energies, heights = [], []
    for _ in range(n_steps // 100):
        sim.step(100)
        energies.append(sim.energy()["total"])
        heights.append(sim.particles()["position"][0, 2])
    # it really bounced: down to the plane and back up, again and again
    heights = np.array(heights)
    assert np.count_nonzero(np.diff(np.sign(np.diff(heights))) > 0) >= 8  # at least 8 minima
    drift = np.max(np.abs(np.array(energies) - e0)) / e0
    print("energy drift", drift)
    assert drift < 1e-3, f"energy drift {drift:.2e}"
    # and the rebound height: still reaches the drop height (no dissipation)
    assert sim.particles()["position"][:, 2].max() <= 3.0 * 0.01 * (1 + 1e-3)


@pytest.mark.taichi
def test_head_on_impact_loading_work_split_and_stored_energy(ti_arch):
    """Two identical spheres, e = 1: each takes half of the normal loading work (Tavares 2022 Eq. 9
    counterpart, equal compliances), and the contact's work at peak compression equals the
    stored Hertz energy 8/15 Y* √R* δ_max^(5/2) (= ½ m* v0²).

    The work sums ½(F + F_prev) dδ step by step (trapezoid, error O(dt²));
    with ~400 steps per contact the tolerance 0.2 % is loose by a factor of ~10.
    """
    from breakdem.engine.simulation import Simulation
    from breakdem.contact.timestep import hertz_contact_duration

    E, nu, rho, R, v = 2.0e10, 0.25, 2500.0, 0.01, 1.0
    m = 4.0 / 3.0 * math.pi * R ** 3 * rho
    Y, R_eff, m_eff = E / (2 * (1 - nu ** 2)), R / 2, m / 2
    t_c = hertz_contact_duration(Y, R_eff, m_eff, 2 * v)
    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0, 0, 0), dt=t_c / 400)
    rock = sim.add_material("limestone", rho, E, nu)
    sim.set_contact(rock, rock, restitution=1.0, friction=0.0)
    sim.add_particles([[-R - 1e-7, 0, 0], [R + 1e-7, 0, 0]], R, rock, velocity=[[v, 0, 0], [-v, 0, 0]])
    best = None
    for _ in range(300):
        sim.step(1)
        c = sim.contacts()
        if len(c["i"]) and (best is None or c["overlap"][0] > best[0]):
            p = sim.particles()
            best = (c["overlap"][0], c["work"][0], c["normal_work_loading_i"][0],
                    c["normal_work_loading_j"][0], p["normal_work_loading"].copy())
    delta, work, share_i, share_j, per_particle = best
    stored = 8.0 / 15.0 * Y * math.sqrt(R_eff) * delta ** 2.5
    assert work == pytest.approx(stored, rel=2e-3)
    assert work == pytest.approx(0.5 * m_eff * (2 * v) ** 2, rel=2e-3)  # all kinetic energy stored
    assert share_i == pytest.approx(0.5 * work, rel=1e-12)
    assert share_j == pytest.approx(0.5 * work, rel=1e-12)
    np.testing.assert_allclose(per_particle, [0.5 * work, 0.5 * work], rtol=1e-9)


@pytest.mark.taichi
def test_per_particle_loading_work_sums_to_the_contacts_work(ti_arch):
    """A column of three spheres settling onto a rigid plane (contacts never open, e = 0.1):
    Σ particles normal_work_net = Σ contacts work (particle–particle split ½/½, a rigid wall
    gives the particle all), to rounding; each particle's loading work is at least its sum."""
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0, 0, -9.81), dt_safety=0.1)
    soft = sim.add_material("rubber-like", 1200.0, 1.0e6, 0.4)
    rigid = sim.add_material("rigid", 1000.0, math.inf, 0.3)
    sim.set_contact(soft, soft, restitution=0.1, friction=0.3)
    sim.set_contact(soft, rigid, restitution=0.1, friction=0.3)
    sim.add_plane((0, 0, 0), (0, 0, 1), rigid)
    R = 0.005
    sim.add_particles([[0, 0, R], [0, 0, 3 * R], [0, 0, 5 * R]], R, soft)
    sim.step(2000 if ti_arch == "cpu" else 100)
    c = sim.contacts()
    assert len(c["i"]) == 3  # two pair contacts and one wall contact, all still closed
    p = sim.particles()
    total_contacts = float(np.sum(c["work"]))
    assert total_contacts > 0.0
    # the running sums are the contacts' work; the loading work of each is the largest its sum was
    np.testing.assert_allclose(np.sum(p["normal_work_net"]), total_contacts, rtol=1e-12)
    assert np.all(p["normal_work_loading"] >= p["normal_work_net"])
    np.testing.assert_allclose(np.sum(c["normal_work_loading_i"] + c["normal_work_loading_j"]), total_contacts,
                               rtol=1e-12)
    sim.reset_normal_work_loading()
    p = sim.particles()
    assert np.all(p["normal_work_loading"] == 0.0) and np.all(p["normal_work_net"] == 0.0)


@pytest.mark.taichi
@pytest.mark.parametrize("dt_safety", [0.2, 0.3])
def test_loading_work_of_an_impact_is_the_kinetic_energy_it_took(ti_arch, dt_safety):
    """The normal loading work of an isolated impact (Tavares 2022, Eq. 5 counterpart: what a particle
    absorbs, eEk = e W / m) equals the relative normal kinetic energy ½ m* v0² the contact took, at
    the default step (0.2 T_R: ~20 steps per contact) and the largest (0.3 T_R), whatever the phase
    of first touch within a step (four offsets), damped (e = 0.5): never more (to 1e-9: the
    kernels' increments are the scheme's kinetic energy changes, exact to round-off for one
    contact; kernels/contact_response.py), and less by at most the kinetic energy of the sample
    nearest the peak (tests/support/loading_work.py: 2e-4 to 2e-3 of it here).  Spheres on a
    rigid-steel plane (m* = m) and two unequal spheres head-on (m* = m1 m2 / (m1 + m2)), no gravity."""
    from breakdem.engine.simulation import Simulation

    from breakdem.contact.timestep import rayleigh_time

    rho, E, nu, R, v = 2700.0, 7.0e10, 0.25, 0.005, 3.0
    r2 = 0.6 * R
    dt = dt_safety * float(rayleigh_time(r2, rho, E, nu))   # what dt_safety gives: the smaller sphere's T_R
    sim = Simulation(arch=ti_arch, capacity=16, gravity=(0, 0, 0), dt=dt)
    rock = sim.add_material("granulite", rho, E, nu)
    steel = sim.add_material("steel", 7850.0, 2.1e11, 0.3)
    sim.set_contact(rock, steel, restitution=0.5, friction=0.0)
    sim.set_contact(rock, rock, restitution=0.5, friction=0.0)
    sim.add_plane((0, 0, 0), (0, 0, 1), steel)
    offsets = np.array([0.1, 0.35, 0.6, 0.85]) * v * dt    # first touch at four phases of a step
    x = 0.05 * np.arange(4)
    on_plane = sim.add_particles(np.c_[x, np.zeros(4), R + offsets], R, rock, velocity=np.tile([0, 0, -v], (4, 1)))
    # pairs, far above the plane: the smaller sphere moves up into the larger one
    pairs = [sim.add_particles([[xk, 0.2, 0.1], [xk, 0.2, 0.1 - R - r2 - gap]], [R, r2], rock,
                               velocity=[[0, 0, 0], [0, 0, v]]) for xk, gap in zip(x, offsets)]
    sim.run(2.0e-4)           # every contact loaded and unloaded (a few contact durations)
    p = sim.particles()
    work = dict(zip(p["id"], p["normal_work_loading"]))
    mass = dict(zip(p["id"], p["mass"]))
    share_wall = float(sim.setup.host_tables["energy_share"][rock, steel])
    shortfall = []
    for pid in on_plane:
        expected = share_wall * 0.5 * mass[pid] * v ** 2
        bound = peak_sampling_bound(E, nu, 2.1e11, 0.3, R, mass[pid], v, dt)
        assert expected * (1 - bound) <= work[pid] <= expected * (1 + 1e-9), (work[pid] / expected - 1, bound)
        shortfall.append(1 - work[pid] / expected)
    for big, small in pairs:
        m_eff = mass[big] * mass[small] / (mass[big] + mass[small])
        expected = 0.5 * m_eff * v ** 2
        bound = peak_sampling_bound(E, nu, E, nu, R * r2 / (R + r2), m_eff, v, dt)
        assert expected * (1 - bound) <= work[big] + work[small] <= expected * (1 + 1e-9)
        shortfall.append(1 - (work[big] + work[small]) / expected)
    assert max(shortfall) > 1e-12        # the bound is not vacuous: some samples miss the peak