"""Eqs. 20-22: t10 in continuum and per-particle form, and primary breakage."""

import numpy as np
import pytest

from breakdem import data
from breakdem.model import (
    fracture_energy_cdf,
    median_fracture_energy_of_broken,
    t10_continuum,
    t10_particle,
    t10_primary,
)


def table4():
    rows = data.read_table(4)
    return rows, np.array([float(r["A_percent"]) for r in rows]) / 100, np.array([float(r["b_prime"]) for r in rows])


def test_eq22_primary_t10_spans_half_a_percent_to_above_five_only_for_the_exceptional():
    rows, A, b = table4()
    primary = 100 * t10_primary(A, b, k=0.95)          # %, k ≈ 0.95 (Sec. 4.1)
    # "from as low as 0.5 to, exceptionally, higher than 5 %" (Sec. 4.1)
    assert primary.min() == pytest.approx(0.5, abs=0.05)
    above_five = {rows[i]["name"] for i in np.flatnonzero(primary > 5)}
    assert above_five == {"Vermont marble", "Newfoundland iron ore"}
    # the exceptional ones are those with the exceptional A·b' (> 5 %; the rest ≤ 4.01 %)
    ab = np.array([float(r["A_b_prime_percent"]) for r in rows])
    assert above_five == {rows[i]["name"] for i in np.flatnonzero(ab > 5)}


def test_eq22_is_the_limit_of_eq21_at_ek_equal_E():
    assert t10_particle(37.0, 37.0, 0.5, 0.02, 0.95) == pytest.approx(t10_primary(0.5, 0.02, 0.95), rel=1e-15)
    assert t10_primary(0.5, 0.02, 0.95) == pytest.approx(0.5 * (1 - np.exp(-0.019)), rel=1e-14)


def test_eq20_limits():
    A, b = 0.475, 0.027
    # slope A·b' at the origin, saturation at A
    assert t10_continuum(1e-6, 1.0, A, b) / 1e-6 == pytest.approx(A * b, rel=1e-6)
    assert t10_continuum(1e6, 1.0, A, b) == pytest.approx(A, rel=1e-12)
    assert t10_continuum(0.0, 1.0, A, b) == 0.0
    e = np.linspace(0, 500, 51)
    assert np.all(np.diff(t10_continuum(e, 50.0, A, b)) > 0)


def test_E50b_is_the_median_of_the_broken():
    e50, sigma, ratio = 120.0, 0.9, 4.0
    for ek in (10.0, 90.0, 300.0):
        e50b = median_fracture_energy_of_broken(ek, e50, sigma, ratio)
        p = fracture_energy_cdf(ek, e50, sigma, ratio)
        assert fracture_energy_cdf(e50b, e50, sigma, ratio) == pytest.approx(p / 2, rel=1e-10)
        assert e50b < ek
    # a very low energy: the broken particles are just below eEk, so eEk/E50b → 1 (primary breakage)
    assert median_fracture_energy_of_broken(1e-3, e50, sigma) / 1e-3 == pytest.approx(1.0, abs=0.1)
    assert median_fracture_energy_of_broken(1e-300, e50, sigma) == 1e-300   # P underflows: the limit


def test_A_must_be_a_fraction():
    with pytest.raises(ValueError, match="A must be a fraction"):
        t10_primary(47.5, 0.027)


# -- the k of Eq. 21 consistent with Eq. 20 ----------------------------------------------------
def _fig17_granulite_e50():
    """E50 of the 31.5-26.5 mm Pedra Sul granulite (Eq. 10 at the class's geometric mean size, as in
    the paper's tests: no stiffness share), and its σ, Emax/E50, A, b' (Fig. 17 case, Table 4)."""
    from breakdem import materials
    from breakdem.model import median_fracture_energy

    g = materials.get("Pedra Sul granulite")
    d = np.sqrt(31.5 * 26.5) * 1e-3
    return float(median_fracture_energy(d, g.E_inf, g.d0, g.phi, stiffness_ratio=0.0)), 0.9, 5.0, g.A, g.b_prime


def test_consistent_k_of_the_granulite_example():
    """docs/model.md's worked example: k = 0.81, 0.78, 0.74, 0.74 at 60, 100, 200, 400 J/kg (two digits:
    ±0.005), and k = 0.95 puts the mean of Eq. 21 16 % and 25 % above Eq. 20 at 60 and 400 J/kg."""
    from breakdem.model import consistent_k, mean_t10_of_broken

    e50, sigma, ratio, A, b = _fig17_granulite_e50()
    energy = np.array([60.0, 100.0, 200.0, 400.0])
    k = consistent_k(energy, e50, sigma, ratio, b_prime=b)
    np.testing.assert_allclose(k, [0.81, 0.78, 0.74, 0.74], atol=0.005)
    e50b = median_fracture_energy_of_broken(energy, e50, sigma, ratio)
    excess = mean_t10_of_broken(energy, e50, sigma, ratio, A, b, 0.95) / t10_continuum(energy, e50b, A, b) - 1
    np.testing.assert_allclose(excess[[0, 3]], [0.16, 0.25], atol=0.005)


def test_mean_over_the_broken_matches_adaptive_quadrature():
    """The 64-node rule of mean_t10_of_broken against scipy's adaptive quad (tolerance 1e-12) over the
    lower tail, the median, the upper tail and beyond Emax, with and without truncation: 1e-9 relative
    (the rule itself reaches ~1e-11 here; 1e-9 leaves room for quad's own error)."""
    from scipy.integrate import quad

    from breakdem.model import fracture_energy_inverse_cdf, mean_t10_of_broken

    for sigma, ratio, b, k in ((0.9, 5.0, 0.027, 0.8), (0.4, np.inf, 0.3, 1.3), (1.2, 2.0, 0.1, 0.6)):
        for ek in (0.05, 0.3, 1.0, 3.0, 30.0):
            p = float(fracture_energy_cdf(ek, 1.0, sigma, ratio))

            def f(u, p=p, ek=ek, sigma=sigma, ratio=ratio, b=b, k=k):
                return -np.expm1(-b * k * ek / fracture_energy_inverse_cdf(u * p, 1.0, sigma, ratio))

            want = 0.5 * quad(f, 0.0, 1.0, epsabs=1e-15, epsrel=1e-12, limit=400)[0]
            got = mean_t10_of_broken(ek, 1.0, sigma, ratio, 0.5, b, k)
            assert got == pytest.approx(want, rel=1e-9), (sigma, ratio, b, ek)


def test_consistent_k_makes_the_broken_average_eq20():
    """Monte Carlo, independent of the quadrature: 400 000 particles of one class drawn from Eqs. 7-8,
    those with E ≤ eEk broken, their mean Eq. 21 t10 at the consistent k against Eq. 20 at E50b:
    within 4 standard errors (a false alarm 6e-5 per comparison); the k = 0.95 mean (16-25 % above)
    is rejected by the same test at every energy."""
    from breakdem.model import consistent_k, sample_fracture_energy

    e50, sigma, ratio, A, b = _fig17_granulite_e50()
    E = sample_fracture_energy(np.random.default_rng(20), e50, sigma, ratio, size=400_000)
    for energy in (60.0, 150.0, 400.0):
        broken = E[E <= energy]
        want = t10_continuum(energy, median_fracture_energy_of_broken(energy, e50, sigma, ratio), A, b)
        k = float(consistent_k(energy, e50, sigma, ratio, b_prime=b))
        t10 = t10_particle(energy, broken, A, b, k)
        se = t10.std(ddof=1) / np.sqrt(broken.size)
        assert abs(t10.mean() - want) < 4 * se, (energy, t10.mean(), want, se)
        assert abs(t10_particle(energy, broken, A, b, 0.95).mean() - want) > 4 * se


def test_consistent_k_limits():
    """k → 1 where no particle breaks (the broken have E → eEk, and E50b → eEk): exactly 1 where P
    underflows; NaN where both forms have saturated at A (k then changes nothing); k does not depend
    on E50 once eEk is scaled with it."""
    from breakdem.model import consistent_k

    assert consistent_k(1e-9, 100.0, 0.5, b_prime=0.1) == 1.0           # P(1e-11 E50) underflows
    tail = consistent_k(0.05, 1.0, 0.5, np.inf, b_prime=0.1)               # P = 1e-9
    assert 0.97 < tail < 1.0
    assert np.isnan(consistent_k(1e4, 1.0, 0.5, np.inf, b_prime=0.1))
    ratio = np.array([0.3, 1.0, 4.0])
    np.testing.assert_allclose(consistent_k(ratio * 37.0, 37.0, 0.9, 5.0, b_prime=0.05),
                               consistent_k(ratio, 1.0, 0.9, 5.0, b_prime=0.05), rtol=1e-10)


def test_k_table_interpolates_the_consistent_k():
    """The DEM's table (linear in ln(eEk/E50), 128 nodes) halfway between nodes: the mean of Eq. 21 over
    the broken with the interpolated k against Eq. 20, within 1e-3 relative (what k is for; k itself
    errs by up to a few % where it climbs steeply near saturation, where it barely changes t10).
    Measured: 5e-5 (σ 0.9, 0.5), 1.7e-4 (σ 1.2), 7e-4 (σ 1.5, no truncation); 1e-3 is 20 times below
    the standard error of a mean t10 over 800 broken particles (a few %).  A fixed k gives a
    constant table; outside its range the end values hold."""
    from breakdem.model import k_from_table, k_table, mean_t10_of_broken

    for sigma, ratio, b in ((0.9, 5.0, 0.027), (0.5, np.inf, 0.3), (1.2, 3.0, 0.1), (1.5, np.inf, 0.02)):
        table = k_table(sigma, ratio, b_prime=b)
        first, step, values = table
        middle = np.exp(first + step * (np.arange(values.size - 1) + 0.5))
        mean = mean_t10_of_broken(middle, 1.0, sigma, ratio, 0.5, b, k_from_table(table, middle, 1.0))
        want = t10_continuum(middle, median_fracture_energy_of_broken(middle, 1.0, sigma, ratio), 0.5, b)
        np.testing.assert_allclose(mean, want, rtol=1e-3)
        assert k_from_table(table, 1e-30, 1.0) == values[0] and k_from_table(table, 1e30, 1.0) == values[-1]
    fixed = k_table(0.9, 5.0, b_prime=0.027, k=0.95)
    assert np.all(k_from_table(fixed, np.array([1e-6, 1.0, 1e6]), 1.0) == 0.95)
    with pytest.raises(ValueError, match="consistent"):
        k_table(0.9, 5.0, b_prime=0.027, k="median")
