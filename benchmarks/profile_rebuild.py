"""Where a neighbour rebuild spends its time, part by part, on a saved state of the settle scene.

Loads an engine state of the settle scene (``bench_settle.build_simulation``),
then repeats, ``--rounds`` times: the parts of ``Simulation._rebuild`` one
by one (``ti.sync`` around each, wall time), then a whole ``_rebuild``; and
``count_neighbors`` + ``fill_neighbors`` with the fill copying the count's
recorded finds against searching again, alternated in one process (the
ratio per round is what compares; the machine's speed drifts).  Prints the
median of each, ms.

    BREAKDEM_CPU_THREADS=2 python benchmarks/profile_rebuild.py --state runs/ab_step_cache/state_<fp>_40_30000.npz

(a state: e.g. from ``ab_step.py``'s cache or ``Simulation.save_state``; the
settle scene has one grid level, so the cross-level passes are not timed).
"""
import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--state", required=True, help="engine state (.npz) of the settle scene")
    parser.add_argument("--nside", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=8)
    args = parser.parse_args(argv)

    sys.path.insert(0, HERE)
    import numpy as np
    import taichi as ti

    from breakdem.engine import backend

    backend.init("cpu", "f64")
    import bench_settle as bs
    from breakdem.kernels import neighbors as nb
    from breakdem.kernels.pair_blocks import link_mirror_slots, order_rows_by_role
    from breakdem.kernels.wall_contacts import mark_far_walls, sort_wall_history

    sim = bs.build_simulation(args.nside)
    with np.load(args.state) as data:
        sim.load_state(dict(data))
    sim._rebuild()
    sim.step(5)
    P, G, L, S, H = sim.P, sim.G, sim.L, sim.S, sim.H
    times = {}

    def timed(name, function, *arguments):
        ti.sync()
        start = time.perf_counter()
        function(*arguments)
        ti.sync()
        times.setdefault(name, []).append(time.perf_counter() - start)

    for _ in range(args.rounds):
        parity = sim.state.parity
        timed("mirror_pair_history", sim._mirror_pair_history)
        timed("snapshot_history", nb.snapshot_history, P, G, L)
        timed("bin_particles_by_bucket", nb.bin_particles_by_bucket, P, G, parity)
        timed("sort_particles_by_bucket", nb.sort_particles_by_bucket, P, G, parity)
        timed("sort_wall_history", sort_wall_history, H, S, G, P.n_live[None])
        timed("count_neighbors", nb.count_neighbors, P, G, L, parity)
        timed("fill_neighbors (copying)", nb.fill_neighbors, P, G, L, parity, 0, 1)
        timed("order_rows_by_role", order_rows_by_role, P, G, L)
        timed("carry_over_history", nb.carry_over_history, P, G, L, parity)
        timed("link_mirror_slots", link_mirror_slots, P, G, L)
        timed("mark_far_walls", mark_far_walls, P, S, H, G, parity)
        sim.C.rebuild_needed[None] = 0
        timed("whole _rebuild", sim._rebuild)
        sim.step(3)
    parts = 0.0
    threads = os.environ.get("BREAKDEM_CPU_THREADS", "all")
    print(f"N = {P.n_live[None]}, threads {threads}, median of {args.rounds - 1} rounds (the first dropped), ms:")
    for name, values in times.items():
        median = statistics.median(values[1:]) * 1e3
        parts += median if name != "whole _rebuild" else 0.0
        print(f"  {name:28s} {median:7.2f}")
    print(f"  {'sum of the parts':28s} {parts:7.2f}")

    results = {0: [], 1: []}
    for round_ in range(2 * args.rounds):
        for recorded in ((0, 1) if round_ % 2 else (1, 0)):
            ti.sync()
            start = time.perf_counter()
            nb.count_neighbors(P, G, L, sim.state.parity)
            nb.fill_neighbors(P, G, L, sim.state.parity, 0, recorded)
            ti.sync()
            results[recorded].append(time.perf_counter() - start)
    ratio = sorted(a / b for a, b in zip(results[0], results[1]))
    print(f"count + fill, searching twice: {statistics.median(results[0]) * 1e3:.2f} ms, fill copying the "
          f"count's finds: {statistics.median(results[1]) * 1e3:.2f} ms (per-round ratio median "
          f"{statistics.median(ratio):.3f}, quartiles {ratio[len(ratio) // 4]:.3f}..{ratio[3 * len(ratio) // 4]:.3f})")


if __name__ == "__main__":
    main()
