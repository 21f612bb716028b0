"""Eqs. 16-18: tn from t10, the cumulative progeny distribution and its inverse."""

import numpy as np
import pytest
from scipy.special import betainc

from breakdem.model import TABLE2_ALPHA, TABLE2_BETA, TABLE2_N, progeny_cdf, progeny_size_quantile, tn_from_t10

T10 = np.array([0.001, 0.005, 0.01, 0.05, 0.1, 0.2, 0.3, 0.5, 0.76])   # up to Table 4's largest A


def test_table2_is_the_paper_default():
    np.testing.assert_array_equal(TABLE2_N, [1.2, 1.5, 2, 4, 25, 50, 75])
    np.testing.assert_array_equal(TABLE2_ALPHA, [0.448, 0.706, 0.959, 1.105, 0.981, 0.956, 0.934])
    np.testing.assert_array_equal(TABLE2_BETA, [10.508, 7.913, 5.780, 2.619, 0.524, 0.339, 0.255])


def test_eq16_is_the_regularized_incomplete_beta_function():
    tn = tn_from_t10(0.2)
    # t2 at t10 = 20 %: I_0.2(0.959, 5.780); check against its defining integral ratio
    from scipy.integrate import quad
    a, b = 0.959, 5.780
    integral = quad(lambda u: u ** (a - 1) * (1 - u) ** (b - 1), 0, 0.2)[0]
    total = quad(lambda u: u ** (a - 1) * (1 - u) ** (b - 1), 0, 1)[0]
    assert tn[2] == pytest.approx(integral / total, rel=1e-8)
    assert tn_from_t10(T10).shape == (T10.size, 7)


def test_tn_increases_with_t10_and_decreases_with_n():
    t10 = np.linspace(1e-3, 0.99, 500)
    tn = tn_from_t10(t10)
    # every tn rises with t10 (strictly, until the coarse ones saturate at 1 in double precision)
    rises = np.diff(tn, axis=0)
    assert np.all(rises >= 0) and np.all(rises[tn[:-1] < 1 - 1e-12] > 0)
    with_t10 = np.concatenate([tn[:, :4], t10[:, None], tn[:, 4:]], axis=1)   # n = 1.2 … 4, 10, 25 … 75
    falls = np.diff(with_t10, axis=1)                              # finer screens pass less
    assert np.all(falls <= 0) and np.all(falls[with_t10[:, 1:] < 1 - 1e-12] < 0)
    # Below t10 ≈ 1e-4 Table 2's curves cross (α4 = 1.105 > 1 so t4 ∝ t10^1.105 < t10): documented,
    # and the interpolant repairs it (see test_cdf_is_monotone_even_where_table2_curves_cross).
    assert tn_from_t10(1e-6)[3] < 1e-6


def test_eq17_passes_through_the_markers():
    x_markers = np.concatenate([1 / TABLE2_N, [0.1, 1.0]])
    for t10 in T10:
        b = progeny_cdf(x_markers, t10)
        np.testing.assert_allclose(b[:-2], betainc(TABLE2_ALPHA, TABLE2_BETA, t10), rtol=1e-12)
        assert b[-2] == pytest.approx(t10, rel=1e-12)
        assert b[-1] == 1.0


def test_cdf_is_monotone_bounded_and_tends_to_zero():
    x = np.logspace(-9, 0, 4001)
    for t10 in T10:
        b = progeny_cdf(x, t10)
        assert np.all(np.diff(b) >= 0) and b[-1] == 1.0 and 0 < b[0] < 1e-3
    # x ≥ 1 is all the mass; x = 0 none
    np.testing.assert_array_equal(progeny_cdf([0.0, 1.0, 3.0], 0.1), [0.0, 1.0, 1.0])
    # no breakage
    np.testing.assert_array_equal(progeny_cdf([1e-3, 0.5, 1.0], 0.0), [0.0, 0.0, 1.0])


def test_cdf_is_monotone_even_where_table2_curves_cross():
    x = np.logspace(-6, 0, 2001)
    for t10 in (1e-7, 1e-6, 1e-5):
        assert np.all(np.diff(progeny_cdf(x, t10)) >= 0)
        assert progeny_cdf(0.1, t10) == pytest.approx(t10, rel=1e-12)


def test_pchip_does_not_overshoot_between_markers():
    """Between two markers B stays between their values (a cubic spline need not)."""
    x_markers = np.sort(np.concatenate([1 / TABLE2_N, [0.1, 1.0]]))
    for t10 in T10:
        nodes = progeny_cdf(x_markers, t10)
        for lo, hi, b_lo, b_hi in zip(x_markers[:-1], x_markers[1:], nodes[:-1], nodes[1:]):
            b = progeny_cdf(np.geomspace(lo, hi, 50), t10)
            assert np.all(b >= b_lo * (1 - 1e-12)) and np.all(b <= b_hi * (1 + 1e-12))


def test_fine_end_is_a_power_law_with_the_last_interval_slope():
    t10 = 0.1
    slope = np.log(tn_from_t10(t10)[5] / tn_from_t10(t10)[6]) / np.log(75 / 50)
    x = np.array([1e-3, 1e-4])
    b = progeny_cdf(x, t10)
    assert np.log(b[0] / b[1]) / np.log(10) == pytest.approx(slope, rel=1e-12)


def test_broadcasting_array_t10():
    x = np.array([0.02, 0.1, 0.5])
    t10 = np.array([0.05, 0.2])
    table = progeny_cdf(x[None, :], t10[:, None])
    assert table.shape == (2, 3)
    np.testing.assert_allclose(table[1], progeny_cdf(x, 0.2), rtol=1e-15)
    np.testing.assert_allclose(progeny_cdf(x, np.array([0.05, 0.2, 0.05])),
                               [progeny_cdf(0.02, 0.05), progeny_cdf(0.1, 0.2), progeny_cdf(0.5, 0.05)])


def test_eq18_non_normalizable_fine_end():
    # Pedra Sul granulite, Table 3: D* = 0.17 mm, η = 0.64; parent 28.89 mm
    parent, d_star, eta, t10 = 28.89e-3, 0.17e-3, 0.64, 0.05
    x_star = d_star / parent
    kw = dict(parent_size=parent, D_star=d_star, eta=eta)
    x = np.array([x_star / 100, x_star / 10, x_star, 2 * x_star, 0.1, 0.5])
    b = progeny_cdf(x, t10, **kw)
    plain = progeny_cdf(x, t10)
    np.testing.assert_allclose(b[2:], plain[2:], rtol=1e-12)                  # unchanged above D*
    np.testing.assert_allclose(b[:2], plain[2] * (x[:2] / x_star) ** eta, rtol=1e-12)   # B(D*)(D/D*)^η
    # a parent finer than D*: the power law attaches at the parent size, B(1) = 1 still
    small = progeny_cdf([0.5, 1.0], t10, parent_size=0.1e-3, D_star=d_star, eta=eta)
    np.testing.assert_allclose(small, [0.5 ** eta, 1.0])
    with pytest.raises(ValueError, match="D_star"):
        progeny_cdf(0.1, t10, D_star=d_star)


@pytest.mark.parametrize("non_normalizable", [False, True])
def test_quantile_inverts_the_cdf(non_normalizable):
    kw = dict(parent_size=28.89e-3, D_star=0.17e-3, eta=0.64) if non_normalizable else {}
    # up to x = 0.9: closer to 1, B is within ~1e-9 of 1 for large t10 and x is ill-conditioned
    x = np.logspace(-6, np.log10(0.9), 61)
    for t10 in (0.01, 0.1, 0.5):
        b = progeny_cdf(x, t10, **kw)
        np.testing.assert_allclose(progeny_size_quantile(b, t10, **kw), x, rtol=1e-12)
    rng = np.random.default_rng(3)
    t10 = rng.uniform(0.005, 0.6, 2000)
    u = rng.random(2000)
    x = progeny_size_quantile(u, t10, **kw)
    np.testing.assert_allclose(progeny_cdf(x, t10, **kw), u, rtol=1e-11, atol=1e-15)
    assert progeny_size_quantile(0.5, 0.0) == 1.0 and progeny_size_quantile(0.0, 0.2) == 0.0


def test_sampling_by_quantile_reproduces_the_mass_distribution():
    rng = np.random.default_rng(5)
    t10 = 0.15
    x = progeny_size_quantile(rng.random(20000), t10)
    # the sampled mass fractions below the markers match B within binomial error (4 SE)
    for marker in (0.5, 0.25, 0.1, 1 / 25):
        expected = float(progeny_cdf(marker, t10))
        se = np.sqrt(expected * (1 - expected) / x.size)
        assert abs(np.mean(x < marker) - expected) < 4 * se


def test_bad_input():
    with pytest.raises(ValueError, match="t10"):
        progeny_cdf(0.5, 15.0)          # a percentage by mistake
    with pytest.raises(ValueError, match="x"):
        progeny_cdf(-0.1, 0.1)
    with pytest.raises(ValueError, match="n"):
        tn_from_t10(0.1, n=[2, 10], alpha=[1, 1], beta=[1, 1])
