"""Fineness of body-breakage progeny: t10 (Tavares 2022, Eqs. 20-22).

t10 is the proportion of the progeny mass finer than a tenth of the parent
size.  breakdem keeps t10 and A as fractions (the paper prints them in %).

The per-particle form (Eq. 21) carries a factor k "introduced because the
mean and the median values of the distribution do not coincide".  The paper
gives k ≈ 0.95 near primary breakage; the k that makes the two forms agree,
the mean of Eq. 21 over the particles that one event of eEk breaks equal to
Eq. 20's t10, depends on eEk/E50 (and on σ, Emax/E50 and b', not on A):
:func:`consistent_k`.  :func:`k_table` tabulates it against ln(eEk/E50) for
the DEM, which reads k there for every particle it breaks.
"""

from __future__ import annotations

import functools

import numpy as np

from breakdem.model._checks import as_array, non_negative, positive
from breakdem.model.fracture_energy import fracture_energy_cdf, fracture_energy_inverse_cdf

DEFAULT_K = 0.95  # Tavares 2022, Sec. 4.1 (mean vs median correction, low energies)
K_CONSISTENT = "consistent"  # a material's k chosen by consistent_k (see the module docstring)

BROKEN_MEAN_NODES = 96          # Gauss-Legendre nodes of the mean over the broken (rel. error ~1e-13)
K_TABLE_NODES = 128             # nodes of k_table, uniform in ln(eEk/E50)
K_TABLE_LOWEST_PROBABILITY = 1e-9   # the table starts where P(eEk) = this; below, k = its first node
K_TABLE_SATURATION = 20.0       # ... and ends where b' eEk/E50b = this (t10 = A to 2e-9: k has no effect)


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
    the particle's own [J/kg]; ``k`` a number (default the paper's 0.95, Sec. 4.1); the k
    consistent with Eq. 20 at this eEk is :func:`consistent_k` (:func:`eq21_k` as the DEM reads it).
    """
    ek = non_negative(absorbed_specific_energy, "absorbed_specific_energy")
    e = positive(fracture_energy, "fracture_energy")
    return _A(A) * -np.expm1(-positive(b_prime, "b_prime") * positive(k, "k") * ek / e)


def t10_primary(A, b_prime, k=DEFAULT_K):
    """t10 of primary breakage (eEk → E in Eq. 21), ``t10 ≈ A [1 − exp(−b' k)]`` (fraction).

    Tavares 2022, Eq. 22: 0.5 % to, exceptionally, above 5 % for Table 4.
    """
    return _A(A) * -np.expm1(-positive(b_prime, "b_prime") * positive(k, "k"))


def _broken_quantiles(absorbed_specific_energy, E50, sigma, Emax_over_E50, nodes, probability=None):
    """Fracture energies [J/kg] at quadrature nodes over the broken ones, and their weights.

    The particles an event of eEk breaks have E ≤ eEk, a proportion P(eEk)
    (Eqs. 7-8).  E = F⁻¹(Φ(z)) with z standard normal, so the mean of f(E)
    over them is ∫ f(E(z)) φ(z) dz over z ≤ z_b = Φ⁻¹(P), divided by P: here
    ``nodes``-point Gauss-Legendre on [min(z_b, 0) − 10, min(z_b, 8)] (the
    normal density outside holds less than 1e-22 of the mass; E(z) is smooth
    in z, so the rule converges fast), the weights normalised to sum to 1.
    Returns P(eEk) (``probability`` where given), E of shape
    ``eEk.shape + (nodes,)`` and the weights (same shape).
    """
    from scipy.special import ndtr, ndtri, roots_legendre

    x, w = roots_legendre(int(nodes))
    ek = np.asarray(absorbed_specific_energy, dtype=float)
    p = fracture_energy_cdf(ek, E50, sigma, Emax_over_E50) if probability is None else probability
    with np.errstate(divide="ignore"):
        z_top = np.minimum(ndtri(np.asarray(p, float)), 8.0)[..., None]
    z_top = np.where(np.isfinite(z_top), z_top, -40.0)       # P = 0: unused (callers take the limit)
    z_low = np.minimum(z_top, 0.0) - 10.0
    z = z_low + 0.5 * (x + 1.0) * (z_top - z_low)
    weights = w * np.exp(-0.5 * z * z)
    weights = weights / weights.sum(axis=-1, keepdims=True)
    energy = fracture_energy_inverse_cdf(ndtr(z), np.asarray(E50, float)[..., None],
                                         np.asarray(sigma, float)[..., None],
                                         np.asarray(Emax_over_E50, float)[..., None])
    return p, energy, weights


def mean_t10_of_broken(absorbed_specific_energy, E50, sigma, Emax_over_E50, A, b_prime, k,
                       nodes=BROKEN_MEAN_NODES):
    """Mean of Eq. 21 over the particles that one event of eEk breaks (fraction).

    ``E[A (1 − exp(−b' k eEk / E)) | E ≤ eEk]`` with E distributed by
    Eqs. 7-8 (``E50`` [J/kg], ``sigma``, ``Emax_over_E50``).  Where P(eEk)
    underflows to 0 the limit E → eEk is returned, Eq. 22's A (1 − exp(−b' k)).
    Quadrature: see :func:`_broken_quantiles`.  The argument ``k`` is a number
    (use :func:`consistent_k` for the consistent one).
    """
    ek = positive(absorbed_specific_energy, "absorbed_specific_energy")
    a, b, kk = _A(A), positive(b_prime, "b_prime"), positive(k, "k")
    p, energy, w = _broken_quantiles(ek, E50, sigma, Emax_over_E50, nodes)
    with np.errstate(divide="ignore"):
        mean = (-np.expm1(-np.asarray(b * kk * ek)[..., None] / energy) * w).sum(axis=-1)
    return a * np.where(p > 0.0, mean, -np.expm1(-b * kk))


def consistent_k(absorbed_specific_energy, E50, sigma, Emax_over_E50=np.inf, *, b_prime,
                 nodes=BROKEN_MEAN_NODES):
    """The k of Eq. 21 whose mean over the particles an event of eEk breaks equals Eq. 20's t10.

    Solves ``mean_t10_of_broken(eEk, ..., k) = t10_continuum(eEk, E50b, ...)``
    for k (A cancels), E50b from :func:`median_fracture_energy_of_broken`.
    The mean rises monotonically with k from 0 towards A, so the root is
    unique; it is found on ln k in [ln 10⁻³, ln 10³] with
    ``scipy.optimize.elementwise.find_root`` (Chandrupatla), to 1e-12 in ln k.
    k depends on eEk/E50 only (E scales with E50), → 1 where P(eEk) → 0 (the
    broken ones have E → eEk, and E50b → eEk) and is undetermined where both
    forms saturate at A (b' eEk/E50b > K_TABLE_SATURATION): NaN is returned there.
    For the 31.5-26.5 mm Pedra Sul granulite (A 47.5 %, b' 0.027, σ 0.9,
    Emax/E50 5) it is about 0.8 at 60 J/kg and 0.74 at 200-400 J/kg
    (docs/model.md).
    """
    from scipy.optimize.elementwise import find_root

    ek = positive(absorbed_specific_energy, "absorbed_specific_energy")
    b = positive(b_prime, "b_prime")
    e50b = median_fracture_energy_of_broken(ek, E50, sigma, Emax_over_E50)
    p = fracture_energy_cdf(ek, E50, sigma, Emax_over_E50)
    ek, b, e50b, p, e50, s, emax = np.broadcast_arrays(
        ek, b, e50b, p, np.asarray(E50, float), np.asarray(sigma, float), np.asarray(Emax_over_E50, float))
    # 1 − t10/A of both forms, compared in logs: their difference keeps its precision near saturation
    log_target = -b * ek / e50b

    def residual(log_k, log_target, b, ek, p, e50, s, emax):
        # the broken ones' energies at the quadrature nodes (recomputed: find_root passes
        # only the elements not converged yet, as arrays of their own shape)
        _, energy, w = _broken_quantiles(ek, e50, s, emax, nodes, p)
        x = (b * ek * np.exp(log_k))[..., None] / energy
        return np.log(np.sum(w * np.exp(-x), axis=-1)) - log_target

    with np.errstate(divide="ignore", under="ignore"):
        live = (p > 0.0) & (log_target > -K_TABLE_SATURATION)
        k = np.where(p > 0.0, np.nan, 1.0)
        if np.any(live):
            result = find_root(residual, (np.full(int(live.sum()), np.log(1e-3)), np.log(1e3)),
                               args=tuple(a[live] for a in (log_target, b, ek, p, e50, s, emax)),
                               tolerances={"xatol": 1e-12, "xrtol": 0.0})
            k[live] = np.exp(result.x)
    return k


def k_table(sigma, Emax_over_E50=np.inf, *, b_prime, k=K_CONSISTENT, nodes=K_TABLE_NODES):
    """Eq. 21's k against ln(eEk/E50), for the DEM: ``(log_ratio_first, log_ratio_step, k_values)``;
    see :func:`_k_table` (computed once per set of arguments; ``k_values`` is read-only)."""
    key = k if isinstance(k, str) else float(positive(k, "k"))
    return _k_table(float(sigma), float(Emax_over_E50), float(b_prime), key, int(nodes))


@functools.lru_cache(maxsize=64)
def _k_table(sigma, Emax_over_E50, b_prime, k, nodes):
    """Eq. 21's k against ln(eEk/E50), for the DEM: ``(log_ratio_first, log_ratio_step, k_values)``.

    ``k`` a number gives a constant table; ``"consistent"`` tabulates
    :func:`consistent_k` (which depends on eEk/E50 only) on ``nodes`` points
    uniform in ln(eEk/E50), from where P(eEk) = K_TABLE_LOWEST_PROBABILITY to
    where the two forms saturate (b' eEk/E50b = K_TABLE_SATURATION, or
    eEk = Emax).  A reader interpolates linearly in ln(eEk/E50) and holds the
    end values outside: below, P is under 1e-9 and k is already close to its
    limit 1; above, k no longer changes t10.
    """
    if not isinstance(k, str):
        values = np.full(nodes, k)
        values.flags.writeable = False
        return 0.0, 1.0, values
    if k != K_CONSISTENT:
        raise ValueError(f"k must be a number or {K_CONSISTENT!r}, got {k!r}")
    from scipy.optimize.elementwise import find_root

    b = float(positive(b_prime, "b_prime"))
    low = float(fracture_energy_inverse_cdf(K_TABLE_LOWEST_PROBABILITY, 1.0, sigma, Emax_over_E50))

    def saturation(log_ratio):
        ratio = np.exp(log_ratio)
        return b * ratio / median_fracture_energy_of_broken(ratio, 1.0, sigma, Emax_over_E50) \
            - K_TABLE_SATURATION

    # b' eEk / E50b rises with eEk: its crossing of the saturation level, searched up to e^12 E50
    top = find_root(saturation, (np.log(low), 12.0)).x if saturation(12.0) > 0 else 12.0
    emax = float(Emax_over_E50)
    if np.isfinite(emax):
        top = min(float(top), np.log(emax * (1.0 - 1e-12)))
    log_ratio = np.linspace(np.log(low), float(top), int(nodes))
    values = consistent_k(np.exp(log_ratio), 1.0, sigma, Emax_over_E50, b_prime=b)
    if np.isnan(values).any():     # saturated nodes at the top end keep the last determined value
        last = np.flatnonzero(~np.isnan(values))[-1]
        values[last + 1:] = values[last]
    values.flags.writeable = False
    return float(log_ratio[0]), float(log_ratio[1] - log_ratio[0]), values


def k_from_table(table, absorbed_specific_energy, E50):
    """k at eEk for a particle of median fracture energy E50 [J/kg] from :func:`k_table`: linear in
    ln(eEk/E50), end values held (the numpy twin of the kernels' reading)."""
    first, step, values = table
    log_ratio = np.log(np.asarray(absorbed_specific_energy, float) / np.asarray(E50, float))
    return np.interp(log_ratio, first + step * np.arange(len(values)), values)


def eq21_k(absorbed_specific_energy, E50, sigma, Emax_over_E50=np.inf, *, b_prime, k=K_CONSISTENT):
    """Eq. 21's k as the DEM takes it for a particle of median fracture energy E50 [J/kg] broken at
    eEk [J/kg]: ``k`` itself if a number, else read from :func:`k_table` (the kernels' table)."""
    return k_from_table(k_table(sigma, Emax_over_E50, b_prime=b_prime, k=k), absorbed_specific_energy, E50)
