"""Fracture energy of particles: its distribution and size effect (Tavares 2022, Eqs. 7-10).

A particle's mass-specific fracture energy E [J/kg] is the largest specific
stressing energy it can absorb in one event without body breakage.  Over a
population of one size class it follows the upper-truncated lognormal
distribution of Eqs. 7-8; its median parameter E50 depends on size by Eq. 10;
the share of a stressing event's energy a particle absorbs is Eq. 9.

Functions broadcast over numpy arrays.  The inverse CDF is the formula the
Taichi kernels mirror to sample a fracture energy for each new particle.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr, ndtri

from breakdem.model._checks import as_array, non_negative, positive

STEEL_YOUNG_MODULUS = 209e9   # Pa, Tavares 2022 Sec. 2.2
STEEL_POISSON_RATIO = 0.3     # Tavares 2022 Sec. 2.2


def surface_stiffness(young_modulus, poisson_ratio):
    """Hertzian stiffness of a surface, ``ks = Y / (1 − ν²)`` [Pa] (Tavares 2022, Sec. 2.2).

    Steel (209 GPa, 0.3) gives 230 GPa.  ``young_modulus = inf`` (a rigid
    surface) gives ``inf``.
    """
    y = positive(young_modulus, "young_modulus", allow_inf=True)
    nu = as_array(poisson_ratio, "poisson_ratio")
    if ((nu <= -1.0) | (nu >= 1.0)).any():
        raise ValueError(f"poisson_ratio must lie in (-1, 1), got {poisson_ratio!r}")
    return y / (1.0 - nu * nu)


def stiffness_ratio(particle_young_modulus, particle_poisson_ratio,
                    surface_young_modulus=STEEL_YOUNG_MODULUS,
                    surface_poisson_ratio=STEEL_POISSON_RATIO):
    """``kp / ks``, the particle's stiffness over that of the surface it is stressed by.

    Each stiffness is ``Y / (1 − ν²)`` (Tavares 2022, Sec. 2.2); the surface
    defaults to steel.  A rigid surface (``inf``) gives 0.  Two particles of
    one material give 1 (so Eq. 9 gives e = ½).
    """
    return (surface_stiffness(particle_young_modulus, particle_poisson_ratio)
            / surface_stiffness(surface_young_modulus, surface_poisson_ratio))


def energy_share(stiffness_ratio):
    """Share of the stressing energy that deforms the particle, ``e = 1 / (1 + kp/ks)``.

    Tavares 2022, Eq. 9.  ``stiffness_ratio`` kp/ks ≥ 0 (0: a rigid
    surface, e = 1; 1: two particles of one material, e = ½).
    """
    ratio = non_negative(stiffness_ratio, "stiffness_ratio")
    return 1.0 / (1.0 + ratio)


def median_fracture_energy(size, E_inf, d0, phi, *, stiffness_ratio):
    """Median fracture energy of a size class, ``E50 = E∞ / (1 + kp/ks) · [1 + (d0/d)^φ]`` [J/kg].

    Tavares 2022, Eq. 10.  ``size`` d: representative size of the class, the
    geometric mean of its sieve limits [m]; ``E_inf`` E∞ [J/kg], ``d0`` [m]
    and ``phi`` φ: the fitted parameters (Table 1; d0 there in mm).
    ``stiffness_ratio``: kp/ks of the particle against the surface of the
    device the parameters were measured with (0 for a rigid one).  It is
    explicit so that a DEM caller sets it consistently with the energy share
    of Eq. 9 (:func:`energy_share`): when a particle is stressed by the same
    surface as in the test, the factor 1/(1 + kp/ks) of both equations cancels
    in ``eEk / E50``.
    """
    d = positive(size, "size")
    e_inf = positive(E_inf, "E_inf")
    d_0 = positive(d0, "d0")
    exponent = positive(phi, "phi")
    return e_inf * energy_share(stiffness_ratio) * (1.0 + (d_0 / d) ** exponent)


def _upper_truncation(E50, Emax_over_E50):
    ratio = positive(Emax_over_E50, "Emax_over_E50", allow_inf=True)
    return ratio * E50


def fracture_energy_cdf(energy, E50, sigma, Emax_over_E50=np.inf):
    """Cumulative distribution of fracture energy, the breakage probability P(E).

    Tavares 2022, Eqs. 7-8, the upper-truncated lognormal::

        P(E) = ½ [1 + erf((ln E* − ln E50) / √(2σ²))],   E* = Emax E / (Emax − E),

    with P = 1 for E ≥ Emax and P = 0 for E ≤ 0.  ``energy`` E [J/kg],
    ``E50`` [J/kg] (with a finite Emax a parameter, not the median of E:
    the median is E50·Emax/(Emax + E50)), ``sigma`` σ the standard deviation
    of ln E*, ``Emax_over_E50`` the upper truncation ratio (``inf``: the
    plain lognormal, E* = E).  Broadcasts over its arguments.
    """
    e = as_array(energy, "energy")
    e50 = positive(E50, "E50")
    s = positive(sigma, "sigma")
    e_max = _upper_truncation(e50, Emax_over_E50)
    below_max = e < e_max
    positive_energy = e > 0.0
    inside = below_max & positive_energy
    # E* = Emax E / (Emax − E) = E / (1 − E/Emax); evaluated only where 0 < E < Emax.
    e_safe = np.where(inside, e, 1.0)
    e_star = e_safe / (1.0 - e_safe / e_max)
    p = ndtr((np.log(e_star) - np.log(e50)) / s)   # ndtr(z) = ½[1 + erf(z/√2)]
    return np.where(inside, p, np.where(below_max, 0.0, 1.0))


def fracture_energy_inverse_cdf(probability, E50, sigma, Emax_over_E50=np.inf):
    """Fracture energy E [J/kg] at which the CDF of Eqs. 7-8 reaches ``probability``.

    Inverting Eq. 7 gives ``E* = E50 exp(σ √2 erfinv(2P − 1))`` and inverting
    Eq. 8, ``E* (Emax − E) = Emax E``, gives ``E = Emax E* / (Emax + E*)``
    (``E = E*`` for Emax = ∞).  √2 erfinv(2P − 1) is evaluated as the standard
    normal quantile ``scipy.special.ndtri(P)``, which keeps its accuracy in the
    tails.  P = 0 gives 0; P = 1 gives Emax (``inf`` for the lognormal).
    """
    p = as_array(probability, "probability")
    if ((p < 0.0) | (p > 1.0)).any():
        raise ValueError(f"probability must lie in [0, 1], got {probability!r}")
    e50 = positive(E50, "E50")
    s = positive(sigma, "sigma")
    e_max = _upper_truncation(e50, Emax_over_E50)
    with np.errstate(over="ignore"):
        e_star = e50 * np.exp(s * ndtri(p))
    # Emax E*/(Emax + E*) written as E*/(1 + E*/Emax): finite for Emax = inf and E* = inf.
    with np.errstate(invalid="ignore"):
        energy = e_star / (1.0 + e_star / e_max)
    return np.where(np.isinf(e_star), e_max, energy)


def sample_fracture_energy(rng: np.random.Generator, E50, sigma, Emax_over_E50=np.inf, size=None):
    """Random fracture energies [J/kg] from Eqs. 7-8, by inverse-CDF sampling.

    ``rng``: a ``numpy.random.Generator`` (the one seed of a run drives it);
    ``E50`` may be an array (one value per particle, from Eq. 10 for each
    particle's size); ``size`` the output shape (default: the broadcast shape
    of the parameters).  Uniform numbers are drawn in [tiny, 1), so no
    sample is 0 (and none is infinite for the lognormal).
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator (numpy.random.default_rng(seed))")
    e50 = positive(E50, "E50")
    if size is None:
        size = np.broadcast_shapes(e50.shape, np.shape(sigma), np.shape(Emax_over_E50))
    u = np.maximum(rng.random(size), np.finfo(float).tiny)
    return fracture_energy_inverse_cdf(u, e50, sigma, Emax_over_E50)
