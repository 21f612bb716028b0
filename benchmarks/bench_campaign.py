"""Wall time of a drop-weight campaign: N single-particle tests in one run, after compilation.

Runs ``scenes/drop_weight_campaign.toml`` with ``--energies`` × ``--replicates`` tests twice in one
process: the first run compiles the kernels (and fills Taichi's cache), the second is the time a
user waits for a campaign once compiled.  Prints both, the steps, the stop reason, and the run's
breakdown (set-up, stepping, output) from the second run's profile.

Run: ``python benchmarks/bench_campaign.py [--energies 60 90 120 180 250] [--replicates 200]``.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time

from breakdem.run.runner import run_scene

SCENE = "scenes/drop_weight_campaign.toml"


def run(energies, replicates, out, profile=None):
    overrides = [f"campaign.specific_energies_J_kg = [{', '.join(str(e) for e in energies)}]",
                 f"campaign.replicates = {replicates}"]
    start = time.perf_counter()
    if profile is not None:
        profile.enable()
    result = run_scene(SCENE, out=out, overwrite=True, progress=False, overrides=overrides)
    if profile is not None:
        profile.disable()
    return time.perf_counter() - start, result


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--energies", type=float, nargs="+", default=[60.0, 90.0, 120.0, 180.0, 250.0])
    parser.add_argument("--replicates", type=int, default=200)
    args = parser.parse_args()
    tests = len(args.energies) * args.replicates
    with tempfile.TemporaryDirectory() as out:
        first, result = run(args.energies, args.replicates, out)
        print(f"{tests} tests, first run (compiles): {first:.1f} s, {result.steps} steps, {result.stop_reason}")
        profile = cProfile.Profile()
        second, result = run(args.energies, args.replicates, out, profile)
        print(f"{tests} tests, second run (compiled): {second:.1f} s (under cProfile), {result.steps} steps")
    stats = pstats.Stats(profile)
    parts = {"set-ups after changes (Simulation._set_up)": ("engine/simulation.py", "_set_up"),
             "stepping with breakage (DemBreakage.step)": ("breakage/coupling.py", "step"),
             "  of it: replacing the broken (DemBreakage._replace)": ("breakage/coupling.py", "_replace"),
             "snapshots (Runner.snapshot)": ("run/runner.py", "snapshot"),
             "campaign tables (Runner._write_feed_outcomes)": ("run/runner.py", "_write_feed_outcomes"),
             "striker watch (Runner._watch_striker)": ("run/runner.py", "_watch_striker")}
    for label, (path, name) in parts.items():
        total = sum(v[3] for k, v in stats.stats.items() if k[2] == name and k[0].endswith(path))
        print(f"  {label:<56} {total:6.2f} s")

if __name__ == "__main__":
    main()
