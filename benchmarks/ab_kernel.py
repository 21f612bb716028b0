"""In-process A/B of the fused step: another checkout's ``particle_step`` against this checkout's.

``ab_step.py`` runs one process per version, so the machine's noise between
processes (±15–25 % on the shared 2-vCPU guest) hides changes of a few per
cent.  Here both versions run in one process, on the same fields of one
simulation, in alternating bursts of a few launches: a burst of each version
per round, the order swapped every round, and the ratio taken per round.
Noise that lasts longer than a round hits both alike.

The simulation is this checkout's (``breakdem`` as imported); the base
checkout's ``kernels/`` is imported as a second package, whose
``step.particle_step`` must take the same arguments as this one's (true
while a change stays inside the step's functions; a changed field layout
needs ``ab_step.py``).  Each launch computes the forces at the state's
parity slot and writes the other slot (``mode`` ``continue`` = the steps
inside a stepping call, or ``finish``); the state does not advance, so both
versions see the same contacts in every round.  Histories do change from
launch to launch (as in a run); the timings are what is compared.

    BREAKDEM_CPU_THREADS=2 python benchmarks/ab_kernel.py --base /path/to/old/checkout \\
        --state runs/ab_step_cache/state_<fingerprint>_40_30000.npz --nside 40 --burst 5 --rounds 30

(the state: an engine state of the settle scene of that size, e.g. from
``ab_step.py``'s cache).  Prints the per-particle wall time of each version
(min, median) and the median and quartiles of the per-round ratio
base/this (> 1: this checkout is faster).
"""
import argparse
import importlib.util
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def import_kernels_as(name, checkout):
    """The ``kernels/`` package of ``checkout`` as the top-level package ``name``."""
    path = os.path.join(os.path.abspath(checkout), "kernels")
    spec = importlib.util.spec_from_file_location(name, os.path.join(path, "__init__.py"),
                                                  submodule_search_locations=[path])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="checkout whose particle_step is version A")
    parser.add_argument("--state", required=True, help="engine state (.npz) of the settle scene")
    parser.add_argument("--nside", type=int, default=40)
    parser.add_argument("--burst", type=int, default=5, help="launches per version and round")
    parser.add_argument("--rounds", type=int, default=30)
    parser.add_argument("--mode", choices=("continue", "finish"), default="continue")
    args = parser.parse_args(argv)

    sys.path.insert(0, HERE)
    import numpy as np
    import taichi as ti

    from breakdem.engine import backend

    backend.init("cpu", "f64")
    import bench_settle as bs
    import breakdem.kernels.step as this_step
    from breakdem.kernels.pair_blocks import BLOCK_WORKERS, ITERATIONS_PER_WORKER, block_count
    from breakdem.kernels.schedule import iteration_count, slot_of_iteration

    import_kernels_as("base_kernels", args.base)
    import base_kernels.step as base_step

    @ti.kernel
    def step_of(P: ti.template(), G: ti.template(), L: ti.template(), S: ti.template(), H: ti.template(),
                T: ti.template(), C: ti.template(), parity: ti.i32, step: ti.i32, mode: ti.i32,
                M: ti.template(), version: ti.template()):
        # the loop of kernels/step.py:compute_forces_and_advance (no bodies: the settle scene has none)
        update_history = ti.select(mode == this_step.SETUP, 0, 1)
        n = P.n_live[None]
        size = ti.max(1, G.pair_block_size[None])
        count = block_count(n, size)
        iterations = ti.select(size == 1, iteration_count(n), BLOCK_WORKERS * ITERATIONS_PER_WORKER)
        G.next_block[None] = 0
        for k in range(iterations):
            block = count
            if size == 1:
                block = slot_of_iteration(k, n)
            elif k % ITERATIONS_PER_WORKER == 0:
                block = ti.atomic_add(G.next_block[None], 1)
            while block < count:
                for i in range(block * size, ti.min(block * size + size, n)):
                    if ti.static(version == 0):
                        base_step.particle_step(P, G, L, S, H, T, C, i, parity, step, mode, update_history, M,
                                                False, base_step.NO_BREAKAGE, base_step.NO_BREAKAGE)
                    else:
                        this_step.particle_step(P, G, L, S, H, T, C, i, parity, step, mode, update_history, M,
                                                False, this_step.NO_BREAKAGE, this_step.NO_BREAKAGE)
                block = count
                if size > 1:
                    block = ti.atomic_add(G.next_block[None], 1)

    sim = bs.build_simulation(args.nside)
    sim.step(1)
    with np.load(args.state) as data:
        sim.load_state(dict(data))
    sim._rebuild()
    sim.step(1)
    P, G, L, S, H, T, C, M = sim.P, sim.G, sim.L, sim.S, sim.H, sim.T, sim.C, sim.M
    parity, n = sim.state.parity, P.n_live[None]
    mode = this_step.CONTINUE if args.mode == "continue" else this_step.FINISH
    # a version may leave a reaction sum behind that the other would add to (their conventions
    # may differ): clear the flags and sums before every burst
    def launch(version):
        step_of(P, G, L, S, H, T, C, parity, 10 ** 6, mode, M, version)

    times = {0: [], 1: []}
    for version in (0, 1):  # compile both outside the timing
        P.has_pair_reaction.fill(0)
        P.pair_reaction.fill(0.0)
        launch(version)
    ti.sync()
    for round_ in range(args.rounds):
        for version in ((0, 1) if round_ % 2 == 0 else (1, 0)):
            P.has_pair_reaction.fill(0)
            P.pair_reaction.fill(0.0)
            ti.sync()
            start = time.perf_counter()
            for _ in range(args.burst):
                launch(version)
            ti.sync()
            times[version].append((time.perf_counter() - start) / args.burst / n * 1e9)
    base, this = np.array(times[0]), np.array(times[1])
    ratio = base / this
    threads = os.environ.get("BREAKDEM_CPU_THREADS", "all")
    print(f"N = {n}, threads {threads}, mode {args.mode}, {args.rounds} rounds of {args.burst} launches each")
    print(f"base: ns per particle min {base.min():.1f} median {np.median(base):.1f}")
    print(f"this: ns per particle min {this.min():.1f} median {np.median(this):.1f}")
    print(f"per-round ratio base/this: median {np.median(ratio):.3f} (quartiles {np.quantile(ratio, 0.25):.3f}, "
          f"{np.quantile(ratio, 0.75):.3f}); > 1: this checkout is faster")


if __name__ == "__main__":
    main()
