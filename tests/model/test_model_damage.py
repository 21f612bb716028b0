"""Eqs. 11-14: damage for one event, its solvers, and repeated impacts."""

import numpy as np
import pytest

from breakdem.model import (DAMAGE_MAX_ITERATIONS, damage, damage_after_impact, damage_fixed_point,
                            fracture_energy_before_impact, fracture_energy_cdf,
                            proportion_broken_repeated_impacts, stress_particles,
                            surviving_fracture_energy_cdf, weakened_fracture_energy)

GAMMAS = (1.5, 3.5, 8.1)   # the paper's range (Sec. 2.4): 1.5 … 8.1, typically 3-4


def eq12_residual(d, r, gamma):
    """D − [2γ/(2γ − 5D + 5) · r]^(2γ/5), Eq. 12 as printed."""
    return d - (2 * gamma / (2 * gamma - 5 * d + 5) * r) ** (2 * gamma / 5)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_newton_agrees_with_the_fixed_point_reference(gamma):
    rng = np.random.default_rng(12)
    r = np.concatenate([rng.random(300), 1 - np.logspace(-1, -6, 20), np.logspace(-9, -1, 20)])
    newton = damage(r, gamma)
    reference = damage_fixed_point(r, gamma)
    # both stop at a relative accuracy of ~1e-13 in D; the fixed point's error bound is step·g'/(1 − g')
    np.testing.assert_allclose(newton, reference, rtol=1e-11, atol=0)
    # and both satisfy Eq. 12 as printed (residual relative to D; D ≤ 1 so also absolute)
    np.testing.assert_allclose(eq12_residual(newton, r, gamma) / newton, 0.0, atol=1e-12)


def test_fixed_point_is_slow_near_one_and_newton_is_not():
    # The motivation: thousands of fixed-point iterations at eEk/E = 1 − 1e-6.
    r, gamma = 1 - 1e-6, 3.5
    p = 2 * gamma / 5
    d, iterations = 0.0, 0
    while abs(eq12_residual(d, r, gamma)) > 1e-12 and iterations < 10**6:
        d = (p * r / (p + 1 - d)) ** p
        iterations += 1
    assert iterations > 1000
    # Newton reaches the same root within the fixed cap a kernel will use; fewer steps leave a gap
    assert damage(r, gamma) == pytest.approx(d, rel=1e-9)
    assert abs(damage(r, gamma, max_iterations=5) - damage(r, gamma)) > 1e-4


@pytest.mark.parametrize("gamma", GAMMAS)
def test_newton_converges_within_its_iteration_cap_up_to_one_minus_1e12(gamma):
    r = 1 - np.logspace(-3, -12, 10)
    capped = damage(r, gamma)                              # DAMAGE_MAX_ITERATIONS
    assert DAMAGE_MAX_ITERATIONS <= 60
    np.testing.assert_array_equal(capped, damage(r, gamma, max_iterations=500))
    # near-double root: D ≈ 1 − p √(2(1 − r)/(p + 1)) (module docstring asymptotics), to first order
    p = 2 * gamma / 5
    gap = p * np.sqrt(2 * (1 - r) / (p + 1))
    np.testing.assert_allclose(1 - capped[-4:], gap[-4:], rtol=1e-3)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_damage_limits(gamma):
    # D → 0 as eEk → 0, with the leading-order form D ≈ (p r/(p + 1))^p
    p = 2 * gamma / 5
    r = np.logspace(-12, -6, 7)
    d = damage(r, gamma)
    # D = (p r/(p + 1 − D))^p = (p r/(p + 1))^p (1 + p D/(p + 1) + …): relative gap below D
    # (plus 1e-13 for the round-off of the powers and of the solver tolerance)
    assert np.all(np.abs(d / (p * r / (p + 1)) ** p - 1) <= d + 1e-13)
    assert damage(0.0, gamma) == 0.0
    # where D underflows (D ≤ e·(p r/(p + 1))^p < 1e-307) the answer is 0, without log(0) or NaN
    with np.errstate(divide="raise", invalid="raise"):
        tiny = damage(np.array([1e-300, 5e-324]), gamma)
    assert np.all(tiny < 1e-150) and np.all(tiny >= 0)
    # D → 1 as eEk/E → 1, monotone on the way
    r = np.linspace(0, 1 - 1e-12, 2001)
    d = damage(r, gamma)
    assert np.all(np.diff(d) > 0)
    assert d[-1] > 1 - 1e-5
    assert damage(1.0, gamma) == 1.0 and damage(5.0, gamma) == 1.0


def test_more_gamma_means_less_damage():
    r = np.array([0.2, 0.5, 0.9])
    assert np.all(damage(r, 1.5) > damage(r, 3.5)) and np.all(damage(r, 3.5) > damage(r, 8.1))


def test_stress_particles_breaks_or_weakens():
    e = np.array([10.0, 10.0, 10.0, 10.0])
    ek = np.array([0.0, 5.0, 10.0, 20.0])
    broken, e_new = stress_particles(e, ek, 3.0)
    np.testing.assert_array_equal(broken, [False, False, True, True])
    assert e_new[0] == 10.0 and e_new[2] == 0.0 and e_new[3] == 0.0
    assert e_new[1] == pytest.approx(weakened_fracture_energy(10.0, damage(0.5, 3.0)))
    assert 0 < e_new[1] < 10.0


@pytest.mark.parametrize("gamma", GAMMAS)
def test_eq14_inverts_the_weakening_of_eqs_11_12(gamma):
    e = np.logspace(0.1, 3, 40)     # fracture energies above eEk = 1
    ek = 1.0
    e_after = e * (1 - damage(ek / e, gamma))
    np.testing.assert_allclose(fracture_energy_before_impact(e_after, ek, gamma), e, rtol=1e-11)
    d14 = damage_after_impact(ek / e_after, gamma)
    np.testing.assert_allclose(d14, damage(ek / e, gamma), rtol=1e-10)
    # Eq. 14 as printed
    p = 2 * gamma / 5
    rhs = (2 * gamma * (1 - d14) / (2 * gamma - 5 * d14 + 5) * ek / e_after) ** p
    np.testing.assert_allclose(d14, rhs, rtol=1e-10)


def lognormal(e50=100.0, sigma=0.8):
    return lambda energy: fracture_energy_cdf(energy, e50, sigma)


def test_eq13_closed_form_is_the_repeated_eq13_map():
    """The telescoped form of Eq. 13 equals Eq. 13 applied literally, impact after impact."""
    cdf, ek, gamma = lognormal(), 50.0, 3.0
    x = np.logspace(0, 3, 25)

    def literal(energy, k):
        if k == 0:
            return cdf(energy)
        before = fracture_energy_before_impact(energy, ek, gamma)      # E'/(1 − D), D from Eq. 14
        return (literal(before, k - 1) - literal(ek, k - 1)) / (1 - literal(ek, k - 1))

    for k in (1, 2, 3):
        np.testing.assert_allclose(surviving_fracture_energy_cdf(x, k, ek, cdf, gamma), literal(x, k),
                                   rtol=1e-10, atol=1e-13)
    # survivors' CDF starts at 0: nothing survives with zero fracture energy
    assert surviving_fracture_energy_cdf(0.0, 2, ek, cdf, gamma) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_eqs_13_14_match_a_monte_carlo_of_eqs_11_12(gamma):
    e50, sigma, ek, impacts, n = 100.0, 0.8, 50.0, 8, 40000
    rng = np.random.default_rng(int(gamma * 10))
    energy = e50 * np.exp(sigma * rng.standard_normal(n))
    alive = np.ones(n, bool)
    broken_fraction = []
    for _ in range(impacts):
        broken, new_energy = stress_particles(energy[alive], ek, gamma)
        idx = np.flatnonzero(alive)
        energy[idx] = new_energy
        alive[idx[broken]] = False
        broken_fraction.append(1 - alive.mean())
    broken_fraction = np.array(broken_fraction)
    continuum = proportion_broken_repeated_impacts(impacts, ek, lognormal(e50, sigma), gamma)
    standard_error = np.sqrt(continuum * (1 - continuum) / n)
    # 4 standard errors: a correct model fails this with probability ~6e-5 per point (fixed seed)
    assert np.all(np.abs(broken_fraction - continuum) < 4 * standard_error), (broken_fraction, continuum)
    # the check has teeth: damage raises the proportion broken well beyond the first impact's
    assert continuum[-1] - continuum[0] > 10 * standard_error[-1]
    assert np.all(np.diff(continuum) > 0)
    assert continuum[0] == pytest.approx(float(lognormal(e50, sigma)(ek)), rel=1e-12)


def test_bad_input():
    with pytest.raises(ValueError, match="energy_ratio"):
        damage(-0.1, 3.0)
    with pytest.raises(ValueError, match="gamma"):
        damage(0.5, 0.0)
    with pytest.raises(ValueError, match="impacts"):
        proportion_broken_repeated_impacts(0, 1.0, lognormal(), 3.0)
