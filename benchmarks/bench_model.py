"""Speed of the numpy breakage model for 10⁶ particles (not a test: figures go to results_model.md).

    python benchmarks/bench_model.py [--particles 1000000] [--repeat 5]

Times (best and median of --repeat runs, wall clock, one process):
- Eq. 10 + Eqs. 7-8: a fracture energy for each of N particles of random
  size (per-particle E50), by inverse-CDF sampling;
- Eq. 12: damage of N stressing events, eEk/E uniform in [0, 1), and all
  within 1e-6 of 1 (the hard end for the solver);
- Eqs. 11-12 per particle: one stressing event on N particles
  (break or weaken), as in a DEM step;
- for scale: the fixed-point reference on 10³ events near eEk/E = 1 (one
  run: up to ~10⁶ iterations each), and
  Eqs. 16-17 (progeny CDF, its inverse) for 10⁵ (x, t10) pairs.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import time

import numpy as np
import scipy

from breakdem.model import (damage, damage_fixed_point, median_fracture_energy, progeny_cdf,
                            progeny_size_quantile, sample_fracture_energy, stress_particles)


def timed(function, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times)


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        return next(l.split(":", 1)[1].strip() for l in out.splitlines() if l.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        return platform.processor() or "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    n, repeat = args.particles, args.repeat
    rng = np.random.default_rng(0)

    # Pedra Sul granulite (Table 1, Fig. 17): sizes 0.5-31.5 mm
    size = np.exp(rng.uniform(np.log(0.5e-3), np.log(31.5e-3), n))
    energy_ratio = rng.random(n)
    near_one = 1.0 - rng.uniform(1e-12, 1e-6, n)
    fracture = sample_fracture_energy(rng, median_fracture_energy(size, 123.0, 0.91e-3, 1.68,
                                                                  stiffness_ratio=0.0), 0.9)
    absorbed = fracture * rng.uniform(0.0, 1.5, n)

    cases = [
        (f"sample fracture energy, Eq. 10 + 7-8 ({n:,} particles)",
         lambda: sample_fracture_energy(np.random.default_rng(1), median_fracture_energy(
             size, 123.0, 0.91e-3, 1.68, stiffness_ratio=0.0), 0.9, 4.0), n),
        (f"damage, Eq. 12 Newton, eEk/E uniform [0,1) ({n:,})", lambda: damage(energy_ratio, 3.5), n),
        (f"damage, Eq. 12 Newton, eEk/E in 1 - [1e-12, 1e-6] ({n:,})", lambda: damage(near_one, 3.5), n),
        (f"stress particles, Eqs. 11-12 (break or weaken) ({n:,})",
         lambda: stress_particles(fracture, absorbed, 3.5), n),
        ("damage, Eq. 12 fixed point (reference), eEk/E in 1 - [1e-12, 1e-6] (1,000; one run)",
         lambda: damage_fixed_point(near_one[:1_000], 3.5), 1_000),
        ("progeny CDF, Eqs. 16-17, distinct t10 per pair (100,000)",
         lambda: progeny_cdf(energy_ratio[:100_000], 0.3 * energy_ratio[-100_000:]), 100_000),
        ("progeny size quantile, inverse of Eq. 17 (100,000)",
         lambda: progeny_size_quantile(energy_ratio[:100_000], 0.3 * energy_ratio[-100_000:]), 100_000),
    ]
    print(f"machine: {cpu_model()}, {os.cpu_count()} logical CPUs; Python {platform.python_version()}, "
          f"numpy {np.__version__}, scipy {scipy.__version__}")
    print(f"repeat: {repeat} (best / median wall time); load average before: "
          f"{', '.join(f'{v:.2f}' for v in os.getloadavg())}\n")
    print("| case | best [s] | median [s] | per item, best [ns] |")
    print("|---|---|---|---|")
    for label, function, items in cases:
        best, median = timed(function, 1 if items < 100_000 else repeat)
        print(f"| {label} | {best:.3f} | {median:.3f} | {1e9 * best / items:.0f} |")


if __name__ == "__main__":
    main()
