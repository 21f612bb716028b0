"""Side-by-side throughput of two engine versions on the settle scene (same machine, same run).

One process per (version, round), interleaved, so that foreign load hits both
alike.  Each process builds the settle scene (``bench_settle.build_simulation``),
steps it to ``--pre`` (cached per engine fingerprint as an engine state, so the
dense phase is reached once per version), compiles outside the timing, then
times ``sim.step(--steps)``: wall time and the process's CPU time.

    python benchmarks/ab_step.py --nside 20 --pre 30000 --steps 2000 --rounds 3 \\
        --threads 2 --version base=/path/to/old/checkout --version new=.

Prints, per version, the median particle-steps per wall second and per CPU
second, and the ratio new/base of each, plus a digest of the final
positions (equal digests: the versions computed the same trajectory).
"""
import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def use_checkout(root):
    """Import breakdem and its kernels from the checkout ``root`` (not from the editable install)."""
    import importlib.util

    sys.path[:0] = [root, os.path.join(root, "benchmarks")]
    import breakdem

    kernels = os.path.join(root, "kernels")
    spec = importlib.util.spec_from_file_location("breakdem.kernels", os.path.join(kernels, "__init__.py"),
                                                  submodule_search_locations=[kernels])
    module = importlib.util.module_from_spec(spec)
    sys.modules["breakdem.kernels"] = module
    spec.loader.exec_module(module)
    breakdem.kernels = module
    assert breakdem.__file__.startswith(root), breakdem.__file__


def worker(nside, pre, steps, cache_dir, state=None):
    use_checkout(os.getcwd())
    import numpy as np

    import bench_settle as bs
    from breakdem.engine import backend

    backend.init("cpu", "f64")
    sim = bs.build_simulation(nside)
    fingerprint = bs.engine_fingerprint()
    cache = state or os.path.join(cache_dir, f"state_{fingerprint}_{nside}_{pre}.npz")
    if os.path.exists(cache):
        with np.load(cache) as data:
            sim.load_state(dict(data))
    else:
        sim.step(pre)
        np.savez(cache, **sim.save_state())
    sim._rebuild()  # compile the rebuild kernels too (a loaded state needs no rebuild before the window)
    sim.step(10)  # compile and warm up, outside the timing
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    sim.step(steps)
    positions = sim.particles()["position"]
    wall, cpu = time.perf_counter() - t_wall, time.process_time() - t_cpu
    n = len(positions)
    digest = hashlib.sha1(np.ascontiguousarray(positions).tobytes()).hexdigest()[:12]
    print(json.dumps({"n": n, "wall": wall, "cpu": cpu, "digest": digest, "fingerprint": fingerprint,
                      "rebuilds": sim.rebuild_count}))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nside", type=int, default=20)
    parser.add_argument("--pre", type=int, default=30000)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--version", action="append", default=[], help="NAME=CHECKOUT (repeat; two or more)")
    parser.add_argument("--cache", default="runs/ab_step_cache")
    parser.add_argument("--state", help="an engine state (.npz of Simulation.save_state) every version starts "
                        "from, instead of its own cached one: for changes to the rebuild (e.g. the slot order), "
                        "which the first rebuild applies")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    cache = os.path.abspath(args.cache)
    os.makedirs(cache, exist_ok=True)
    if args.worker:
        worker(args.nside, args.pre, args.steps, cache, args.state)
        return
    if len(args.version) < 2:
        parser.error("give two or more --version NAME=CHECKOUT (the first is the base of the ratios)")
    versions = [v.split("=", 1) for v in args.version]
    results = {name: [] for name, _ in versions}
    env = dict(os.environ, BREAKDEM_CPU_THREADS=str(args.threads))
    for round_ in range(args.rounds):
        for name, checkout in versions:
            command = [sys.executable, os.path.join(HERE, "ab_step.py"), "--worker",
                       "--nside", str(args.nside), "--pre", str(args.pre), "--steps", str(args.steps),
                       "--cache", cache] + (["--state", os.path.abspath(args.state)] if args.state else [])
            out = subprocess.run(command, cwd=os.path.abspath(checkout), env=env,
                                 capture_output=True, text=True)
            if out.returncode != 0:
                sys.exit(f"{name} failed:\n{out.stderr[-3000:]}")
            record = json.loads(out.stdout.strip().splitlines()[-1])
            results[name].append(record)
            rate = record["n"] * args.steps
            print(f"round {round_ + 1} {name:8s} wall {record['wall']:7.2f} s  cpu {record['cpu']:7.2f} s  "
                  f"{rate / record['wall'] / 1e6:6.2f} Mps  {rate / record['cpu'] / 1e6:6.2f} M/CPU-s  "
                  f"digest {record['digest']}  rebuilds {record['rebuilds']}", flush=True)
    summary = {}
    for name, records in results.items():
        rate = records[0]["n"] * args.steps
        summary[name] = (statistics.median(rate / r["wall"] for r in records) / 1e6,
                         statistics.median(rate / r["cpu"] for r in records) / 1e6)
        print(f"{name:8s} median {summary[name][0]:6.2f} Mps wall, {summary[name][1]:6.2f} M/CPU-s")
    base = versions[0][0]
    for name, _ in versions[1:]:
        print(f"{name}/{base}: wall-rate ratio {summary[name][0] / summary[base][0]:.3f}, "
              f"CPU-rate ratio {summary[name][1] / summary[base][1]:.3f}")


if __name__ == "__main__":
    main()
