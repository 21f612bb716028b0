"""Eqs. 1-6: test energies and statistics of breakage tests."""

import numpy as np
import pytest

from breakdem.model import (binomial_confidence_interval, drop_weight_specific_energy,
                            fracture_energy_from_force_deformation, impact_specific_energy,
                            plotting_positions, proportion_broken)


def test_eq1_and_eq2():
    assert impact_specific_energy(10.0) == 50.0                       # v²/2
    # 10 kg dropped 0.5 m on a 0.1 kg particle: 10·9.80665·0.5/0.1 J/kg
    assert drop_weight_specific_energy(10.0, 0.5, 0.1) == pytest.approx(490.3325)
    # Eq. 1 and Eq. 2 agree for a free fall of the particle itself from h: v² = 2 g h
    h = 0.37
    assert impact_specific_energy(np.sqrt(2 * 9.80665 * h)) == pytest.approx(
        drop_weight_specific_energy(1.0, h, 1.0), rel=1e-14)


def test_eq5_fracture_energy_of_a_linear_spring():
    # F = k Δ up to Δc: E = k Δc² / (2 mp); the trapezoid rule is exact for a linear F
    k, dc, mp = 2e6, 1e-4, 0.01
    delta = np.linspace(0, dc, 11)
    assert fracture_energy_from_force_deformation(k * delta, delta, mp) == pytest.approx(k * dc**2 / 2 / mp,
                                                                                      rel=1e-12)


def test_eq3_eq4_binomial_interval():
    p = proportion_broken(30, 100)
    lo, hi = binomial_confidence_interval(30, 100, 0.05)
    half = 1.959963984540054 * np.sqrt(0.3 * 0.7 / 100)
    assert p == 0.3 and lo == pytest.approx(0.3 - half, rel=1e-12) and hi == pytest.approx(0.3 + half, rel=1e-12)
    # narrower with more particles, ∝ 1/√N
    lo4, hi4 = binomial_confidence_interval(120, 400)
    assert (hi4 - lo4) == pytest.approx((hi - lo) / 2, rel=1e-12)
    with pytest.raises(ValueError):
        proportion_broken(5, 3)


def test_eq6_plotting_positions():
    energies, p = plotting_positions([3.0, 1.0, 2.0, 4.0])
    np.testing.assert_array_equal(energies, [1, 2, 3, 4])
    np.testing.assert_allclose(p, [0.125, 0.375, 0.625, 0.875])
