"""Side-by-side A/B of two ways of stepping the same small scene.

``--compare loop-end`` (GPU backends, kernels/schedule.py): ``constant``,
every loop over the first n slots of a container runs to the container's
capacity, a compile-time constant (the engine's setting), against
``runtime``, the loops run to n, which Taichi launches as a grid-stride loop
of 65 536 threads (``MAX_CONSTANT_END = 0``).  On the CPU both variants are
the same code (the CPU backend always uses the run-time end).

``--compare serial`` (CPU): ``serial``, the steps of a ``step(n)`` call run
several per launch on one thread (kernels/step.advance_serially, whatever
the particle count), against ``parallel``, one launch of the parallel step
kernel per step (``serial_max_particles = 0``).

Two worker processes, one per variant, build the same small scene (a lattice
of ``--particles`` spheres settling on a plane; 2 particles is a collision
pair), compile and warm up, then step in alternating bursts, the order
swapped every round, so that noise lasting longer than a round hits both.
Prints each variant's median time per step, their ratio, and whether both
ended in the same state (positions, bit for bit: neither choice may
change results).

    python benchmarks/ab_stepping.py --compare loop-end --arch vulkan --particles 2 --rounds 6 --burst 100
    python benchmarks/ab_stepping.py --compare loop-end --arch vulkan --particles 1000 --rounds 6 --burst 20
    python benchmarks/ab_stepping.py --compare serial --arch cpu --particles 64 --rounds 6 --burst 500
    python benchmarks/ab_stepping.py --compare serial --arch cpu --particles 4096 --settle-steps 20000 --rounds 4 --burst 200
"""
import argparse
import hashlib
import json
import statistics
import subprocess
import sys
import time


def build(arch, particles):
    """A lattice of ``particles`` glass-like spheres (r = 1 mm) 0.1 mm apart above a plane, under gravity."""
    import numpy as np

    from breakdem.engine.simulation import Simulation

    radius, gap = 1e-3, 1e-4
    side = max(1, int(np.ceil(particles ** (1.0 / 3.0))))
    pitch = 2.0 * radius + gap
    cells = np.array([(i, j, k) for k in range(side) for j in range(side) for i in range(side)])[:particles]
    positions = (cells + 0.5) * pitch + np.array([0.0, 0.0, radius])
    sim = Simulation(arch=arch, capacity=max(4, particles), gravity=(0.0, 0.0, -9.81))
    glass = sim.add_material("glass", 2500.0, 5e7, 0.25)
    floor = sim.add_material("floor", 7800.0, float("inf"), 0.3)
    sim.set_contact(glass, glass, restitution=0.5, friction=0.5)
    sim.set_contact(glass, floor, restitution=0.5, friction=0.5)
    sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), floor)
    velocity = np.zeros_like(positions)
    if particles == 2:  # a head-on collision pair
        positions = np.array([[0.0, 0.0, 0.01], [2.0 * radius + gap, 0.0, 0.01]])
        velocity = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])
    sim.add_particles(positions, radius, glass, velocity=velocity)
    return sim


VARIANTS = {"loop-end": ("constant", "runtime"), "serial": ("serial", "parallel")}


def worker(args):
    from breakdem.kernels import schedule

    from breakdem.engine import backend

    if args.variant == "runtime":
        schedule.MAX_CONSTANT_END = 0
    backend.init(args.arch, "f64")
    sim = build(args.arch, args.particles)
    if args.variant == "serial":
        sim.serial_max_particles = max(sim.capacity, args.particles)
    elif args.variant == "parallel":
        sim.serial_max_particles = 0
    sim.step(1)   # set-up and compilation, untimed
    sim.step(20 + args.settle_steps)   # (--settle-steps: into the dense phase, on the pile)
    print("ready", flush=True)
    for line in sys.stdin:
        command = line.split()
        if command[0] == "burst":
            start = time.perf_counter()
            sim.step(int(command[1]))
            print(time.perf_counter() - start, flush=True)
        elif command[0] == "state":
            particles = sim.particles()
            digest = hashlib.sha256()
            for name in ("id", "position", "velocity"):
                digest.update(particles[name].tobytes())
            print(digest.hexdigest(), flush=True)
            return


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", choices=tuple(VARIANTS), default="loop-end")
    parser.add_argument("--arch", default="vulkan")
    parser.add_argument("--particles", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--burst", type=int, default=100, help="steps per variant and round")
    parser.add_argument("--settle-steps", type=int, default=0,
                        help="untimed steps before the bursts (the lattice settles into a pile: the dense phase)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--variant", choices=sum(VARIANTS.values(), ()), default="constant", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return worker(args)

    first, second = VARIANTS[args.compare]
    workers = {}
    for variant in (first, second):
        workers[variant] = subprocess.Popen(
            [sys.executable, __file__, "--worker", "--variant", variant, "--arch", args.arch,
             "--particles", str(args.particles), "--settle-steps", str(args.settle_steps)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    for proc in workers.values():
        while proc.stdout.readline().strip() != "ready":
            pass
    per_step = {variant: [] for variant in workers}
    for round_ in range(args.rounds):
        order = (first, second) if round_ % 2 == 0 else (second, first)
        for variant in order:
            proc = workers[variant]
            proc.stdin.write(f"burst {args.burst}\n")
            proc.stdin.flush()
            per_step[variant].append(float(proc.stdout.readline()) / args.burst)
    states = {}
    for variant, proc in workers.items():
        proc.stdin.write("state\n")
        proc.stdin.flush()
        states[variant] = proc.stdout.readline().strip()
        proc.wait()
    medians = {variant: statistics.median(times) for variant, times in per_step.items()}
    result = {
        "compare": args.compare, "arch": args.arch, "particles": args.particles,
        "settle_steps": args.settle_steps, "rounds": args.rounds,
        "burst": args.burst, "ms_per_step": {variant: round(1e3 * m, 4) for variant, m in medians.items()},
        f"{second}_over_{first}": round(medians[second] / medians[first], 3),
        "same_final_state": states[first] == states[second],
    }
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
