"""Eqs. 7-10: fracture energy distribution, sampling, energy share and size effect."""

import numpy as np
import pytest
from scipy import stats

from breakdem.model import (energy_share, fracture_energy_cdf, fracture_energy_inverse_cdf,
                            median_fracture_energy, sample_fracture_energy, stiffness_ratio,
                            surface_stiffness)

E50, SIGMA = 80.0, 0.85


def test_eq7_reduces_to_the_lognormal_as_emax_goes_to_infinity():
    energy = np.logspace(-1, 3.5, 200)
    lognormal = stats.lognorm(s=SIGMA, scale=E50).cdf(energy)
    np.testing.assert_allclose(fracture_energy_cdf(energy, E50, SIGMA, np.inf), lognormal, rtol=0, atol=1e-14)
    # Emax/E50 = 1e8: E* = E / (1 - E/Emax) differs from E by at most E/Emax ~ 4e-5 here (E ≤ 3200 J/kg),
    # which moves P by at most density·ΔE/E ≲ 0.47·4e-5 / σ ≈ 2e-5.
    np.testing.assert_allclose(fracture_energy_cdf(energy, E50, SIGMA, 1e8), lognormal, rtol=0, atol=3e-5)
    # and the difference shrinks with the ratio (a limit, not a coincidence)
    gaps = [np.abs(fracture_energy_cdf(energy, E50, SIGMA, r) - lognormal).max() for r in (1e2, 1e4, 1e6)]
    assert gaps[0] > gaps[1] > gaps[2] > 0


def test_probability_is_one_at_and_above_emax():
    ratio = 3.0
    e_max = ratio * E50
    p = fracture_energy_cdf([e_max, e_max * 1.0001, 10 * e_max, np.inf], E50, SIGMA, ratio)
    np.testing.assert_array_equal(p, 1.0)
    # and just below Emax, E* → ∞ so P → 1 continuously
    assert fracture_energy_cdf(e_max * (1 - 1e-9), E50, SIGMA, ratio) > 1 - 1e-12
    assert fracture_energy_cdf(0.0, E50, SIGMA, ratio) == 0.0


def test_truncated_median_is_as_stated_in_model_md():
    # With finite Emax, E50 is a parameter: the median of E is E50·Emax/(Emax + E50) (docs/model.md, Eq. 8).
    ratio = 4.0
    median = E50 * ratio * E50 / (ratio * E50 + E50)
    assert fracture_energy_cdf(median, E50, SIGMA, ratio) == pytest.approx(0.5, abs=1e-14)


@pytest.mark.parametrize("ratio", [np.inf, 2.5, 10.0])
def test_cdf_and_inverse_cdf_round_trip(ratio):
    p = np.concatenate([np.logspace(-12, -1, 30), np.linspace(0.1, 0.9, 30), 1 - np.logspace(-1, -10, 30)])
    energy = fracture_energy_inverse_cdf(p, E50, SIGMA, ratio)
    # ndtr/ndtri are accurate to a few ulps in P; near P = 1 the absolute error of 1 - P sets the limit
    np.testing.assert_allclose(fracture_energy_cdf(energy, E50, SIGMA, ratio), p, rtol=1e-10, atol=1e-15)
    # energies where 1 - P is not lost to round-off (near Emax, P → 1 and the inverse is ill-conditioned)
    e = np.logspace(0, np.log10(min(200.0, 0.9 * ratio * E50)), 50)
    np.testing.assert_allclose(fracture_energy_inverse_cdf(fracture_energy_cdf(e, E50, SIGMA, ratio), E50,
                                                           SIGMA, ratio), e, rtol=1e-9)
    assert fracture_energy_inverse_cdf(0.0, E50, SIGMA, ratio) == 0.0
    assert fracture_energy_inverse_cdf(1.0, E50, SIGMA, ratio) == ratio * E50


@pytest.mark.parametrize("ratio", [np.inf, 3.0])
def test_sampled_energies_pass_a_ks_test_that_rejects_a_wrong_sigma(ratio):
    rng = np.random.default_rng(20220062)
    sample = sample_fracture_energy(rng, E50, SIGMA, ratio, size=4000)
    cdf = lambda e: fracture_energy_cdf(e, E50, SIGMA, ratio)
    # With the right distribution the p-value is uniform; the seed is fixed, so this is deterministic,
    # and p > 0.01 would fail for 1 seed in 100 of a correct sampler.
    assert stats.kstest(sample, cdf).pvalue > 0.01
    wrong = lambda e: fracture_energy_cdf(e, E50, 1.25 * SIGMA, ratio)
    # 25 % error in σ: KS distance ≈ 0.04-0.05, √4000·0.045 ≈ 2.8 → p well below 1e-4
    assert stats.kstest(sample, wrong).pvalue < 1e-4
    if np.isfinite(ratio):
        assert sample.max() < ratio * E50


def test_sampling_is_deterministic_and_broadcasts_per_particle_E50():
    e50 = np.array([10.0, 100.0, 1000.0])
    a = sample_fracture_energy(np.random.default_rng(7), e50, SIGMA)
    b = sample_fracture_energy(np.random.default_rng(7), e50, SIGMA)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (3,) and np.all(a > 0) and np.all(np.isfinite(a))
    # per-particle E50: the same uniform numbers scale with E50 for the lognormal
    u = np.random.default_rng(7).random(3)
    np.testing.assert_allclose(a, fracture_energy_inverse_cdf(u, e50, SIGMA), rtol=1e-15)
    with pytest.raises(TypeError, match="Generator"):
        sample_fracture_energy(np.random.RandomState(1), E50, SIGMA)


def test_eq9_energy_share_and_surface_stiffness():
    # Tavares 2022 Sec. 2.2: steel, Y = 209 GPa, ν = 0.3 → ks = 230 GPa
    assert surface_stiffness(209e9, 0.3) == pytest.approx(229.67e9, rel=1e-4)
    # PEEK: 4.0 GPa, 0.4 → 4.8 GPa (Sec. 2.2)
    assert surface_stiffness(4.0e9, 0.4) == pytest.approx(4.76e9, rel=1e-3)
    assert energy_share(0.0) == 1.0
    assert energy_share(stiffness_ratio(50e9, 0.25, 50e9, 0.25)) == 0.5      # two particles of one material
    assert stiffness_ratio(50e9, 0.25, np.inf, 0.3) == 0.0                     # rigid surface
    # limestone (kp = 6.4 GPa) on PEEK (4.8 GPa): e = 1/(1 + 6.4/4.8) = 0.43 (Sec. 2.2 numbers)
    assert energy_share(6.4 / 4.8) == pytest.approx(3 / 7, rel=1e-12)
    with pytest.raises(ValueError, match="stiffness_ratio"):
        energy_share(-1.0)


def test_eq10_size_effect():
    # Pedra Sul granulite (Table 1): E∞ = 123 J/kg, d0 = 0.91 mm, φ = 1.68
    e_inf, d0, phi = 123.0, 0.91e-3, 1.68
    d = np.array([0.5e-3, d0, 28.89e-3, 1.0])
    e50 = median_fracture_energy(d, e_inf, d0, phi, stiffness_ratio=0.0)
    assert e50[1] == pytest.approx(2 * e_inf)                       # d = d0 doubles E∞
    assert e50[-1] == pytest.approx(e_inf, rel=1e-4)                # coarse plateau
    assert np.all(np.diff(e50) < 0)                                  # finer is stronger
    assert e50[2] == pytest.approx(e_inf * (1 + (0.91 / 28.89) ** 1.68), rel=1e-12)
    np.testing.assert_allclose(median_fracture_energy(d, e_inf, d0, phi, stiffness_ratio=0.5), e50 / 1.5)
    with pytest.raises(TypeError):
        median_fracture_energy(d, e_inf, d0, phi)    # the stiffness ratio must be explicit


def test_stiffness_ratio_cancels_between_eq9_and_eq10():
    d, ek = 10e-3, 60.0
    for ratio in (0.0, 0.3, 1.0):
        e50 = median_fracture_energy(d, 48.7, 2.78e-3, 1.82, stiffness_ratio=ratio)
        p = fracture_energy_cdf(energy_share(ratio) * ek, e50, 0.8, 4.0)
        assert p == pytest.approx(fracture_energy_cdf(ek, median_fracture_energy(
            d, 48.7, 2.78e-3, 1.82, stiffness_ratio=0.0), 0.8, 4.0), rel=1e-12)


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="sigma"):
        fracture_energy_cdf(1.0, E50, -1.0)
    with pytest.raises(ValueError, match="E50"):
        fracture_energy_cdf(1.0, 0.0, SIGMA)
    with pytest.raises(ValueError, match="probability"):
        fracture_energy_inverse_cdf(1.5, E50, SIGMA)
    with pytest.raises(ValueError, match="Emax_over_E50"):
        fracture_energy_cdf(1.0, E50, SIGMA, 0.0)
