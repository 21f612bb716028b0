"""Eqs. 20-22: t10 in continuum and per-particle form, and primary breakage."""

import numpy as np
import pytest

from breakdem import data
from breakdem.model import (fracture_energy_cdf, median_fracture_energy_of_broken, t10_continuum,
                            t10_particle, t10_primary)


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
