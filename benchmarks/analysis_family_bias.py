"""Bias of the unbiased fragment sizes at a fixed t10: the mean product of N families against B.

One parent of the bundled campaign (31.5×26.5 mm Pedra Sul granulite, d = 28.9 mm), families
as DemBreakage builds them (``fragment_sizes(..., rounding="unbiased")``, fines with their
distribution), for each t10, bins per decade and cap: the relative bias (mean/B − 1) and its z
at the sieves of a √2 series, and the time per family.  numpy only.

Run: ``python benchmarks/analysis_family_bias.py [--t10 0.018 0.03] [--bins 20 40 80] [--cap 20 200]
[--count 1500] [--d-min-mm 2.0]`` (about a minute per row).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from breakdem import materials
from breakdem.breakage.fines import FinesAccumulator
from breakdem.breakage.progeny import fragment_sizes, material_distribution


def family_bias(t10, bins_per_decade, cap, count, d_min):
    material = materials.fig17_case()["material"]
    d = math.sqrt(31.5e-3 * 26.5e-3)
    m = 2700.0 * math.pi / 6.0 * d ** 3
    sieves = d * (1 + 1e-9) * 2.0 ** (-0.5 * np.arange(12))
    distribution = material_distribution(material, t10, d)
    expected = np.minimum(distribution(sieves / d), 1.0)
    rows, capped = [], 0
    start = time.perf_counter()
    for i in range(count):
        sizes = fragment_sizes(d, m, distribution, d_min, cap, bins_per_decade=bins_per_decade,
                               rounding="unbiased", rng=np.random.default_rng([3, i]), largest=0.98)
        capped += bool(sizes.cap_reached)
        fines = FinesAccumulator(sieves)
        fines.add_family_fines(sizes, distribution)
        rows.append(fines.product_size_distribution(sizes.diameters, sizes.masses)[1])
    per_family = (time.perf_counter() - start) / count
    rows = np.array(rows)
    mean, se = rows.mean(axis=0), rows.std(axis=0, ddof=1) / math.sqrt(count)
    z = np.where(se > 0, (mean - expected) / np.where(se > 0, se, 1.0), 0.0)
    return sieves, mean / expected - 1.0, z, per_family, capped / count


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--t10", type=float, nargs="+", default=[0.018, 0.03])
    parser.add_argument("--bins", type=int, nargs="+", default=[20, 40, 80])
    parser.add_argument("--cap", type=int, nargs="+", default=[20])
    parser.add_argument("--count", type=int, default=1500)
    parser.add_argument("--d-min-mm", type=float, default=2.0)
    args = parser.parse_args()
    shown = [2, 4, 6, 8, 10]
    for t10 in args.t10:
        for cap in args.cap:
            for bins in args.bins:
                sieves, bias, z, per_family, capped = family_bias(t10, bins, cap, args.count, args.d_min_mm * 1e-3)
                cells = "  ".join(f"{bias[k]:+.3f} ({z[k]:+.1f})" for k in shown)
                print(f"t10 {t10:.3f} cap {cap:3d} bins/decade {bins:3d}: {per_family * 1e3:5.2f} ms/family, "
                      f"cap reached {capped:.0%}; mean/B - 1 (z) at "
                      f"{', '.join(f'{sieves[k] * 1e3:.3g}' for k in shown)} mm: {cells}")


if __name__ == "__main__":
    main()
