"""Eqs. 15 and 19: surface mass loss and the size distribution of its products."""

import numpy as np
import pytest

from breakdem.model import surface_mass_loss, surface_products_cdf


def test_eq15_reading_of_model_md_on_the_fig17_numbers():
    # κ = 4e-4 kg/(mm·J), d = 28.9 mm, eEk = 9 J/kg → ξ = κ d eEk = 0.104 % (not the literal 10.4 %)
    xi = surface_mass_loss(28.9e-3, 9.0, 4e-4)
    assert xi == pytest.approx(4e-4 * 28.9 * 9.0 / 100, rel=1e-12)
    assert 100 * xi == pytest.approx(0.104, abs=1e-3)


def test_eq15_is_linear_in_size_and_energy_and_capped():
    kappa = 4e-4
    assert surface_mass_loss(20e-3, 40.0, kappa) == pytest.approx(2 * surface_mass_loss(10e-3, 40.0, kappa))
    assert surface_mass_loss(10e-3, 80.0, kappa) == pytest.approx(2 * surface_mass_loss(10e-3, 40.0, kappa))
    # 100 % at κ d eEk = 100: a particle cannot lose more than its mass
    assert surface_mass_loss(28.9e-3, 1e5, kappa) == 1.0
    assert surface_mass_loss(28.9e-3, 100.0, 0.0) == 0.0


def test_eq19_gaudin_schuhmann():
    dA, lam = 0.3e-3, 0.8
    d = np.array([0.0, 0.03e-3, 0.15e-3, 0.3e-3, 1e-3])
    np.testing.assert_allclose(surface_products_cdf(d, dA, lam),
                               [0.0, 0.1 ** lam, 0.5 ** lam, 1.0, 1.0], rtol=1e-14)
    with pytest.raises(ValueError, match="dA"):
        surface_products_cdf(d, 0.0, lam)
