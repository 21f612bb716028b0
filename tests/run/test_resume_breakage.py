"""Interrupt-and-resume of a run with breakage gives the uninterrupted result (CPU, fixed seed).

The scene: the bundled projectile-target scene with breakage on, four
particles at 300 J/kg (Eq. 1; P ≈ 82 % by Eq. 7 for 4.75-4.0 mm granulite)
at different distances from the target, so that body-breakage events (of
the feed and of its progeny, generations 0-3) happen both before and after
the interruptions (nine events at 0.15-0.31 ms when this was written; the
test checks that some fall in each part), with up to 8 resolved fragments
per parent (their sibling overlaps under the engine's δ0 ratchet, so the
pending sibling records and the ratchet's δ0 cross the checkpoint too).
The bundled single-particle drop weight is resumed in tests/run/test_scene_runs.py.

What must be equal: the last checkpoint of both folders array for array
(every engine field, the whole breakage state: per-id event state, broken
list counters, event log, fines per size class, fines masses, counters;
the loop state), the last snapshot's arrays, and every CSV table and
``.pvd`` series, byte for byte (no row duplicated or missing).
"""


import meshio
import numpy as np
import pytest

from breakdem.output import read_pvd
from support.paths import REPO

ROOT = REPO
SCENE = ROOT / "scenes" / "projectile_target.toml"
OVERRIDES = ["simulation.precision=\"f64\"", "breakage.enabled=true", "materials[0].breakage={gamma = 3.5}",
             "breakage.min_resolved_size_mm=1.5", "breakage.max_progeny_per_parent=8",
             "geometry[0].impact_energy_J_kg=300.0", "particles[0].count=4",
             "particles[0].region_upper_m=[0.02, 0.02, 0.012]", "stop.duration_s=6e-4",
             "output.snapshot_interval_s=5e-5", "output.checkpoint_interval_s=1e-4",
             "output.checkpoint_wall_interval_s=0"]


def _events(directory):
    import csv

    with open(directory / "breakage_events.csv") as handle:
        return [float(row["time_s"]) for row in csv.DictReader(handle)]


@pytest.mark.taichi
def test_a_breakage_run_interrupted_twice_and_resumed_equals_the_uninterrupted_run(tmp_path, ti_arch):
    from breakdem.run import checkpoint
    from breakdem.run.runner import CHECKPOINT, resume_run, run_scene

    if ti_arch != "cpu":
        pytest.skip("resume determinism is checked on the CPU")
    whole = run_scene(SCENE, out=tmp_path / "whole", progress=False, overrides=OVERRIDES)
    # interrupted off the snapshot times (the stop snapshot must not stay in the output) ...
    first = run_scene(SCENE, out=tmp_path / "part", progress=False, overrides=OVERRIDES,
                      interrupt_at_time=1.8e-4)
    assert first.interrupted
    second = resume_run(tmp_path / "part", progress=False, interrupt_at_time=2.1e-4)   # ... twice
    assert second.interrupted
    resumed = resume_run(tmp_path / "part", progress=False)
    assert not resumed.interrupted and (resumed.steps, resumed.time) == (whole.steps, whole.time)

    times = _events(tmp_path / "whole")
    # the case is what it claims: events before the first interruption, between and after
    assert sum(t <= first.time for t in times) >= 2
    assert sum(first.time < t <= second.time for t in times) >= 1
    assert sum(t > second.time for t in times) >= 1

    a = checkpoint.read(tmp_path / "whole" / CHECKPOINT)
    b = checkpoint.read(tmp_path / "part" / CHECKPOINT)
    assert sorted(a) == sorted(b) and any(k.startswith("breakage/B.") for k in a)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    fines = a["breakage/fines.masses"]
    assert fines.sum() > 0.0

    for name in ("breakage_events.csv", "size_distribution.csv", "mass.csv", "energy.csv", "particles.pvd"):
        assert (tmp_path / "part" / name).read_text() == (tmp_path / "whole" / name).read_text(), name
    last_a = meshio.read(tmp_path / "whole" / read_pvd(tmp_path / "whole" / "particles.pvd")[-1][1])
    last_b = meshio.read(tmp_path / "part" / read_pvd(tmp_path / "part" / "particles.pvd")[-1][1])
    np.testing.assert_array_equal(last_a.points, last_b.points)
    assert set(last_a.point_data) == set(last_b.point_data)
    for name, values in last_a.point_data.items():
        np.testing.assert_array_equal(values, last_b.point_data[name], err_msg=name)


@pytest.mark.taichi
def test_a_checkpoint_of_a_breakage_run_refuses_a_scene_without_breakage(tmp_path, ti_arch):
    """Engine and breakage state belong together: loading one without the other is an error."""
    from breakdem.run import checkpoint
    from breakdem.run.build import build_simulation
    from breakdem.run.runner import CHECKPOINT, run_scene
    from breakdem.scene import load_scene

    if ti_arch != "cpu":
        pytest.skip("checked on the CPU")
    run_scene(SCENE, out=tmp_path, progress=False, overrides=OVERRIDES, interrupt_at_time=1e-4)
    plain = build_simulation(load_scene(SCENE, OVERRIDES + ["breakage.enabled=false"]))
    with pytest.raises(ValueError, match="breakage state but the scene has breakage off"):
        checkpoint.load_into(plain.sim, tmp_path / CHECKPOINT)
