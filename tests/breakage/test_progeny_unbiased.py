"""The "unbiased" fragment sizes: per parent exact mass, on average B (no Taichi).

:func:`breakdem.breakage.progeny.unbiased_fragment_sizes` draws each parent's
family so that the expected mass passing every aperture is m·B.  Checked
here by Monte Carlo over parents: the mean family passing a set of
apertures (the family's bin edges and a √2 series that cuts through bins)
equals B within z·SE, SE = sd/√N of the per-parent fractions, z = 3.29
(two-sided α = 0.001 per aperture; the seeds are fixed).  The deterministic
"floor" families fail the same check (they are finer than B by up to one
sphere of the bin above each sieve), which shows the check can fail.
"""

import math

import numpy as np
import pytest

from breakdem import materials
from breakdem.breakage.fines import FinesAccumulator
from breakdem.breakage.progeny import (
    DEFAULT_BINS_PER_DECADE,
    family_passing,
    fragment_sizes,
    material_distribution,
    material_distributions,
    relative_edges,
    unbiased_family_sizes,
    unbiased_fragment_sizes,
)

Z = 3.29
D = 0.01
MASS = 1.0e-3


def granulite():
    return materials.fig17_case()["material"]


def apertures(cut):
    series = D * 2.0 ** (-0.25 - 0.5 * np.arange(12))
    return series[series >= cut * (1 - 1e-12)]


def batch(t10, rounding, count, d_min=0.2 * D, cap=60):
    B = material_distribution(granulite(), t10, D)
    rows = []
    for i in range(count):
        rng = np.random.default_rng([5, i]) if rounding == "unbiased" else None
        sizes = fragment_sizes(D, MASS, B, d_min, cap, rounding=rounding, rng=rng)
        sieves = np.unique(np.concatenate([sizes.edges[1:], apertures(sizes.cut_diameter)]))[::-1]
        rows.append(family_passing(sizes, sieves))
    rows = np.array(rows)
    target = B(sieves / D)
    se = rows.std(axis=0, ddof=1) / math.sqrt(count)
    return rows.mean(axis=0), target, se


@pytest.mark.parametrize("t10", [0.05, 0.12, 0.3])
def test_the_mean_family_is_B_at_every_sieve(t10):
    mean, target, se = batch(t10, "unbiased", 1500)
    z = (mean - target) / np.maximum(se, 1e-300)
    assert np.all(np.abs(z) <= Z), (t10, z)
    # and the deviation is small in absolute terms too (a few 1e-3 of the parent's mass)
    assert np.all(np.abs(mean - target) < 0.01)


@pytest.mark.parametrize("t10", [0.05, 0.3])
def test_the_floor_families_fail_the_same_check(t10):
    # deterministic: every parent's family is the same, the batch mean is that family, its SE 0;
    # it departs from B by more than the 0.01 the unbiased families keep to (finer at its own bin
    # edges, either way at sieves that cut through a bin of equal spheres)
    mean, target, _ = batch(t10, "floor", 2)
    assert np.max(np.abs(mean - target)) > 0.01, mean - target


def test_each_family_conserves_mass_and_respects_the_limits():
    B = material_distribution(granulite(), 0.2, D)
    for i in range(200):
        rng = np.random.default_rng([9, i])
        cap = int(rng.integers(1, 80))
        d_min = D * float(rng.uniform(0.05, 0.5))
        largest = float(rng.uniform(0.6, 1.0))       # e.g. 1 − 2δ/d: inside the shrunk parent
        sizes = fragment_sizes(D, MASS, B, d_min, cap, rounding="unbiased", rng=rng, largest=largest)
        assert math.fsum(sizes.masses) + sizes.fines_mass == pytest.approx(MASS, rel=1e-14, abs=0)
        assert sizes.fines_mass >= 0.0 and sizes.count <= cap
        assert np.all(sizes.diameters <= largest * D * (1 + 1e-12)) and np.all(sizes.diameters >= d_min * (1 - 1e-12))
        np.testing.assert_allclose(sizes.masses, MASS * (sizes.diameters / D) ** 3, rtol=1e-12)
        lumps = math.fsum(sizes.fines_lump_masses)
        assert lumps + sizes.fines_below_cut == pytest.approx(sizes.fines_mass, rel=1e-12, abs=1e-18)
        # lumps: the bins the cap turned into fines, between the smallest resolved edge and d_min;
        # below d_min (cut_diameter) the rest is distributed as B
        assert sizes.cut_diameter == pytest.approx(relative_edges(d_min / D, DEFAULT_BINS_PER_DECADE)[-1] * D,
                                                   rel=1e-12)
        assert np.all(sizes.fines_lump_diameters >= sizes.cut_diameter * (1 - 1e-12))
        assert np.all(sizes.fines_lump_diameters <= sizes.edges[-1] * (1 + 1e-12))


def test_a_family_cut_short_by_the_cap_keeps_the_fines_below_d_min_unbiased():
    """Where the cap stops a family, the mass it did not resolve is fines: its bins' targets as
    lumps at their sizes, and below d_min the fines target distributed as B.  Over many families
    (t10 = 3 %, cap 20: most reach it) the mean mass passing d_min and d_min/2 is m·B there, within
    3.29 standard errors (distributing the fines as B below the last resolved edge instead, which
    the lumps already fill, put 6-7 % too little below d_min: z ≈ −9 at 1500 families)."""
    B = material_distribution(granulite(), 0.03, D)
    d_min = 0.07 * D
    sieves = np.array([d_min, 0.5 * d_min])
    rows, capped = [], 0
    for i in range(600):
        sizes = fragment_sizes(D, MASS, B, d_min, 20, rounding="unbiased", rng=np.random.default_rng([5, i]))
        capped += sizes.cap_reached
        fines = FinesAccumulator(np.r_[D * (1 + 1e-9), sieves])
        fines.add_family_fines(sizes, B)
        rows.append(fines.product_size_distribution(sizes.diameters, sizes.masses)[1][1:])
    rows = np.array(rows)
    assert capped > 300                     # the case is the cap's
    z = (rows.mean(axis=0) - B(sieves / D)) / (rows.std(axis=0, ddof=1) / math.sqrt(len(rows)))
    assert np.all(np.abs(z) <= 3.29), z


def test_same_rng_same_family_and_an_rng_is_required():
    B = material_distribution(granulite(), 0.2, D)
    a = fragment_sizes(D, MASS, B, 0.1 * D, 100, rounding="unbiased", rng=np.random.default_rng(3))
    b = fragment_sizes(D, MASS, B, 0.1 * D, 100, rounding="unbiased", rng=np.random.default_rng(3))
    c = fragment_sizes(D, MASS, B, 0.1 * D, 100, rounding="unbiased", rng=np.random.default_rng(4))
    np.testing.assert_array_equal(a.diameters, b.diameters)
    assert not np.array_equal(a.diameters, c.diameters)
    with pytest.raises(ValueError, match="rng"):
        fragment_sizes(D, MASS, B, 0.1 * D, 100, rounding="unbiased")
    with pytest.raises(ValueError, match="rounding"):
        fragment_sizes(D, MASS, B, 0.1 * D, 100, rounding="round")


def test_a_batch_gives_each_parent_the_family_it_gets_alone():
    """:func:`unbiased_family_sizes` runs the bins of many parents in one loop; each parent's family
    is the one it gets sized alone with the same generator (parents of different sizes, one finer
    than d_min, caps that bind and caps that do not, a shrunk largest size), and the fines of the
    batch (:meth:`FinesAccumulator.family_fines`) are those of each family added alone.  The same
    arithmetic on padded arrays: equal to round-off (1e-12 relative; measured equal)."""
    material = granulite()
    d = np.array([D, 0.8 * D, D, 0.3 * D, 0.05 * D, D])
    mass = MASS * (d / D) ** 3
    t10 = np.array([0.02, 0.1, 0.3, 0.15, 0.2, 0.05])
    caps = [20, 100, 5, 40, 20, 1000]
    largest = np.array([1.0, 0.9, 1.0, 0.75, 1.0, 0.6])
    d_min = 0.07 * D
    batch = unbiased_family_sizes(d, mass, material_distributions(material, t10, d), d_min, caps,
                                  [np.random.default_rng([9, p]) for p in range(d.size)], largest=largest)
    alone = [unbiased_fragment_sizes(d[p], mass[p], material_distribution(material, t10[p], d[p]), d_min,
                                     caps[p], np.random.default_rng([9, p]), largest=largest[p])
             for p in range(d.size)]
    assert [a.count for a in alone] == [b.count for b in batch]
    assert any(a.cap_reached for a in alone) and not all(a.cap_reached for a in alone)
    assert alone[4].count == 0 and alone[4].fines_mass == mass[4]        # finer than d_min: all fines
    sieves = np.r_[D * (1 + 1e-9), D * 2.0 ** (-0.5 * np.arange(1, 14))]
    fines = FinesAccumulator(sieves).family_fines(batch, material_distributions(material, t10, d))
    for p, (a, b) in enumerate(zip(alone, batch)):
        np.testing.assert_allclose(b.diameters, a.diameters, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(b.fines_lump_masses, a.fines_lump_masses, rtol=1e-12, atol=1e-15 * MASS)
        assert b.fines_mass == pytest.approx(a.fines_mass, rel=1e-12, abs=1e-15 * MASS)
        assert math.fsum(b.masses) + b.fines_mass == pytest.approx(mass[p], rel=1e-14)
        single = FinesAccumulator(sieves)
        single.add_family_fines(a, material_distribution(material, t10[p], d[p]))
        np.testing.assert_allclose(fines[p], single.masses, rtol=1e-12, atol=1e-15 * MASS)
        assert math.fsum(fines[p]) == pytest.approx(a.fines_mass, rel=1e-12)
