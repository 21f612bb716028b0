"""A run folder opens in a real ParaView: pvpython loads the .pvd through paraview/open_run.py,
steps through the times, and sees every snapshot with its particle count and arrays.

Needs ``pvpython`` (Debian: ``apt-get install paraview``; .ci/run installs it); skipped with
that reason where it is missing.
"""

import csv
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from breakdem.output import RunOutput, plane_in_box, read_pvd, square
from support.paths import REPO

ROOT = REPO
PVPYTHON = shutil.which("pvpython")
REQUIRED_ARRAYS = {"radius_m", "diameter_m", "velocity_m_s", "angular_velocity_rad_s",
                   "fracture_energy_J_kg", "damage", "generation", "parent_id", "family", "material", "id"}


def pvpython_check(run_dir) -> list[dict]:
    """The per-time-step summary ParaView reads from a run folder (open_run.py --check)."""
    result = subprocess.run([PVPYTHON, str(ROOT / "paraview" / "open_run.py"), str(run_dir), "--check"],
                            capture_output=True, text=True, timeout=300, cwd=run_dir)
    assert result.returncode == 0, result.stderr[-3000:]
    lines = result.stdout.strip().splitlines()
    return json.loads(lines[-2]), json.loads(lines[-1])


@pytest.mark.skipif(PVPYTHON is None, reason="pvpython not installed (apt-get install paraview)")
def test_paraview_reads_every_time_step(tmp_path):
    rng = np.random.default_rng(0)
    out = RunOutput(tmp_path)
    counts, times, snapshots = [5, 7, 6], [0.0, 1.25e-4, 2.5e-4], []
    for n, t in zip(counts, times):
        p = {"id": np.arange(n), "position": rng.random((n, 3)), "radius": rng.uniform(0.01, 0.02, n)}
        snapshots.append(p)
        out.snapshot(t, p, {"walls": [plane_in_box((0, 0, 0), (0, 0, 1), (-1, -1, -1), (2, 2, 2), 0)],
                            "striker": [square((0, 0, 1.2), (0, 0, -1), 0.3, 1)]})
    steps, surfaces = pvpython_check(tmp_path)
    assert surfaces["walls"] == {"times": times, "cells": [1, 1, 1]}
    assert surfaces["striker"] == {"times": times, "cells": [1, 1, 1]}
    assert [s["time"] for s in steps] == [t for t, _ in read_pvd(tmp_path / "particles.pvd")] == times
    assert [s["points"] for s in steps] == counts
    for step, p in zip(steps, snapshots):
        assert REQUIRED_ARRAYS <= set(step["arrays"])
        d = 2 * p["radius"]
        # ParaView stores arrays and glyph points as float32 here: compare at 1e-6 relative
        assert step["diameter_range"] == pytest.approx([d.min(), d.max()], rel=1e-6)
        # spheres scaled by diameter_m reach exactly z ± r at their poles
        z_low = (p["position"][:, 2] - p["radius"]).min()
        z_high = (p["position"][:, 2] + p["radius"]).max()
        assert step["glyph_bounds"][4:] == pytest.approx([z_low, z_high], rel=1e-6, abs=1e-7)


# the CPU pass only: what ParaView reads does not depend on the backend that computed it
@pytest.mark.skipif(PVPYTHON is None, reason="pvpython not installed (apt-get install paraview)")
def test_paraview_opens_a_real_drop_weight_run(tmp_path, ti_arch):
    from breakdem.run.runner import run_scene

    precision = os.environ.get("BREAKDEM_TEST_PRECISION", "f64")   # the session's, see conftest
    run_scene(ROOT / "scenes" / "drop_weight_single.toml", out=tmp_path, arch=ti_arch, small=True,
              progress=False, overrides=[f'simulation.precision="{precision}"'])
    steps, surfaces = pvpython_check(tmp_path)
    times = [t for t, _ in read_pvd(tmp_path / "particles.pvd")]
    assert len(times) >= 5 and [s["time"] for s in steps] == times
    assert all(REQUIRED_ARRAYS <= set(s["arrays"]) for s in steps)
    # the scene has breakage on: the 28.9 mm particle (diameter 2 x 14.45 mm, float32 in
    # ParaView) until it breaks, then its fragments, all smaller
    with open(tmp_path / "breakage_events.csv") as handle:
        events = list(csv.DictReader(handle))
    broken_at = min([float(e["time_s"]) for e in events], default=float("inf"))
    for s in steps:
        if s["time"] < broken_at:
            assert s["points"] == 1 and s["diameter_range"] == pytest.approx([0.0289, 0.0289], rel=1e-6)
        else:
            assert s["points"] == 1 + sum(int(e["progeny_count"]) - 1 for e in events
                                          if float(e["time_s"]) <= s["time"])
            assert s["diameter_range"][1] < 0.0289
    assert broken_at < times[-1]
    # the anvil square at every time; the striker face at every time, moving
    assert surfaces["walls"]["times"] == times and set(surfaces["walls"]["cells"]) == {1}
    assert surfaces["striker"]["times"] == times and set(surfaces["striker"]["cells"]) == {1}
