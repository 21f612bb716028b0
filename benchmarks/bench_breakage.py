"""Extra cost of breakage on the settle scene when nothing breaks (the aim: at most 20 %).

The SPEC §3 settle lattice of ``probe_settle.py`` (glass beads, r = 1 mm,
dt = 5e-6 s) is run side by side in one process: ``sim.step(n)`` without
breakage, and ``DemBreakage.step(n)`` with the Tavares model on (a quartz
material from the Tavares 2022 tables, fracture energies of hundreds of J/kg,
so settling under gravity breaks nothing).  With breakage every step is a
check, inside the engine's fused step kernel (``kernels/breakage.check_in_step``).
Each configuration is compiled and warmed up first; the timed loops
advance all configurations together in chunks of ``--chunk`` steps, in
turn (so load changes on a shared machine hit them alike), wall and process
CPU time summed per configuration; medians of ``--repeat`` loops.  The
events the checks saw are printed (so "nothing breaking" is not "nothing
checked").

    python benchmarks/bench_breakage.py --nside 20 --steps 2000 [--threads 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def build(nside, with_breakage):
    from probe_settle import DENSITY, RADIUS, SPACING, lattice

    from breakdem import materials
    from breakdem.breakage.coupling import BreakageSettings, DemBreakage
    from breakdem.engine.simulation import Simulation

    position = lattice(nside)
    edge = nside * SPACING
    sim = Simulation(arch="cpu", capacity=len(position), dt=5.0e-6, skin=0.2 * RADIUS)
    mat = sim.add_material("glass beads", density=DENSITY, young_modulus=5.0e7, poisson_ratio=0.25)
    sim.set_contact(mat, mat, restitution=0.5, friction=0.5)
    sim.add_particles(position, RADIUS, mat)
    sim.add_box((0.0, 0.0, 0.0), (edge, edge, edge), mat)
    if not with_breakage:
        return sim, sim.step
    quartz = materials.get("Karlsruhe quartz").with_values(sigma=0.7, gamma=3.5, young_modulus=5.0e7,
                                                           poisson_ratio=0.25)
    breakage = DemBreakage(sim, {mat: quartz}, BreakageSettings(min_resolved_diameter=0.5 * RADIUS))
    return breakage, breakage.step


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nside", type=int, default=20)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--chunk", type=int, default=100)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    os.environ.setdefault("BREAKDEM_CPU_THREADS", str(args.threads))

    runs = {"plain": build(args.nside, False), "breakage, check every step": build(args.nside, True)}
    for _, step in runs.values():
        step(args.warmup)
    # the configurations advance together in chunks of --chunk steps, in turn, so that a
    # change of the machine's load during the run hits all of them alike
    times = {name: [] for name in runs}
    cpu = {name: [] for name in runs}
    for _ in range(args.repeat):
        wall = dict.fromkeys(runs, 0.0)
        used = dict.fromkeys(runs, 0.0)
        for _ in range(args.steps // args.chunk):
            for name, (_, step) in runs.items():
                t0, c0 = time.perf_counter(), time.process_time()
                step(args.chunk)
                wall[name] += time.perf_counter() - t0
                used[name] += time.process_time() - c0
        for name in runs:
            times[name].append(wall[name])
            cpu[name].append(used[name])
    n = args.nside ** 3
    steps = args.chunk * (args.steps // args.chunk)
    base = statistics.median(times["plain"])
    base_cpu = statistics.median(cpu["plain"])
    print(f"N = {n}, {steps} steps per timed loop in chunks of {args.chunk}, median of {args.repeat}, "
          f"threads {args.threads}")
    for name in runs:
        t, c = statistics.median(times[name]), statistics.median(cpu[name])
        owner = runs[name][0]
        broken = len(owner.event_log) if hasattr(owner, "event_log") else "-"
        events = "-"
        if hasattr(owner, "B"):
            events = int(owner.B.event_count.to_numpy().sum())
        print(f"  {name:26s} wall {t:7.3f} s ({n * steps / t / 1e6:5.2f} M particle-steps/s, ratio "
              f"{t / base:5.3f})  cpu {c:7.3f} s (ratio {c / base_cpu:5.3f})  broken {broken}  "
              f"events ended {events}")


if __name__ == "__main__":
    main()
