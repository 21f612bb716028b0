"""Extra cost of breakage on the settle scene when nothing breaks (issue 4: at most 20 %).

The SPEC §3 settle lattice of ``probe_settle.py`` (glass beads, r = 1 mm,
dt = 5e-6 s) is run side by side in one process: ``sim.step(n)`` without
breakage, and ``DemBreakage.step(n)`` with the Tavares model on (a quartz
material from the Tavares 2022 tables, fracture energies of hundreds of J/kg,
so settling under gravity breaks nothing), for each check ``--interval``.
Each configuration is compiled and warmed up first; the timed loops
alternate (plain, breakage, plain, ...) ``--repeat`` times and the medians
are compared.

    python benchmarks/bench_breakage.py --nside 20 --steps 2000 --interval 1 5 10 [--threads 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def build(nside, with_breakage, interval):
    from probe_settle import DENSITY, RADIUS, SPACING, lattice

    from breakdem import materials
    from breakdem.breakage_in_dem import BreakageSettings, DemBreakage
    from breakdem.simulation import Simulation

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
    breakage = DemBreakage(sim, {mat: quartz}, BreakageSettings(min_resolved_diameter=0.5 * RADIUS,
                                                                interval=interval))
    return breakage, breakage.step


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nside", type=int, default=20)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--interval", type=int, nargs="+", default=[1, 5, 10])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    os.environ.setdefault("BREAKDEM_CPU_THREADS", str(args.threads))

    runs = {"plain": build(args.nside, False, 1)}
    for k in args.interval:
        runs[f"breakage, check every {k}"] = build(args.nside, True, k)
    for _, step in runs.values():
        step(args.warmup)
    times = {name: [] for name in runs}
    for _ in range(args.repeat):
        for name, (_, step) in runs.items():
            t0 = time.perf_counter()
            step(args.steps)
            times[name].append(time.perf_counter() - t0)
    n = args.nside ** 3
    base = statistics.median(times["plain"])
    print(f"N = {n}, {args.steps} steps per timed loop, median of {args.repeat}, threads {args.threads}")
    for name, values in times.items():
        t = statistics.median(values)
        owner = runs[name][0]
        broken = len(owner.event_log) if hasattr(owner, "event_log") else "-"
        print(f"  {name:26s} {t:8.3f} s  {n * args.steps / t / 1e6:6.2f} M particle-steps/s  "
              f"ratio {t / base:5.3f}  broken {broken}")


if __name__ == "__main__":
    main()
