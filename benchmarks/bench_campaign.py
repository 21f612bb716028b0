"""Wall time of a drop-weight campaign: N single-particle tests in one run, after compilation.

Runs ``scenes/drop_weight_campaign.toml`` with ``--energies`` × ``--replicates`` tests in one
process: the first run compiles the kernels (and fills Taichi's cache), the next ``--repeats``
runs are the time a user waits for a campaign once compiled (each printed, then their median),
and a last run under cProfile gives the breakdown (set-up, stepping, replacements, output; the
profiler slows the Python parts).

Run: ``python benchmarks/bench_campaign.py [--energies 60 90 120 180 250] [--replicates 200]
[--repeats 3]``.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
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
    parser.add_argument("--repeats", type=int, default=3, help="compiled runs timed without the profiler")
    args = parser.parse_args()
    tests = len(args.energies) * args.replicates
    with tempfile.TemporaryDirectory() as out:
        first, result = run(args.energies, args.replicates, out)
        print(f"{tests} tests, first run (compiles): {first:.1f} s, {result.steps} steps, {result.stop_reason}")
        times = []
        for k in range(args.repeats):
            elapsed, result = run(args.energies, args.replicates, out)
            times.append(elapsed)
            print(f"{tests} tests, run {k + 2} (compiled): {elapsed:.2f} s, {result.steps} steps")
        if times:
            print(f"{tests} tests, compiled: median {statistics.median(times):.2f} s "
                  f"(min {min(times):.2f}, max {max(times):.2f}) over {len(times)} runs")
        profile = cProfile.Profile()
        profiled, result = run(args.energies, args.replicates, out, profile)
        print(f"{tests} tests, under cProfile: {profiled:.1f} s; of it:")
    stats = pstats.Stats(profile)
    parts = {"set-ups after changes (Simulation._set_up)": ("engine/simulation.py", "_set_up"),
             "stepping with breakage (DemBreakage.step)": ("breakage/coupling.py", "step"),
             "  of it: replacing the broken (DemBreakage._replace)": ("breakage/coupling.py", "_replace"),
             "snapshots (Runner.snapshot)": ("run/runner.py", "snapshot"),
             "campaign tables (Runner._write_feed_outcomes)": ("run/runner.py", "_write_feed_outcomes"),
             "striker watch (Runner._watch_striker)": ("run/runner.py", "_watch_striker"),
             "checkpoints (Runner.checkpoint)": ("run/runner.py", "checkpoint"),
             "building the simulation (build_simulation)": ("run/build.py", "build_simulation")}
    for label, (path, name) in parts.items():
        total = sum(v[3] for k, v in stats.stats.items() if k[2] == name and k[0].endswith(path))
        print(f"  {label:<56} {total:6.2f} s")

if __name__ == "__main__":
    main()
