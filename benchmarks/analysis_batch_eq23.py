"""Why the DEM batch product differs from Eq. 23: the contributions, numpy only.

The case of ``tests/breakage/test_breakage_batch.py`` (and the old bound test in
``tests/breakage/test_breakage_dem.py``): one size class of Pedra Sul granulite
spheres (d = 10 mm, the class [d·2^¼, d·2^-¼] of a √2 series, so the
class's representative size is d exactly), each absorbing eEk = 1.5 E50
once; resolved fragments down to the sieve d·2^-2.25; at most 60 per
parent; families from the 40-entry t10 table DemBreakage builds.

Rows (each the product fraction passing the test's sieves):

1. Eq. 23 of the model library (:func:`breakdem.model.single_stressing_event`,
   t10 of Eq. 20 at the median E50b of the broken).
2. Eq. 23 with the per-particle t10 of Eq. 21: the expectation over the
   broken particles' own E (E ≤ eEk) of B(s/d; t10(eEk, E)), by quadrature
   (:func:`expected_passing_per_particle`): what a DEM that breaks by
   Eq. 21 should reproduce.
3. + the t10 table (nearest grid t10, B continuous).
4. + whole-sphere families (the sizes ``DemBreakage`` gives, fines with
   their distribution): Monte Carlo over N parents.

Run: ``python benchmarks/analysis_batch_eq23.py [--count N]`` (seconds).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from breakdem import materials, model
from breakdem.breakage.family_table import ProgenyFamilyTable
from breakdem.breakage.fines import FinesAccumulator
from breakdem.breakage.progeny import material_distribution

RADIUS = 0.005
YOUNG, POISSON = 1.0e10, 0.25
RATIO = float(model.stiffness_ratio(YOUNG, POISSON))
SHARE = float(model.energy_share(RATIO))


def case(b_prime=None):
    """(material, d [m], sieves [m], absorbed eEk [J/kg], E50 [J/kg]) of the test (b' of Table 4
    unless ``b_prime`` is given)."""
    extra = {} if b_prime is None else dict(b_prime=b_prime)
    material = materials.fig17_case()["material"].with_values(gamma=3.5, young_modulus=YOUNG,
                                                             poisson_ratio=POISSON, **extra)
    d = 2 * RADIUS
    e50 = float(model.median_fracture_energy(d, material.E_inf, material.d0, material.phi,
                                             stiffness_ratio=RATIO))
    sieves = d * 2.0 ** (0.25 - 0.5 * np.arange(9))
    return material, d, sieves, 1.5 * e50, e50


def eq23(material, sieves, absorbed):
    """Product passing each sieve by Eq. 23 (model library), one class at the top."""
    weights = np.zeros(len(sieves))
    weights[0] = 1.0
    result = model.single_stressing_event(material, model.SizeClasses(sieves), weights,
                                          absorbed / SHARE, stiffness_ratio=RATIO)
    return result.cumulative_passing[:len(sieves)], result


def eq21_k(material, absorbed, e50):
    """Eq. 21's k of ``material`` at eEk = ``absorbed`` for E50 = ``e50`` [J/kg], as the DEM reads it."""
    return float(model.eq21_k(absorbed, e50, material.sigma, material.Emax_over_E50, b_prime=material.b_prime,
                              k=material.k))


def surface_passing(material, d, sieves, absorbed):
    """Per unbroken particle: fraction of its mass passing each sieve (Eq. 15 loss, Eq. 19 sizes)."""
    xi = float(model.surface_mass_loss(d, absorbed, material.kappa))
    products = model.surface_products_cdf(sieves, material.dA, material.lambda_)
    resolved = np.where(d * (1 - xi) ** (1 / 3) <= sieves, 1.0 - xi, 0.0)
    return xi * products + resolved


def expected_passing_per_particle(material, d, sieves, absorbed, e50, t10_of=None, nodes=4000,
                                  broken_only=False):
    """Eq. 23 with Eq. 21's per-particle t10 (:func:`breakdem.model.per_particle_product`)."""
    return model.per_particle_product(material, d, sieves, absorbed, e50, nodes=nodes, t10_of=t10_of,
                                      broken_only=broken_only)


def table_for(material, d, d_min, cap, seed=11):
    """The t10 table DemBreakage builds for this case (its ``_build_table``)."""
    grid = np.linspace(0.005, min(float(material.A), 0.99), 40)
    return ProgenyFamilyTable.for_material(material, grid, min(d_min / d, 0.5), cap, seed=seed)


def family_product(family, material, sieves):
    """One parent's product passing each sieve: resolved fragments + fines (as DemBreakage)."""
    fines = FinesAccumulator(sieves)
    fines.add_family_fines(family, material_distribution(material, family.t10_family,
                                                         family.parent_diameter))
    _, passing = fines.product_size_distribution(family.diameters, family.masses)
    return passing


def monte_carlo_families(material, d, sieves, absorbed, e50, table, d_min, cap, count, seed=0):
    """Batch product of ``count`` parents broken per particle, with the table's whole-sphere families.

    Returns (mean passing, standard error per sieve, per-parent passing).
    """
    rng = np.random.default_rng(seed)
    E = model.fracture_energy_inverse_cdf(rng.random(count), e50, material.sigma)
    t10 = model.t10_particle(absorbed, np.minimum(E, absorbed), material.A, material.b_prime,
                             eq21_k(material, absorbed, e50))
    mass = 4 / 3 * math.pi * (d / 2) ** 3 * material.density
    unbroken = surface_passing(material, d, sieves, absorbed)
    rows = []
    for i in range(count):
        if E[i] > absorbed:
            rows.append(unbroken)
            continue
        rows.append(family_product(table.scaled(t10[i], d, mass, d_min, max_fragments=cap,
                                                rng=np.random.default_rng([seed, i]))
                                   if _takes_rng(table) else
                                   table.scaled(t10[i], d, mass, d_min, max_fragments=cap),
                                   material, sieves))
    rows = np.array(rows)
    return rows.mean(axis=0), rows.std(axis=0, ddof=1) / math.sqrt(count), rows


def monte_carlo_on_the_fly(material, d, sieves, absorbed, e50, d_min, cap, count, rounding, seed=0):
    """As :func:`monte_carlo_families`, sizes built per parent for its exact t10 (``rounding``)."""
    from breakdem.breakage.progeny import fragment_sizes

    rng = np.random.default_rng(seed)
    E = model.fracture_energy_inverse_cdf(rng.random(count), e50, material.sigma)
    t10 = model.t10_particle(absorbed, np.minimum(E, absorbed), material.A, material.b_prime,
                             eq21_k(material, absorbed, e50))
    mass = 4 / 3 * math.pi * (d / 2) ** 3 * material.density
    unbroken = surface_passing(material, d, sieves, absorbed)
    rows = []
    for i in range(count):
        if E[i] > absorbed:
            rows.append(unbroken)
            continue
        B = material_distribution(material, t10[i], d)
        sizes = fragment_sizes(d, mass, B, d_min, cap, rounding=rounding,
                               rng=np.random.default_rng([seed, i]) if rounding != "floor" else None)
        fines = FinesAccumulator(sieves)
        fines.add_family_fines(sizes, B)
        rows.append(fines.product_size_distribution(sizes.diameters, sizes.masses)[1])
    rows = np.array(rows)
    return rows.mean(axis=0), rows.std(axis=0, ddof=1) / math.sqrt(count), rows


def _takes_rng(table):
    import inspect

    return "rng" in inspect.signature(table.scaled).parameters


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20000, help="parents in the Monte Carlo rows")
    parser.add_argument("--b-prime", type=float, default=None, help="b' (default: Table 4's 0.027)")
    args = parser.parse_args(argv)
    material, d, sieves, absorbed, e50 = case(args.b_prime)
    d_min, cap = sieves[5], 60
    f23, result = eq23(material, sieves, absorbed)
    table = table_for(material, d, d_min, cap)
    pp = expected_passing_per_particle(material, d, sieves, absorbed, e50)
    grid = lambda E: table.t10_grid[[table.nearest_index(t) for t in
                                     model.t10_particle(absorbed, E, material.A, material.b_prime,
                                                        eq21_k(material, absorbed, e50))]]
    pp_table = expected_passing_per_particle(material, d, sieves, absorbed, e50, t10_of=grid)
    mc, se, _ = monte_carlo_families(material, d, sieves, absorbed, e50, table, d_min, cap, args.count)
    floor, floor_se, _ = monte_carlo_on_the_fly(material, d, sieves, absorbed, e50, d_min, cap, args.count,
                                                "floor")
    fair, fair_se, _ = monte_carlo_on_the_fly(material, d, sieves, absorbed, e50, d_min, cap, args.count,
                                              "unbiased")
    print(f"eEk = {absorbed:.2f} J/kg = 1.5 E50; P = {result.breakage_probability[0]:.4f}; "
          f"Eq. 20 t10 = {result.t10[0]:.5f} (E50b = {result.median_fracture_energy_of_broken[0]:.2f} J/kg)")
    header = "| row | " + " | ".join(f"{s / d:.3f} d" for s in sieves) + " |"
    print(header)
    print("|---" * (len(sieves) + 1) + "|")
    for name, values in (("1 Eq. 23 (Eq. 20 t10)", f23), ("2 Eq. 23, Eq. 21 per particle", pp),
                         ("3 + table t10 (nearest)", pp_table),
                         (f"4 + whole-sphere families (MC N={args.count})", mc),
                         ("  its standard error", se),
                         (f"5 floor families, exact t10 (MC)", floor), ("  its standard error", floor_se),
                         (f"6 unbiased families, exact t10 (MC)", fair), ("  its standard error", fair_se),
                         ("6 − 2 in standard errors", (fair - pp) / np.maximum(fair_se, 1e-300))):
        print(f"| {name} | " + " | ".join(f"{v:.4f}" for v in values) + " |")


if __name__ == "__main__":
    main()
