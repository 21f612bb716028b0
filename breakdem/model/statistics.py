"""Statistics of breakage tests (Tavares 2022, Eqs. 3, 4 and 6)."""

from __future__ import annotations

import numpy as np
from scipy.special import ndtri

from breakdem.model._checks import as_array


def proportion_broken(number_broken, number_tested):
    """Proportion broken ``P(Ek) = Nb / N`` (Tavares 2022, Eq. 3).

    A particle counts as broken when it lost at least 10 % of its mass.
    """
    nb = as_array(number_broken, "number_broken")
    n = as_array(number_tested, "number_tested")
    if (n <= 0).any() or (nb < 0).any() or (nb > n).any():
        raise ValueError("need 0 ≤ number_broken ≤ number_tested and number_tested > 0")
    return nb / n


def binomial_confidence_interval(number_broken, number_tested, significance=0.05):
    """Confidence interval of the proportion broken, ``p ± z(α/2) √(p (1 − p) / N)``.

    Tavares 2022, Eq. 4 (normal approximation of the binomial distribution).
    ``significance`` α (0.05 gives the 95 % interval).  Returns
    ``(lower, upper)``, not clipped to [0, 1] (the equation as printed).
    """
    alpha = float(significance)
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"significance must lie in (0, 1), got {significance!r}")
    p = proportion_broken(number_broken, number_tested)
    n = as_array(number_tested, "number_tested")
    half_width = ndtri(1.0 - alpha / 2.0) * np.sqrt(p * (1.0 - p) / n)
    return p - half_width, p + half_width


def plotting_positions(fracture_energies):
    """Order-statistics estimate of the fracture energy distribution (Tavares 2022, Eq. 6).

    Returns ``(sorted energies, P)`` with ``P(Eᵢ) = (i − 0.5) / N`` for the
    i-th smallest of the N measured energies.
    """
    energies = np.sort(as_array(fracture_energies, "fracture_energies").ravel())
    n = energies.size
    if n == 0:
        raise ValueError("fracture_energies must not be empty")
    return energies, (np.arange(1, n + 1) - 0.5) / n
