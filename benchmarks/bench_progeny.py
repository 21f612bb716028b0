"""Cost of building progeny families on the fly vs. scaling one from a prepared table.

Run:  .venv/bin/python benchmarks/bench_progeny.py [--repeat 5]
Prints a Markdown table (median wall time of ``--repeat`` runs, after one
warm-up) for the Pedra Sul granulite (Tavares 2022, Tables 1/3/4) at several
t10, relative cut-offs x_min and caps:

- sizes:   breakdem.breakage.progeny.fragment_sizes (Eqs. 16-18 via breakdem.model)
- family:  sizes + placement inside the parent (build_family, default placement)
- scaled:  ProgenyFamilyTable.scaled (nearest family, truncation, scaling,
           sibling overlaps), the per-breakage cost with a table
and the time to build a table of 60 families (t10 = 1 % … 60 %).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from breakdem import materials
from breakdem.breakage.family_table import ProgenyFamilyTable, build_family
from breakdem.breakage.progeny import fragment_sizes, material_distribution


def median_time(function, repeat):
    function()                                   # warm-up (imports, scipy caches)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    material = materials.get("Pedra Sul granulite")
    d = 0.029
    m = material.density * np.pi / 6 * d ** 3
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    print()
    print("| t10 | x_min | cap | fragments | sibling pairs | sizes [ms] | sizes + placement [ms] "
          "| scaled from table [ms] |")
    print("|---|---|---|---|---|---|---|---|")
    table = ProgenyFamilyTable.for_material(material, [0.05, 0.1, 0.2, 0.4], 0.02, 500)
    for t10 in (0.05, 0.2, 0.4):
        B = material_distribution(material, t10, parent_diameter=d)
        for x_min, cap in ((0.1, 500), (0.05, 500), (0.02, 200), (0.02, 500)):
            sizes = fragment_sizes(d, m, B, x_min * d, cap)
            t_sizes = median_time(lambda: fragment_sizes(d, m, B, x_min * d, cap), args.repeat)
            t_family = median_time(
                lambda: build_family(B, t10, x_min, cap, rng=np.random.default_rng(0)),
                max(1, args.repeat // 2))
            t_scaled = median_time(lambda: table.scaled(t10, d, m, x_min * d, max_fragments=cap),
                                   args.repeat)
            pairs = table.scaled(t10, d, m, x_min * d, max_fragments=cap).sibling_pairs.shape[0]
            print(f"| {t10:.2f} | {x_min} | {cap} | {sizes.count} | {pairs} | {1e3 * t_sizes:.2f} | "
                  f"{1e3 * t_family:.0f} | {1e3 * t_scaled:.2f} |")
    start = time.perf_counter()
    ProgenyFamilyTable.for_material(material, np.linspace(0.01, 0.6, 60), 0.05, 200)
    print()
    print(f"table of 60 families (t10 1-60 %, x_min 0.05, cap 200): "
          f"{time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
