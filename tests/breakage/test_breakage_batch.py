"""Batch consistency: a batch struck once each reproduces Eq. 23 within statistical error.

The DEM batch: 300 spheres of one size class (d = 10 mm, the class
[d·2^¼, d·2^-¼] of a √2 series, representative size d exactly), each
hitting a steel plane once at the speed that gives eEk = 1.5 E50 (Eqs. 1,
9), with ``replace_at = "end_of_loading"``: a broken particle is replaced at
the end of its loading with eEk its whole loading work, so each particle
has exactly one stressing event, the single-event reading of Eq. 23 (with
``"fracture"`` the progeny take the rest of the load and may break again
in the same impact: more than one event).

The reading compared: Eq. 23 with the per-particle t10 of Eq. 21 (the DEM's
own: each particle breaks with t10 = A[1 − exp(−b' k eEk / E)] at its own E),
i.e. the expectation over the broken particles' E of B(s/d; t10), by
quadrature (``benchmarks/analysis_batch_eq23.py``,
``expected_passing_per_particle``); the model library's
:func:`breakdem.model.single_stressing_event` uses Eq. 20's continuum t10 at
E50b instead, which differs by the model's definition (by 0.002-0.015 of the
product at these sieves for this material, 0.008-0.020 for Table 4's b':
``benchmarks/analysis_batch_eq23.md``), so it is not what a per-particle DEM
reproduces.  Unbroken particles lose ξ by Eq. 15
with products by Eq. 19 in both.

Statistical error: each parent's product (its fragments, fines and surface
products) passes sieve s in a fraction F_i(s); the batch product is their
mean (equal parent masses), with standard error SE = sd(F_i)/√N.  The test
asserts |F_dem − F_23| ≤ z·SE at every sieve where SE > 0, z = 3.29
(two-sided α = 0.001 per sieve, Bonferroni: < 0.8 % for the 8 sieves of one
comparison; the seed is fixed, so the outcome is deterministic anyway).  A
second test compares the broken parents alone with E[B | E ≤ eEk] (no
Bernoulli term in the SE: it detects the whole-sphere bias of the "floor"
families, z = 13, which the whole batch at N = 800 does not).  The material's b'
is 0.3 instead of Table 4's 0.027 so that t10 is 12-47 %: at t10 ≲ 2 % (B
almost all in the top 10 % of sizes) whole spheres cannot follow B in
expectation with the sequential scheme (a measured residual bias,
``benchmarks/analysis_batch_eq23.md``).
"""

import math

import numpy as np
import pytest
from support.benchmark_modules import load_benchmark
from support.breakage_scenes import (
    POISSON, RADIUS, SHARE, YOUNG, broken_parents, cpu_only, granulite, impact_scene, median_energy, settings)
from support.loading_work import peak_sampling_bound
from support.materials import STEEL

from breakdem import model

pytestmark = pytest.mark.taichi

Z = 3.29
COUNT = 800


analysis = load_benchmark("analysis_batch_eq23")


def material_of_test():
    return granulite(b_prime=0.3)


def _median_energy(material, d):

    return median_energy(material, d)


_RUN = {}


def batch_run():
    """The DEM batch (once per session): per-parent product fractions and the energies."""
    if _RUN:
        return _RUN
    material = material_of_test()
    d = 2 * RADIUS
    e50 = _median_energy(material, d)
    sieves = d * 2.0 ** (0.25 - 0.5 * np.arange(9))
    d_min, cap = sieves[5], 60
    sim, breakage, ids = impact_scene(material, [1.5 * e50] * COUNT,
                                      settings(min_resolved_diameter=d_min, sieves=sieves,
                                               max_progeny_per_parent=cap, replace_at="end_of_loading"))
    dt_impact = sim.dt      # (the fragments' set-ups shorten it later)
    breakage.step(400)
    broken = broken_parents(breakage, ids)
    table = breakage.event_table()
    first = table["generation"] == 0
    # one stressing event per particle: every unbroken one had one event, no fragment broke
    count, measured, _ = breakage.last_events(ids[~broken])
    assert np.all(count == 1) and np.all(first), (np.unique(count), first.sum(), len(first))
    assert np.all(table["progeny"] < cap)           # no family cut by the cap: fines all below d_min
    # per-parent product fractions
    mass = 4 / 3 * math.pi * RADIUS ** 3 * material.density
    part_ids, diameters, masses = breakage.sizes()
    parent = dict(zip(sim.particles()["id"], sim.particles()["parent_id"]))
    parent_of = np.array([parent[i] for i in part_ids])
    rows = []
    events = {e.particle_id: e for e in breakage.event_log}
    # surface-breakage products (Eq. 15 mass, Eq. 19 sizes): of an unbroken parent, and of the
    # fragments of a broken one (they touch their siblings: small events of their own)
    lost = breakage.B.surface_mass_lost.to_numpy()
    surface = model.surface_products_cdf(sieves, material.dA, material.lambda_)
    for pid in ids:
        if pid in events:
            e = events[pid]
            mine = parent_of == pid
            resolved = np.array([math.fsum(masses[mine][diameters[mine] <= s * (1 + 1e-12)]) for s in sieves])
            B = model.progeny_cdf(np.append(sieves, d_min) / e.diameter, e.t10, parent_size=e.diameter,
                                  D_star=material.D_star, eta=material.eta)
            fines_share = np.where(sieves >= d_min * (1 - 1e-12), 1.0, B[:-1] / B[-1])
            rows.append((resolved + e.fines_mass * fines_share
                         + math.fsum(lost[part_ids[mine]]) * surface) / e.mass)
        else:
            mine = part_ids == pid
            rows.append((np.where(diameters[mine][0] <= sieves, masses[mine][0], 0.0) + lost[pid] * surface)
                        / mass)
    rows = np.array(rows)
    energy = np.concatenate([table["energy"], measured])
    _, passing = breakage.product_size_distribution()
    _RUN.update(material=material, d=d, e50=e50, sieves=sieves, rows=rows, energy=float(np.mean(energy)), dt=dt_impact,
                passing=passing, breakage=breakage, broken=broken)
    return _RUN


def z_scores(run, expected):
    mean = run["rows"].mean(axis=0)
    se = run["rows"].std(axis=0, ddof=1) / math.sqrt(len(run["rows"]))
    informative = se > 1e-9        # at and above the parent size every parent passes all (to round-off)
    return (mean[informative] - expected[informative]) / se[informative], mean, se, informative


def expected_product(run, **changes):
    material = run["material"].with_values(**changes) if changes else run["material"]
    return analysis.expected_passing_per_particle(material, run["d"], run["sieves"], run["energy"], run["e50"])


def expected_broken_product(run, **changes):
    """E[B(s/d; t10 of Eq. 21) | E ≤ eEk]: the mean product of the broken parents."""
    material = run["material"].with_values(**changes) if changes else run["material"]
    return analysis.expected_passing_per_particle(material, run["d"], run["sieves"], run["energy"], run["e50"],
                                                  broken_only=True)


def broken_z_scores(run, expected):
    rows = run["rows"][run["broken"]]
    mean = rows.mean(axis=0)
    se = rows.std(axis=0, ddof=1) / math.sqrt(len(rows))
    informative = se > 1e-9        # at and above the parent size every parent passes all (to round-off)
    return (mean[informative] - expected[informative]) / se[informative], mean, se, informative


@cpu_only
def test_batch_one_impact_each_reproduces_eq23_within_statistical_error(ti_arch):
    run = batch_run()
    # the batch product of the engine (resolved + fines + surface products) is the mean of the
    # parents' products (equal masses): the per-parent fractions the SE comes from are the product's
    np.testing.assert_allclose(run["rows"].mean(axis=0), run["passing"], rtol=0, atol=1e-12)
    assert abs(run["breakage"].total_mass() - run["breakage"].initial_mass) <= 1e-13 * run["breakage"].initial_mass
    # eEk of the events: e v²/2, the kinetic energy each contact took, less at most the kinetic
    # energy of the sample nearest the peak (one contact each: tests/support/loading_work.py)
    mass = 4 / 3 * math.pi * RADIUS ** 3 * run["material"].density
    speed = math.sqrt(2.0 * 1.5 * run["e50"] / SHARE)
    bound = peak_sampling_bound(YOUNG, POISSON, STEEL[2], STEEL[3], RADIUS, mass, speed, run["dt"])
    assert 1.5 * run["e50"] * (1 - bound) <= run["energy"] <= 1.5 * run["e50"] * (1 + 1e-9), \
        (run["energy"] / (1.5 * run["e50"]) - 1, bound)
    expected = expected_product(run)
    z, mean, se, informative = z_scores(run, expected)
    assert np.all(np.abs(z) <= Z), (z, mean, expected, se)
    # the sieves at and above the parent size pass everything in both
    np.testing.assert_allclose(mean[~informative], expected[~informative], atol=1e-9)
    assert informative.sum() == len(run["sieves"]) - 1
    # the proportion broken is Eq. 7's at that eEk (Eq. 4 interval)
    p = float(model.fracture_energy_cdf(run["energy"], run["e50"], run["material"].sigma))
    assert abs(run["broken"].mean() - p) <= Z * math.sqrt(p * (1 - p) / COUNT)


@cpu_only
def test_broken_parents_products_average_to_B_of_eq21(ti_arch):
    """The sharper half of Eq. 23: the broken parents' mean product vs E[B(s/d; t10) | E ≤ eEk].

    Without the broken/unbroken Bernoulli variance the SE is 2-3 times smaller; it detects the
    whole-sphere discretisation of the deterministic ("floor") families (z = 13 at 0.595 d on this
    run, measured with ``rounding = "floor"``), which the whole-batch comparison cannot at N = 800.
    """
    run = batch_run()
    expected = expected_broken_product(run)
    z, mean, se, informative = broken_z_scores(run, expected)
    assert np.all(np.abs(z) <= Z), (z, mean, expected, se)
    np.testing.assert_allclose(mean[~informative], expected[~informative], atol=1e-9)
    assert informative.sum() == len(run["sieves"]) - 1


@cpu_only
def test_mean_t10_of_the_broken_is_eq20s(ti_arch):
    """Eq. 21 with the consistent k (the material's default) averages to Eq. 20 over the particles
    that break: the batch's mean t10 of the broken within 3 standard errors of Eq. 20's t10 at the
    measured eEk and E50b (a false alarm 0.27 %; the seed is fixed anyway).  Eq. 21 with the paper's
    k = 0.95 over the same events lies above (t10 of this b' = 0.3 is 12-47 %, near saturation,
    where k matters least: 0.236 against 0.227, 2.2 SE; for Table 4's b' = 0.027 the model tests
    show 16-25 %)."""
    run = batch_run()
    material, energy, e50 = run["material"], run["energy"], run["e50"]
    events = [e for e in run["breakage"].event_log if e.generation == 0]
    t10 = np.array([e.t10 for e in events])
    se = t10.std(ddof=1) / math.sqrt(t10.size)
    e50b = model.median_fracture_energy_of_broken(energy, e50, material.sigma, material.Emax_over_E50)
    want = float(model.t10_continuum(energy, e50b, material.A, material.b_prime))
    assert abs(t10.mean() - want) <= 3 * se, (t10.mean(), want, se)
    fixed = model.t10_particle(np.array([e.energy for e in events]), np.array([e.fracture_energy for e in events]),
                               material.A, material.b_prime, 0.95)
    assert fixed.mean() > t10.mean()


@cpu_only
@pytest.mark.parametrize("change", [dict(b_prime=0.25), dict(A=0.4), dict(sigma=0.7)])
def test_the_batch_comparison_rejects_a_wrong_model(ti_arch, change):
    """The same DEM run against Eq. 23 with t10 (b' −17 %, A −16 %) or σ (−22 %) wrong."""
    run = batch_run()
    z, mean, se, informative = broken_z_scores(run, expected_broken_product(run, **change))
    assert np.max(np.abs(z)) > Z, z
