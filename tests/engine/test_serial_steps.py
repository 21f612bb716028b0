"""Several steps per launch (kernels/step.advance_serially) against one launch per step
(kernels/step.compute_forces_and_advance): the same state bit for bit.

The serial kernel runs the same ti.func on the same numbers and stops where the host loop acts
between launches (a neighbour rebuild, a breakage action, an event check), so nothing may
differ, not even in the last digit.  The bundled drop weight (small form) exercises all of it:
the striker (a rigid body), the particle breaking at 0.31 ms into fragments (set-ups,
replacements, sibling ratchets), fragment-fragment contacts and rebuilds; chunks of 1, 7, 500
and 1500 steps and an event check every 100 steps put launch ends everywhere.  CPU only: the
serial path is the CPU's (GPU backends always launch one step at a time).
"""

import dataclasses

import numpy as np
import pytest

from support.paths import SCENES

pytestmark = pytest.mark.taichi


def _run(serial_max_particles):
    from breakdem.run.build import build_simulation
    from breakdem.scene import load_scene

    built = build_simulation(load_scene(SCENES / "drop_weight_single.toml", small=True))
    sim = built.sim
    sim.serial_max_particles = serial_max_particles
    sim.check_interval = 100
    built.launch_striker()
    for chunk in (1, 7, 500, 1500):
        built.breakage.step(chunk)
    events = [dataclasses.astuple(e) for e in built.breakage.event_log]
    return sim.save_state(), events, sim.rebuild_count, sim.step_count


def test_serial_steps_give_the_state_of_one_launch_per_step_bit_for_bit(ti_arch):
    if ti_arch != "cpu":
        pytest.skip("the serial path runs on the CPU only")
    serial, parallel = _run(64), _run(0)
    state_s, events_s, rebuilds_s, steps_s = serial
    state_p, events_p, rebuilds_p, steps_p = parallel
    assert steps_s == steps_p == 2008
    assert len(events_s) >= 1, "the particle should break within the run (seed 1 breaks at 0.31 ms)"
    assert events_s == events_p
    assert rebuilds_s == rebuilds_p > 1
    assert sorted(state_s) == sorted(state_p)
    for key in state_s:
        np.testing.assert_array_equal(state_s[key], state_p[key], err_msg=key)
