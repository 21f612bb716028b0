"""Fineness of body-breakage progeny: t10 (Tavares 2022, Eqs. 20-22).

t10 is the proportion of the progeny mass finer than a tenth of the parent
size.  breakdem keeps t10 and A as fractions (the paper prints them in %).
"""

from __future__ import annotations

import numpy as np

from breakdem.model._checks import as_array, non_negative, positive
from breakdem.model.fracture_energy import fracture_energy_cdf, fracture_energy_inverse_cdf

DEFAULT_K = 0.95  # Tavares 2022, Sec. 4.1 (mean vs median correction, low energies)


def _A(A):
    a = positive(A, "A")
    if (a > 1).any():
        raise ValueError(f"A must be a fraction in (0, 1] (Table 4's % / 100), got {A!r}")
    return a


def median_fracture_energy_of_broken(absorbed_specific_energy, E50, sigma, Emax_over_E50=np.inf):
    """E50b, the median fracture energy of the particles that broke [J/kg] (Eq. 20).

    The particles broken by an absorbed energy eEk are those with E ≤ eEk, a
    proportion P(eEk) (Eqs. 7-8); their median is the energy where the CDF
    reaches P(eEk)/2.  Where P(eEk) underflows to 0 the limit eEk is
    returned (in the far lower tail the broken ones have E just below eEk).
    """
    ek = non_negative(absorbed_specific_energy, "absorbed_specific_energy")
    p = fracture_energy_cdf(ek, E50, sigma, Emax_over_E50)
    e50b = fracture_energy_inverse_cdf(0.5 * p, E50, sigma, Emax_over_E50)
    return np.where(p > 0.0, e50b, ek)


def t10_continuum(absorbed_specific_energy, E50b, A, b_prime):
    """t10 of a size class broken at eEk, ``t10 = A [1 − exp(−b' eEk / E50b)]`` (fraction).

    Tavares 2022, Eq. 20 (the continuum / population balance form).
    ``absorbed_specific_energy`` eEk [J/kg]; ``E50b`` [J/kg] from
    :func:`median_fracture_energy_of_broken`; ``A`` as a fraction (Table 4
    / 100); ``b_prime`` b' (Table 4).
    """
    ek = non_negative(absorbed_specific_energy, "absorbed_specific_energy")
    e50b = positive(E50b, "E50b")
    return _A(A) * -np.expm1(-positive(b_prime, "b_prime") * ek / e50b)


def t10_particle(absorbed_specific_energy, fracture_energy, A, b_prime, k=DEFAULT_K):
    """t10 of one particle broken at eEk, ``t10 = A [1 − exp(−b' k eEk / E)]`` (fraction).

    Tavares 2022, Eq. 21 (per particle, as in DEM): ``fracture_energy`` E is
    the particle's own [J/kg]; ``k`` ≈ 0.95 corrects for mean vs median.
    """
    ek = non_negative(absorbed_specific_energy, "absorbed_specific_energy")
    e = positive(fracture_energy, "fracture_energy")
    return _A(A) * -np.expm1(-positive(b_prime, "b_prime") * positive(k, "k") * ek / e)


def t10_primary(A, b_prime, k=DEFAULT_K):
    """t10 of primary breakage (eEk → E in Eq. 21), ``t10 ≈ A [1 − exp(−b' k)]`` (fraction).

    Tavares 2022, Eq. 22: 0.5 % to, exceptionally, above 5 % for Table 4.
    """
    return _A(A) * -np.expm1(-positive(b_prime, "b_prime") * positive(k, "k"))
