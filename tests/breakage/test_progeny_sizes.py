"""Fragment sizes of one parent (breakdem.breakage.progeny): mass exactness, distribution, cap.

Tolerances:
- Mass: fines = fl(m − S) with S = fsum(masses), the correctly rounded sum
  (|S − Σ exact| ≤ ½ ulp(m), as S ≤ m).  If S ≥ m/2 the subtraction is exact
  (Sterbenz), otherwise it rounds by ≤ ½ ulp(fines) ≤ ½ ulp(m); the check's own
  fsum rounds by ≤ ½ ulp(m).  So |fsum(masses + fines) − m| ≤ 1.5 ulp(m): we
  allow 2 ulp(m).
- Distribution: at every edge x_k of the family's series F(x_k) = B(x_k) + c_k/m
  with 0 ≤ c_k < mass of the largest sphere of bin k (derived in the module
  docstring); checked one-sided against that bound, with 1e-12 for the
  round-off of B and of the cumulative sums.  On other sieves the two-sided
  bound of distribution_measure (derived in its docstring), same 1e-12.
"""

import math

import numpy as np
import pytest

from breakdem import materials
from breakdem.breakage.progeny import (distribution_measure, family_passing, fragment_sizes,
                                       material_distribution, relative_edges)
from breakdem.model.progeny import progeny_cdf
from breakdem.model.sieves import root2_series

GRANULITE = materials.get("Pedra Sul granulite")   # Table 1/3/4 granulite, with D*, η (Eq. 18)
DENSITY = GRANULITE.density


def sphere_mass(d, density=DENSITY):
    return density * math.pi / 6.0 * d ** 3


def check_mass_exact(sizes):
    m = sizes.parent_mass
    total = math.fsum([*sizes.masses, sizes.fines_mass])
    assert abs(total - m) <= 2 * np.spacing(m)
    assert sizes.fines_mass >= 0.0
    assert sizes.fines_below_cut >= 0.0
    assert math.fsum([*sizes.fines_lump_masses, sizes.fines_below_cut]) == pytest.approx(
        sizes.fines_mass, rel=1e-12, abs=4 * np.spacing(m))


def test_mass_exact_for_thousands_of_random_parents_and_t10():
    rng = np.random.default_rng(7)
    for case in range(2000):
        d = 10 ** rng.uniform(-3, -1)                     # 1 mm … 100 mm
        m = sphere_mass(d, rng.uniform(1000, 8000))
        d_min = d * 10 ** rng.uniform(-2.5, 0.3)          # includes parents finer than d_min
        cap = int(rng.integers(0, 400))
        t10 = rng.uniform(0.002, 0.7)
        jitter = np.random.default_rng(case) if case % 2 else None
        sizes = fragment_sizes(d, m, lambda x: progeny_cdf(x, t10), d_min, cap, rng=jitter)
        check_mass_exact(sizes)
        assert sizes.count <= cap
        assert np.all(np.isfinite(sizes.diameters)) and np.all(np.isfinite(sizes.masses))
        if sizes.count:
            assert sizes.diameters.max() <= d                 # never larger than the parent
            assert sizes.diameters.min() >= d_min * (1 - 1e-12)
            assert np.all(np.diff(sizes.diameters) <= 0)      # largest first
            # masses at the parent's density: m_k = m (D_k/d)^3
            np.testing.assert_allclose(sizes.masses, m * (sizes.diameters / d) ** 3, rtol=1e-14)


@pytest.mark.parametrize("t10", [0.05, 0.10, 0.20, 0.40])
@pytest.mark.parametrize("jitter", [False, True])
def test_family_reproduces_B_within_the_discreteness_bound(t10, jitter):
    d = 0.029          # Fig. 17 granulite, 31.5-26.5 mm
    B = material_distribution(GRANULITE, t10, parent_diameter=d)   # Eqs. 16-18
    rng = np.random.default_rng(3) if jitter else None
    sizes = fragment_sizes(d, sphere_mass(d), B, 0.001, 100_000, rng=rng)
    measure = distribution_measure(sizes, B)
    difference = measure.family_passing - measure.target_passing
    assert np.all(difference >= -1e-12)                     # one-sided: never coarser than B
    assert np.all(difference < measure.bound + 1e-12)
    # exact relation F(x_k) = B(x_k) + c_k/m at every edge
    np.testing.assert_allclose(difference, sizes.carry[1:] / sizes.parent_mass, atol=1e-12)
    # t10 of the family against the target: 0 ≤ t10_family − t10 < one sphere of the bin
    # above d/10, at most (0.1·10^(1/20))³ = 1.41e-3 of the parent mass
    assert measure.t10_target == pytest.approx(t10, rel=1e-12)
    assert 0.0 <= measure.t10_family - t10 < measure.t10_bound
    assert measure.t10_bound <= (0.1 * 10 ** (1 / 20)) ** 3 * (1 + 1e-12)
    assert measure.max_abs_difference < measure.bound.max()
    assert np.all(measure.lower_bound == 0.0)
    # on a standard √2 sieve series (apertures cutting through bins) the derived two-sided
    # bound −ΔB_k ≤ F − B < ΔB_k + one sphere of the bin above holds
    root2 = distribution_measure(sizes, B, root2_series(d, sizes.cut_diameter))
    difference = root2.family_passing - root2.target_passing
    assert np.all(difference >= root2.lower_bound - 1e-12)
    assert np.all(difference <= root2.bound + 1e-12)
    assert np.any(root2.lower_bound < 0.0)       # most apertures are not edges


def test_family_passing_counts_fines_and_equal_size_as_passing():
    sizes = fragment_sizes(1.0, 1.0, lambda x: progeny_cdf(x, 0.2), 0.05, 1000)
    assert family_passing(sizes, [1.0])[0] == pytest.approx(1.0, abs=1e-15)
    assert family_passing(sizes, [1e-9])[0] == pytest.approx(sizes.fines_mass, abs=1e-15)
    largest = sizes.diameters[0]
    below = family_passing(sizes, [largest * (1 - 1e-12)])[0]
    at = family_passing(sizes, [largest])[0]
    assert at - below == pytest.approx(sizes.masses[sizes.diameters == largest].sum(), rel=1e-12)


def test_deterministic_and_seeded():
    B = lambda x: progeny_cdf(x, 0.25)
    first = fragment_sizes(0.02, 0.01, B, 0.001, 300)
    again = fragment_sizes(0.02, 0.01, B, 0.001, 300)
    np.testing.assert_array_equal(first.diameters, again.diameters)
    assert first.fines_mass == again.fines_mass
    a = fragment_sizes(0.02, 0.01, B, 0.001, 300, rng=np.random.default_rng(11))
    b = fragment_sizes(0.02, 0.01, B, 0.001, 300, rng=np.random.default_rng(11))
    c = fragment_sizes(0.02, 0.01, B, 0.001, 300, rng=np.random.default_rng(12))
    np.testing.assert_array_equal(a.diameters, b.diameters)
    assert not np.array_equal(a.diameters, c.diameters)


@pytest.mark.parametrize("jitter", [False, True])
def test_cap_turns_the_finest_bins_into_fines(jitter):
    B = lambda x: progeny_cdf(x, 0.3)
    d, m, d_min = 0.03, sphere_mass(0.03), 0.0005
    seed = 5
    full = fragment_sizes(d, m, B, d_min, 10 ** 6,
                          rng=np.random.default_rng(seed) if jitter else None)
    assert not full.cap_reached
    cap = full.count // 4
    capped = fragment_sizes(d, m, B, d_min, cap, rng=np.random.default_rng(seed) if jitter else None)
    assert capped.cap_reached and capped.count <= cap
    check_mass_exact(capped)
    assert capped.cut_diameter > d_min
    # the capped family is the full one truncated at a bin edge: same coarse fragments
    kept = full.bin_index <= capped.bin_index.max()
    np.testing.assert_array_equal(capped.diameters, full.diameters[kept])
    assert capped.diameters.min() >= capped.cut_diameter * (1 - 1e-12)
    # and it keeps the distribution bound down to its cut
    measure = distribution_measure(capped, B)
    difference = measure.family_passing - measure.target_passing
    assert np.all((difference >= -1e-12) & (difference < measure.bound + 1e-12))
    assert capped.fines_mass > full.fines_mass


def test_parent_finer_than_min_diameter_is_all_fines():
    sizes = fragment_sizes(0.001, 1e-6, lambda x: progeny_cdf(x, 0.2), 0.002, 100)
    assert sizes.count == 0 and sizes.fines_mass == 1e-6 and sizes.fines_below_cut == 1e-6


def test_edges_put_the_t10_sieve_on_the_series():
    edges = relative_edges(0.013, 20)
    assert edges[0] == 1.0 and edges[20] == 0.1 and edges[-1] == 0.013
    assert np.all(np.diff(edges) < 0)


@pytest.mark.parametrize("kwargs, message", [
    (dict(parent_diameter=-1.0), "parent_diameter"),
    (dict(parent_mass=float("nan")), "parent_mass"),
    (dict(min_diameter=0.0), "min_diameter"),
    (dict(max_fragments=-1), "max_fragments"),
    (dict(max_fragments=2.5), "max_fragments"),
    (dict(cumulative_passing=lambda x: 100 * progeny_cdf(x, 0.2)), "fractions"),
    (dict(cumulative_passing=lambda x: 1 - progeny_cdf(x, 0.2)), "decrease"),
])
def test_bad_input_names_the_field(kwargs, message):
    arguments = dict(parent_diameter=0.01, parent_mass=1e-3,
                     cumulative_passing=lambda x: progeny_cdf(x, 0.2), min_diameter=0.001,
                     max_fragments=100)
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=message):
        fragment_sizes(**arguments)
