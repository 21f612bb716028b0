"""Quick throughput probe of the "settle" benchmark scene (benchmarks/settle/SPEC.md, phase early).

Sets up the SPEC §3 initial lattice (splitmix64 jitter, bit-exact with
``benchmarks/settle/liggghts/gen_init.py``), runs ``--steps`` steps of dt = 5e-6 s after a
warm-up, and prints particle-steps/s of the timed loop (compile and warm-up
excluded, reported separately) and the end-state figures of SPEC §5 next to
the LIGGGHTS reference (the reference is at step 4000; compare only when
``--steps 4000``).

    python benchmarks/probe_settle.py --nside 20 --steps 4000 [--arch cpu] [--threads 2]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

RADIUS, DENSITY, SPACING, JITTER, SEED = 1.0e-3, 2650.0, 2.1e-3, 5.0e-5, 20240601
REFERENCE = {  # SPEC §5, LIGGGHTS step 4000
    20: dict(contacts_per_particle=1.89325, wall_contacts=564, com_z=0.0198766864, ke=2.956155e-4),
    40: dict(contacts_per_particle=0.91809, wall_contacts=1833, com_z=0.0404542765, ke=8.095128e-3),
}


def splitmix64_uniform(q):
    """u(q) = (splitmix64_q >> 11) 2^-53 for an array of output numbers q (SPEC §3)."""
    q = np.asarray(q, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = np.uint64(SEED) + (q + np.uint64(1)) * np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def lattice(nside):
    k, j, i = np.meshgrid(np.arange(nside), np.arange(nside), np.arange(nside), indexing="ij")
    p = (i + nside * (j + nside * k)).reshape(-1)
    ijk = np.stack([i.reshape(-1), j.reshape(-1), k.reshape(-1)], axis=1)[np.argsort(p)]
    p = np.sort(p)
    u = splitmix64_uniform(np.stack([3 * p, 3 * p + 1, 3 * p + 2], axis=1))
    return (ijk + 0.5) * SPACING + JITTER * (2.0 * u - 1.0)


def figures(sim):
    parts = sim.particles()
    c = sim.contacts()
    pair = c["j"] >= 0
    n = len(parts["id"])
    v = parts["velocity"]
    # SPEC §5 counts pairs with |x_i − x_j| ≤ 2r, i.e. overlap ≥ 0
    return dict(contacts_per_particle=2.0 * np.count_nonzero(pair) / n,
                wall_contacts=int(np.count_nonzero(~pair)),
                com_z=float(parts["position"][:, 2].mean()),
                ke=float(0.5 * np.sum(parts["mass"] * np.sum(v * v, axis=1))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nside", type=int, default=20)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    os.environ.setdefault("BREAKDEM_CPU_THREADS", str(args.threads))
    from breakdem.engine.simulation import Simulation

    position = lattice(args.nside)
    edge = args.nside * SPACING
    n = len(position)
    t0 = time.perf_counter()
    sim = Simulation(arch=args.arch, capacity=n, dt=5.0e-6, skin=0.2 * RADIUS)
    mat = sim.add_material("glass beads", density=DENSITY, young_modulus=5.0e7, poisson_ratio=0.25)
    sim.set_contact(mat, mat, restitution=0.5, friction=0.5)
    sim.add_particles(position, RADIUS, mat)
    sim.add_box((0.0, 0.0, 0.0), (edge, edge, edge), mat)
    print(f"N = {n}, sum x,y,z = {position.sum(axis=0)}, particle 0 at {position[0]}")
    # warm-up: compiles the kernels; these steps are part of the 4000 (the reference counts from t = 0)
    sim.step(args.warmup)
    t1 = time.perf_counter()
    rebuilds0 = sim.rebuild_count
    sim.step(args.steps - args.warmup)
    t2 = time.perf_counter()
    loop = t2 - t1
    steps = args.steps - args.warmup
    print(f"arch {args.arch}, threads {args.threads}: set-up + compile + {args.warmup} warm-up steps "
          f"{t1 - t0:.2f} s (not timed)")
    print(f"timed loop: {steps} steps in {loop:.3f} s -> {n * steps / loop / 1e6:.2f} M particle-steps/s, "
          f"{sim.rebuild_count - rebuilds0} rebuilds")
    got = figures(sim)
    ref = REFERENCE.get(args.nside)
    print(f"step {sim.step_count}:")
    for key, value in got.items():
        line = f"  {key:22s} {value:.10g}"
        if ref is not None and args.steps == 4000:
            line += f"   LIGGGHTS {ref[key]:.10g}   ratio {value / ref[key]:.5f}"
        print(line)


if __name__ == "__main__":
    main()
