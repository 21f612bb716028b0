"""Replacement mid-compression (``replace_at = "fracture"``, the default) stays stable.

In fracture mode a particle is replaced at the step where its loading work
reaches its fracture energy, inside a ``Simulation.step(n)`` run of fused
steps that the breakage flag interrupts.  The fragments take the parent's
velocity at that step (rigid motion, :mod:`breakdem.breakage.kinematics`),
and the set-up after the replacement restarts velocity Verlet from every
particle's full-step velocity (v_half := v).  Both need ``v`` of the step
the run stopped at.  Before 052bd9d (the engine recomputes v, ω at the
stop, ``kernels.integrate.finish_kicks``) the stop left ``v`` as it was at the
set-up or last FINISH step (the pre-impact velocity, measured): every parent was replaced at
its impact speed v0 and at every replacement every particle still in
contact was set back to v0, so fragments drove into the plane at v0 until
an overlap passed max_overlap_fraction (``SimulationUnstable`` in the
800-sphere batch of ``tests/breakage/test_breakage_batch.py``, at step 57, and here
at N = 25 at step 321 of 400: a generation-3 fragment, still at v0, δ/r > 0.1).

Energy balance used as the check (one sphere, one contact with the plane,
normal impact, no rotation): up to replacement all normal work is loading
work, and the loading work the kernels count is the kinetic energy the
contact took (kernels/contact_response.py, exact to round-off with one
contact), of which the particle's share is e (Eq. 9): ½ v0² − ½ v² = W/(e m)
at the end of the step the particle is replaced at.  The event records
eEk = E, where the work passed the fracture energy inside that step (its
end-of-step value overshoots by up to one step's loading work, which
depends on dt), so the ratio (½ v0² − ½ v²)/(E/e) is ≥ 1 to round-off
(1.007-1.37 measured at N = 9: a weak particle's E is passed within its
first steps of contact), where the impact velocity (v = v0) gives 0.
"""

import math

import numpy as np
import pytest
from support.breakage_scenes import RADIUS, SHARE, cpu_only, granulite, impact_scene, median_energy, settings

pytestmark = pytest.mark.taichi


def _fracture_batch(count):
    """``count`` spheres (d = 10 mm, b' = 0.3) each hitting a steel plane once at eEk = 1.5 E50,
    replaced at fracture; the batch test's sizes (cut at the 6th sieve, up to 60 progeny)."""
    material = granulite(b_prime=0.3)
    d = 2 * RADIUS
    e50 = median_energy(material, d)
    sieves = d * 2.0 ** (0.25 - 0.5 * np.arange(9))
    sim, breakage, ids = impact_scene(material, [1.5 * e50] * count,
                                      settings(min_resolved_diameter=sieves[5], sieves=sieves,
                                               max_progeny_per_parent=60, replace_at="fracture"))
    return sim, breakage, ids, math.sqrt(2.0 * 1.5 * e50 / SHARE)


def test_parent_is_replaced_with_its_velocity_at_fracture_not_its_impact_velocity(ti_arch):
    sim, breakage, ids, v0 = _fracture_batch(9)
    breakage.step(400)          # one run of fused steps: the breaks interrupt it mid-run
    first = [e for e in breakage.event_log if e.generation == 0]
    assert len(first) >= 5, len(first)
    speed = np.array([np.linalg.norm(e.velocity) for e in first])
    energy = np.array([e.energy for e in first])
    # at fracture eEk is E, wherever inside the step the work passed it
    np.testing.assert_array_equal(energy, [e.fracture_energy for e in first])
    ratio = (0.5 * v0 ** 2 - 0.5 * speed ** 2) / (energy / SHARE)
    assert np.all(ratio > 1.0 - 1e-9), (ratio, speed, v0)
    assert np.all(speed < v0)


@cpu_only
def test_fracture_mode_batch_runs_without_instability_and_progeny_break_again(ti_arch):
    sim, breakage, ids, v0 = _fracture_batch(25)
    initial = _kinetic_energy(sim)
    for _ in range(4):
        breakage.step(100)      # raised SimulationUnstable (overlap > 0.1 r_min) before 052bd9d
        # no energy source (no gravity here): the kinetic energy only falls; replacing fragments at
        # the impact speed, the defect this guards against, put it back up at every replacement
        assert _kinetic_energy(sim) <= initial * (1.0 + 1e-12)
    table = breakage.event_table()
    assert np.sum(table["generation"] == 0) >= 15
    assert table["generation"].max() >= 2           # fragments broke again under the same load
    # a parent only decelerates on the plane: it breaks slower than it hit (its fragments need not:
    # a small one squeezed out between bigger ones can leave faster than v0, from stored elastic energy)
    speed = np.array([np.linalg.norm(e.velocity) for e in breakage.event_log if e.generation == 0])
    assert speed.max() < v0, (speed.max(), v0)
    assert abs(breakage.total_mass() - breakage.initial_mass) <= 1e-12 * breakage.initial_mass


def _kinetic_energy(sim):
    """Translational and rotational kinetic energy of every particle [J]."""
    p = sim.particles()
    spin = 0.4 * p["mass"] * p["radius"] ** 2 * np.sum(p["angular_velocity"] ** 2, axis=1)
    return 0.5 * float(np.sum(p["mass"] * np.sum(p["velocity"] ** 2, axis=1)) + np.sum(spin))
