"""The breakage check inside the fused step: it leaves the dynamics alone, and its
stop-and-resume at a step where the host must act is seamless.

Both compare whole trajectories bit for bit with a run without breakage, so any
change the check or the stop makes to the integration shows up.
"""

import gc

import numpy as np
import pytest

from breakdem import materials
from support.materials import STEEL

pytestmark = pytest.mark.taichi

RADIUS = 0.005
YOUNG, POISSON = 1.0e10, 0.25
CAPACITY = 8192   # the size of tests/support/breakage_scenes.py: compiled kernels are reused


def scene(arch, with_breakage, kappa=0.0):
    """Spheres dropped onto a steel plane and onto each other (gravity), nothing able to break."""
    from breakdem.breakage.coupling import BreakageSettings, DemBreakage
    from breakdem.engine.simulation import Simulation

    gc.collect()
    material = materials.fig17_case()["material"].with_values(gamma=3.5, young_modulus=YOUNG, poisson_ratio=POISSON,
                                                              sigma=0.05, kappa=kappa)
    sim = Simulation(arch=arch, capacity=CAPACITY, dt_safety=0.1, seed=3)
    m = sim.add_material("granulite", material.density, YOUNG, POISSON)
    steel = sim.add_material(*STEEL)
    sim.set_contact(m, steel, restitution=0.5, friction=0.3)
    sim.set_contact(m, m, restitution=0.5, friction=0.3)
    sim.add_plane((0, 0, 0), (0, 0, 1), steel)
    position = [[0.0, 0.0, 1.05 * RADIUS], [0.3 * RADIUS, 0.1 * RADIUS, 3.2 * RADIUS],
                [4 * RADIUS, 0.0, 1.05 * RADIUS]]
    velocity = [[0, 0, -0.5], [0, 0, -1.0], [0.1, 0, -0.3]]
    sim.add_particles(position, RADIUS, m, velocity=velocity)
    breakage = None
    if with_breakage:
        # a fracture energy far above what these impacts give (E50 × ~1): events, no breakage
        breakage = DemBreakage(sim, {m: material}, BreakageSettings(min_resolved_diameter=0.5 * RADIUS))
    return sim, breakage


def trajectory(sim, advance, chunks=(300,) * 5):
    rows = []
    for n in chunks:
        advance(n)
        p = sim.particles()
        order = np.argsort(p["id"])
        rows.append(np.concatenate([p["position"][order], p["velocity"][order],
                                    p["angular_velocity"][order]], axis=1))
    return np.array(rows)


def test_check_in_step_leaves_the_dynamics_bit_identical(ti_arch):
    """Events open and close (impacts below E, κ = 0: no mass change), and the trajectory is the
    one without breakage to the last bit."""
    sim, _ = scene(ti_arch, False)
    plain = trajectory(sim, sim.step)
    sim, breakage = scene(ti_arch, True)
    with_check = trajectory(sim, breakage.step)
    count, energy, _ = breakage.last_events(np.arange(3))
    assert np.all(count >= 1) and np.all(energy > 0.0)      # the checks did see the impacts
    np.testing.assert_array_equal(with_check, plain)


def test_stop_at_an_action_resumes_seamlessly(ti_arch):
    """A pending surface loss too small to change any bit (ξ = 1e-300) makes the step raise its
    host flag at the first step each sphere is free: the loop stops there and resumes, and the
    trajectory is still the one without breakage, bit for bit."""
    sim, _ = scene(ti_arch, False)
    plain = trajectory(sim, sim.step)
    sim, breakage = scene(ti_arch, True)
    breakage.step(1)
    sim.P.pending_surface_loss.fill(1e-300)
    actions = []
    original = breakage.on_action

    def on_action():
        actions.append(sim.step_count)
        original()

    breakage.on_action = on_action
    resumed = trajectory(sim, breakage.step, chunks=(299,) + (300,) * 4)
    assert actions and actions[0] == 2          # stopped after the first step of a 299-step call
    assert float(sim.P.pending_surface_loss.to_numpy()[:3].max()) == 0.0   # applied (no-op)
    np.testing.assert_array_equal(resumed, plain)


def test_resetting_the_loading_work_closes_open_events(ti_arch):
    """The step's check takes W = 0 to mean "no open event" (kernels/breakage.check_in_step), so
    ``Simulation.reset_normal_work_loading`` must close the events of the particles it resets —
    here in the middle of an impact — and the next loading step opens a fresh one."""
    from breakdem.kernels.breakage import IN_EVENT, NO_EVENT

    sim, breakage = scene(ti_arch, True)
    for _ in range(400):                     # until sphere 0 (on the plane) is loading
        breakage.step(1)
        if breakage.B.in_event.to_numpy()[0] == IN_EVENT:
            break
    assert breakage.B.in_event.to_numpy()[0] == IN_EVENT
    sim.reset_normal_work_loading([0])
    p = sim.particles()
    assert breakage.B.in_event.to_numpy()[0] == NO_EVENT
    assert p["normal_work_loading"][p["id"] == 0][0] == 0.0
    assert breakage.B.in_event.to_numpy()[1] == NO_EVENT or p["normal_work_loading"][p["id"] == 1][0] > 0.0
    breakage.step(1)                         # still loading: W > 0 again, a fresh event is open
    p = sim.particles()
    assert p["normal_work_loading"][p["id"] == 0][0] > 0.0
    assert breakage.B.in_event.to_numpy()[0] == IN_EVENT
