"""In-process A/B of the CPU wait policy (breakdem/engine/cpu_wait.py): ``active`` against ``passive``.

Two simulations of the settle scene (``bench_settle.build_simulation``), from
the SPEC §3 lattice (the early window) or from a saved engine state (e.g. the
dense one cached by ``ab_step.py``), step in alternating bursts, one under
each policy, the order swapped every round; noise that lasts longer than a
round hits both alike.  The helpers of ``active`` are started before each of
its bursts (outside the timing) and stopped after it.  Prints the total wall
time of each, their ratio, the median and quartiles of the per-round ratio,
and whether both simulations ended in the same state (they must: the policy
touches no simulation data).

    BREAKDEM_CPU_THREADS=2 python benchmarks/ab_cpu_wait.py --nside 40 --rounds 16 --burst 250
    BREAKDEM_CPU_THREADS=2 python benchmarks/ab_cpu_wait.py --nside 40 --state runs/ab_step_cache/<dense>.npz \\
        --rounds 8 --burst 200
"""
import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nside", type=int, default=40)
    parser.add_argument("--state", default=None, help="engine state (.npz) of the settle scene; default: the lattice")
    parser.add_argument("--rounds", type=int, default=16)
    parser.add_argument("--burst", type=int, default=250, help="steps per simulation and round")
    args = parser.parse_args(argv)

    sys.path.insert(0, HERE)
    import numpy as np

    import bench_settle as bs
    from breakdem.engine import backend
    from breakdem.engine import cpu_wait

    backend.init("cpu", "f64")

    def make():
        sim = bs.build_simulation(args.nside)
        if args.state is not None:
            with np.load(args.state) as data:
                sim.load_state(dict(data))
        sim.step(1)  # set-up and compilation, untimed
        return sim

    sims = {"passive": make(), "active": make()}
    times = {name: [] for name in sims}
    for round_ in range(args.rounds):
        for name in (("passive", "active") if round_ % 2 == 0 else ("active", "passive")):
            cpu_wait.set_policy(name)
            if name == "active":
                with cpu_wait.stepping("cpu"):  # start the helpers outside the timing
                    time.sleep(0.2)
            start = time.perf_counter()
            sims[name].step(args.burst)
            times[name].append(time.perf_counter() - start)
    cpu_wait.set_policy(None)
    n = sims["passive"].P.n_live[None]
    ratio = sorted(p / a for p, a in zip(times["passive"], times["active"]))
    total = {name: sum(t) for name, t in times.items()}
    print(f"N = {n}, threads {backend.cpu_threads()}, {args.rounds} rounds of {args.burst} steps each, "
          f"start: {args.state or 'lattice'}")
    print(f"total wall: passive {total['passive']:.2f} s, active {total['active']:.2f} s, "
          f"speed-up x{total['passive'] / total['active']:.3f}")
    print(f"per-round ratio passive/active: median {statistics.median(ratio):.3f} "
          f"(quartiles {ratio[len(ratio) // 4]:.3f}, {ratio[3 * len(ratio) // 4]:.3f}); > 1: active faster")
    same = all(np.array_equal(sims["passive"].particles()[k], sims["active"].particles()[k])
               for k in ("position", "velocity", "angular_velocity"))
    print(f"same final state under both policies: {same}")


if __name__ == "__main__":
    main()
