"""Wall time of the README's first run, ``breakdem run scenes/drop_weight_single.toml``, and where it goes.

Two measurements, each its own process (``--repeats`` times, interleaved):

- **cold**: an empty Taichi offline cache (``TI_OFFLINE_CACHE_FILE_PATH`` set to a fresh
  folder): what a first run on a fresh machine costs;
- **warm**: the cache this script's first warm-up run filled.

Each run is the realistic form (the scene file as bundled, same output) in a temporary
folder.  The process times itself in phases, in-process (``--worker``): *import* (Python,
numpy, scipy, Taichi, breakdem), *build* (scene loading, ``build_simulation``: Taichi start,
containers), *stepping* (``Runner._advance``: the step kernels, neighbour rebuilds, breakage
replacements; its first chunk, which compiles the step kernels, separately), *output*
(snapshots, table rows, checkpoints) and the rest; and, across the phases, the time Taichi's
front end spent turning kernels into IR (``Kernel.materialize``) and the count of kernel
instantiations (a new one after the first chunk is a compilation during the run).

    python benchmarks/bench_drop_weight.py --repeats 3
    python benchmarks/bench_drop_weight.py --repeats 1 --scene scenes/drop_weight_bed.toml --small

Prints one JSON record per run and the medians; ``--record FILE`` appends the medians as a
markdown table row (date, machine, command) to FILE.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
PHASES = ("import", "build", "first_chunk", "stepping", "output", "other", "total")


def worker(scene, out, small):
    """One run in this process, timed by phase; prints a JSON record."""
    start = time.perf_counter()
    import taichi  # noqa: F401  (the import is a phase of its own)
    from taichi.lang import kernel_impl

    from breakdem.run import runner
    from breakdem.scene import load_scene

    timings = dict.fromkeys(PHASES, 0.0)
    timings["import"] = time.perf_counter() - start
    frontend = {"seconds": 0.0, "instantiations": 0, "after_first_chunk": 0}
    first_chunk_done = [False]

    materialize = kernel_impl.Kernel.materialize

    def timed_materialize(self, key=None, args=None, arg_features=None):
        before = len(self.compiled_kernels)
        t = time.perf_counter()
        try:
            return materialize(self, key, args, arg_features)
        finally:
            frontend["seconds"] += time.perf_counter() - t
            if len(self.compiled_kernels) > before:
                frontend["instantiations"] += 1
                frontend["after_first_chunk"] += int(first_chunk_done[0])

    kernel_impl.Kernel.materialize = timed_materialize

    def timed(method, phase):
        def wrapper(self, *args, **kwargs):
            t = time.perf_counter()
            try:
                return method(self, *args, **kwargs)
            finally:
                elapsed = time.perf_counter() - t
                if phase == "stepping" and not first_chunk_done[0]:
                    timings["first_chunk"] += elapsed
                    first_chunk_done[0] = True
                else:
                    timings[phase] += elapsed
        return wrapper

    for name, phase in (("_advance", "stepping"), ("snapshot", "output"), ("table_row", "output"),
                        ("checkpoint", "output")):
        setattr(runner.Runner, name, timed(getattr(runner.Runner, name), phase))
    build = runner.build_simulation

    def timed_build(*args, **kwargs):
        t = time.perf_counter()
        try:
            return build(*args, **kwargs)
        finally:
            timings["build"] += time.perf_counter() - t

    runner.build_simulation = timed_build
    t = time.perf_counter()
    scene_path = pathlib.Path(scene)
    loaded = load_scene(scene_path, small=small)
    timings["build"] += time.perf_counter() - t
    result = runner.run_loaded_scene(loaded, scene_path.resolve().parent, out=out, progress=False)
    timings["total"] = time.perf_counter() - start
    timings["other"] = timings["total"] - sum(timings[p] for p in PHASES[:-2])
    record = {name: round(value, 3) for name, value in timings.items()}
    record.update(steps=result.steps, stop_reason=result.stop_reason,
                  frontend_s=round(frontend["seconds"], 3), instantiations=frontend["instantiations"],
                  instantiations_after_first_chunk=frontend["after_first_chunk"])
    print(json.dumps(record))


def run_once(scene, small, cache):
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, __file__, "--worker", "--scene", str(scene), "--out", out]
        if small:
            command.append("--small")
        start = time.perf_counter()
        done = subprocess.run(command, env=env, capture_output=True, text=True, check=True, cwd=REPO)
        wall = time.perf_counter() - start
    record = json.loads(done.stdout.strip().splitlines()[-1])
    record["wall"] = round(wall, 3)
    return record


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default=str(REPO / "scenes" / "drop_weight_single.toml"))
    parser.add_argument("--small", action="store_true", help="the scene's small form")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--record", help="append the medians to this markdown file")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return worker(args.scene, args.out, args.small)

    records = {"cold": [], "warm": []}
    with tempfile.TemporaryDirectory() as warm_cache:
        run_once(args.scene, args.small, warm_cache)        # fills the warm cache (not counted)
        for _ in range(args.repeats):
            for kind in ("cold", "warm"):
                if kind == "cold":
                    with tempfile.TemporaryDirectory() as empty:
                        record = run_once(args.scene, args.small, empty)
                else:
                    record = run_once(args.scene, args.small, warm_cache)
                record["kind"] = kind
                print(json.dumps(record), flush=True)
                records[kind].append(record)
    medians = {kind: {key: statistics.median(r[key] for r in runs) for key in ("wall",) + PHASES + (
        "frontend_s", "instantiations", "instantiations_after_first_chunk")} for kind, runs in records.items()}
    print(json.dumps({"medians": medians}, indent=1))
    if args.record:
        command = "python benchmarks/bench_drop_weight.py " + " ".join(a for a in (argv or sys.argv[1:])
                                                                        if not a.startswith("--record"))
        machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
        with open(args.record, "a") as f:
            for kind, m in medians.items():
                f.write(f"| {datetime.date.today()} | {kind} | {m['wall']:.1f} | {m['import']:.1f} | "
                        f"{m['build']:.1f} | {m['first_chunk']:.1f} | {m['stepping']:.1f} | {m['output']:.1f} | "
                        f"{m['other']:.1f} | {m['frontend_s']:.1f} | {m['instantiations']:.0f} | "
                        f"{m['instantiations_after_first_chunk']:.0f} | {machine} | `{command.strip()}` |\n")


if __name__ == "__main__":
    main()
