"""Families prepared ahead (breakdem.breakage.family_table) and fines (breakdem.breakage.fines).

Tolerances: mass as in test_progeny_sizes (2 ulp of the parent mass, the
fines being the exact remainder after scaling).  Lookup: the family's t10
F(d/10) differs from the requested t10 by |t10_grid − t10| ≤ half the grid
spacing plus the family's own discreteness, 0 ≤ F(d/10) − t10_grid < one
sphere of the bin above d/10 (≤ (0.1·10^(1/20))³ = 1.41e-3), both derived in
the module docstrings.  Fines distributed by a distribution: relative 1e-12
(sums of a few dozen terms).
"""

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from breakdem import materials
from breakdem.breakage.family_table import ProgenyFamilyTable
from breakdem.breakage.fines import FinesAccumulator
from breakdem.breakage.placement import sibling_overlaps
from breakdem.breakage.progeny import fragment_sizes, material_distribution
from breakdem.model.sieves import root2_series
from breakdem.model.surface_breakage import surface_products_cdf

GRANULITE = materials.get("Pedra Sul granulite")   # D* = 0.17 mm, η = 0.64 (Table 3)
GRID = [0.05, 0.1, 0.2, 0.4]
X_MIN = 0.05
CAP = 150
T10_SIEVE_BOUND = (0.1 * 10 ** (1 / 20)) ** 3


@pytest.fixture(scope="module")
def table():
    return ProgenyFamilyTable.for_material(GRANULITE, GRID, X_MIN, CAP, relaxation_iterations=10,
                                           seed=1)


def mass(d):
    return GRANULITE.density * math.pi / 6 * d ** 3


def passing(family, sieve):
    """Fraction of the parent finer than ``sieve`` [m]; fines pass."""
    return (math.fsum(family.masses[family.diameters <= sieve]) + family.fines_mass) \
        / family.parent_mass


def test_nearest_lookup_and_its_error(table):
    assert table.family(0.14).t10 == 0.1
    assert table.family(0.16).t10 == 0.2
    assert table.family(0.15).t10 == 0.1          # tie: the lower one
    assert table.lookup_error_bound == pytest.approx(0.1)
    rng = np.random.default_rng(0)
    for t10 in rng.uniform(GRID[0], GRID[-1], 25):
        scaled = table.scaled(t10, 0.03, mass(0.03), 0.0015)
        grid_error = abs(scaled.t10_family - t10)
        local_half_spacing = 0.5 * max(np.diff(GRID)[np.searchsorted(GRID, t10) - 1], 0)
        assert grid_error <= local_half_spacing + 1e-15
        t10_of_family = passing(scaled, 0.003)
        assert 0.0 <= t10_of_family - scaled.t10_family < T10_SIEVE_BOUND
        assert abs(t10_of_family - t10) < grid_error + T10_SIEVE_BOUND


def test_scaled_families_are_mass_exact_and_inside_the_parent(table):
    rng = np.random.default_rng(1)
    for _ in range(300):
        d = 10 ** rng.uniform(-2.3, -1)          # 5 mm … 100 mm (cut always above D* here)
        m = mass(d) * rng.uniform(0.9, 1.1)
        d_min = d * 10 ** rng.uniform(-1.6, 0.1)
        margin = rng.uniform(0, 0.3) * d / 2 * 0.2
        scaled = table.scaled(rng.uniform(0.01, 0.6), d, m, d_min, margin=margin,
                              rotation=Rotation.random(random_state=rng).as_matrix())
        assert not scaled.built_on_the_fly
        for array in (scaled.offsets, scaled.diameters, scaled.masses, scaled.sibling_overlaps):
            assert np.all(np.isfinite(array))
        total = math.fsum([*scaled.masses, scaled.fines_mass])
        assert abs(total - m) <= 2 * np.spacing(m)
        assert scaled.fines_mass >= 0.0
        if scaled.count:
            assert scaled.diameters.min() >= d_min * (1 - 1e-12)
            assert scaled.diameters.max() <= d
            radius = np.linalg.norm(scaled.offsets, axis=1) + scaled.radii
            assert np.all(radius <= d / 2 - margin + 8 * np.finfo(float).eps * d)
        # the cut lies at d_min, or at most one bin (10^(1/20)) above it, unless the table's
        # cut-off or the cap moved it up (a parent finer than d_min is all fines, cut = d)
        family = table.family(scaled.t10_requested)
        if not scaled.cut_raised and family.cut <= d_min / d < 1.0:
            assert d_min * (1 - 1e-12) <= scaled.cut_diameter < d_min * 10 ** (1 / 20) * (1 + 1e-12)
        assert scaled.cut_raised == (d_min / d < X_MIN * (1 - 1e-12))
        pairs, overlaps = sibling_overlaps(scaled.offsets, scaled.radii)
        np.testing.assert_array_equal(pairs, scaled.sibling_pairs)
        # stored relative overlaps, scaled and rotated, equal freshly computed ones
        np.testing.assert_allclose(overlaps, scaled.sibling_overlaps, rtol=1e-9, atol=1e-15 * d)


def test_truncated_family_equals_one_built_directly_at_that_cut(table):
    # The table stores the finest family; cutting it at an edge must give exactly the
    # family fragment_sizes builds for that minimum size (same distribution, no jitter).
    d = 0.03
    compared = 0
    for t10 in GRID:
        for d_min in (0.0025, 0.006):
            scaled = table.scaled(t10, d, mass(d), d_min)
            if table.family(t10).cap_reached and scaled.cut_diameter <= table.family(t10).cut * d:
                continue
            direct = fragment_sizes(d, mass(d), material_distribution(GRANULITE, t10),
                                    scaled.cut_diameter, 10 ** 6)
            np.testing.assert_allclose(scaled.diameters, direct.diameters, rtol=1e-12)
            assert scaled.fines_mass == pytest.approx(direct.fines_mass, rel=1e-9)
            compared += 1
    assert compared >= 4     # the uncapped families (t10 = 5 %, 10 %) at both cuts at least


def test_per_parent_cap_drops_the_finest_bins(table):
    d, t10 = 0.03, 0.1
    full = table.scaled(t10, d, mass(d), 0.0015)
    capped = table.scaled(t10, d, mass(d), 0.0015, max_fragments=30)
    assert capped.cap_reached and not full.cap_reached and capped.count <= 30
    assert capped.cut_diameter > full.cut_diameter
    np.testing.assert_array_equal(capped.diameters, full.diameters[:capped.count])
    assert abs(math.fsum([*capped.masses, capped.fines_mass]) - mass(d)) <= 2 * np.spacing(mass(d))
    direct = fragment_sizes(d, mass(d), material_distribution(GRANULITE, t10), full.cut_diameter, 30)
    np.testing.assert_allclose(capped.diameters, direct.diameters, rtol=1e-12)
    pairs, overlaps = sibling_overlaps(capped.offsets, capped.radii)
    np.testing.assert_array_equal(pairs, capped.sibling_pairs)
    np.testing.assert_allclose(overlaps, capped.sibling_overlaps, rtol=1e-12)


def test_eq18_parent_finer_than_the_table_is_built_on_the_fly(table):
    # d = 3 mm: the table's t10 = 10 % family (not capped) is cut at 0.05 d = 0.15 mm, below
    # D* = 0.17 mm, where Eq. 18 makes B depend on the absolute size: the family is built
    # for this parent instead.
    d, d_min = 0.003, 0.0001
    assert not table.family(0.1).cap_reached
    scaled = table.scaled(0.1, d, mass(d), d_min)
    assert scaled.built_on_the_fly and scaled.cut_raised
    direct = fragment_sizes(d, mass(d), material_distribution(GRANULITE, 0.1, parent_diameter=d),
                            scaled.cut_diameter, CAP)
    np.testing.assert_allclose(scaled.diameters, direct.diameters, rtol=1e-12)
    assert abs(math.fsum([*scaled.masses, scaled.fines_mass]) - mass(d)) <= 2 * np.spacing(mass(d))


def test_table_is_deterministic(table):
    again = ProgenyFamilyTable.for_material(GRANULITE, GRID, X_MIN, CAP, relaxation_iterations=10,
                                            seed=1)
    for a, b in zip(table.families, again.families):
        np.testing.assert_array_equal(a.diameters, b.diameters)
        np.testing.assert_array_equal(a.offsets, b.offsets)


def test_fines_of_a_family_follow_B_below_the_cut_and_conserve_mass():
    d, t10 = 0.03, 0.2
    B = material_distribution(GRANULITE, t10, parent_diameter=d)   # Eq. 18 below D*
    sizes = fragment_sizes(d, mass(d), B, 0.002, 10 ** 6)
    fines = FinesAccumulator(root2_series(0.0316, 1e-5))
    fines.add_family_fines(sizes, B)
    assert fines.total_mass == pytest.approx(sizes.fines_mass, rel=1e-14)
    sieves, product = fines.product_size_distribution(sizes.diameters, sizes.masses)
    assert product[0] == pytest.approx(1.0, rel=1e-14)
    # product distribution = the family's own cumulative F at sieves ≥ the cut (lump at
    # the cut passes it) and B itself below the cut (fines distributed as B there)
    below = sieves < sizes.cut_diameter
    np.testing.assert_allclose(product[below], B(sieves[below] / d), rtol=1e-12, atol=1e-15)
    for sieve, value in zip(sieves[~below], product[~below]):
        assert value == pytest.approx(passing(sizes, sieve), rel=1e-12)


def test_surface_products_follow_eq19_and_accumulators_merge():
    dA, lam = 0.0003, 1.0
    one = FinesAccumulator(root2_series(0.001, 1e-6))
    one.add_surface_products(2e-4, dA, lam)
    sieves, product = one.product_size_distribution()
    np.testing.assert_allclose(product, surface_products_cdf(sieves, dA, lam), rtol=1e-12)
    other = FinesAccumulator(root2_series(0.001, 1e-6))
    other.add_at_size([1e-5, 3e-5], [0.0005, 2e-6])
    one.merge(other)
    assert one.total_mass == pytest.approx(2e-4 + 4e-5, rel=1e-14)
    with pytest.raises(ValueError, match="sieve series"):
        one.merge(FinesAccumulator(root2_series(0.002, 1e-6)))
    with pytest.raises(ValueError, match="top sieve"):
        one.add_at_size(1e-6, 0.01)
    with pytest.raises(ValueError, match="coarser than the top sieve"):
        one.add_surface_products(1e-6, 0.01, 1.0)


def test_breakage_modules_import_no_taichi():
    code = ("import sys, breakdem.breakage.progeny, breakdem.breakage.placement, "
            "breakdem.breakage.kinematics, breakdem.breakage.family_table, breakdem.breakage.fines; "
            "sys.exit('taichi' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
