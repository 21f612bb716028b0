"""One stressing event on a batch of particles: the product size distribution (Tavares 2022, Eq. 23).

Size classes come from a sieve series (:class:`breakdem.model.sieves.SizeClasses`):
class i (coarsest i = 0) lies between sieves s_i and s_{i+1}; the last class
is the pan, a sink that does not break.  With weight fractions w before the
event, Eq. 23 gives those after it:

    w*_i = w_i (1 − P_i)(1 − ξ_i) + Σ_{j ≤ i} w_j [P_j b_ij + ξ_j (1 − P_j) a_ij]

P_j: body-breakage probability of class j at the absorbed energy (Eqs. 7-10);
ξ_j: surface mass loss of its unbroken particles (Eq. 15); b_ij, a_ij: the
fractions of the body- and surface-breakage products of class j that report
to class i (Eqs. 16-18 at the t10 of Eq. 20, and Eq. 19).  The extracted
text reads ξ_i and a_i inside the sum; ξ_j and a_ij is the reading that
conserves mass (docs/model.md, Eq. 23).

Mass conservation.  Each column of b and a is built from a cumulative
distribution G evaluated at the sieves below the parent class, with G = 1
at and above the parent's top sieve: b_ij = G(s_i) − G(s_{i+1}) and the pan
gets G(s_m), so every column sums to G(s_j) = 1 by telescoping, and Σ w* =
Σ_j w_j [(1 − P)(1 − ξ) + P + ξ (1 − P)] = Σ w.  In floating point each
column sum is 1 within a few ulps, so Σ w* equals Σ w to round-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from breakdem.model._checks import as_array, fraction, non_negative
from breakdem.model.fracture_energy import (
    energy_share,
    fracture_energy_cdf,
    fracture_energy_inverse_cdf,
    median_fracture_energy,
)
from breakdem.model.progeny import progeny_cdf
from breakdem.model.sieves import SizeClasses
from breakdem.model.surface_breakage import surface_mass_loss, surface_products_cdf
from breakdem.model.t10 import eq21_k, median_fracture_energy_of_broken, t10_continuum, t10_particle


def distribution_matrix(cumulative_passing):
    """Class-to-class fractions from cumulative distributions at the sieves.

    ``cumulative_passing[i, j]``: fraction of the products of parent class j
    finer than sieve s_i (i = 0 … m).  Values at and above the parent's top
    sieve (i ≤ j) are taken as 1: products are not coarser than their parent.
    Returns M with M[i, j] the fraction reporting to class i (the last row is
    the pan); each column sums to 1 within round-off.
    """
    g = fraction(cumulative_passing, "cumulative_passing")
    if g.ndim != 2 or g.shape[0] != g.shape[1]:
        raise ValueError("cumulative_passing must be a square (sieves × classes) array")
    size = g.shape[0]
    g = np.where(np.arange(size)[:, None] <= np.arange(size)[None, :], 1.0, g)
    # A cumulative distribution does not increase towards finer sieves (round-off aside).
    g = np.minimum.accumulate(g, axis=0)
    m = np.empty_like(g)
    m[:-1] = g[:-1] - g[1:]
    m[-1] = g[-1]
    return np.where(np.arange(size)[:, None] < np.arange(size)[None, :], 0.0, m)


def stressing_event_product(weights, breakage_probability, surface_loss, body_matrix, surface_matrix):
    """Weight fractions after one stressing event, Tavares 2022 Eq. 23.

    ``weights`` w (one per class, pan last), ``breakage_probability`` P and
    ``surface_loss`` ξ per class (fractions; the pan's are ignored: it is a
    sink), ``body_matrix`` b and ``surface_matrix`` a from
    :func:`distribution_matrix`.  Returns w*.
    """
    w = non_negative(weights, "weights")
    p = fraction(breakage_probability, "breakage_probability").copy()
    xi = fraction(surface_loss, "surface_loss").copy()
    b = as_array(body_matrix, "body_matrix")
    a = as_array(surface_matrix, "surface_matrix")
    n = w.size
    if w.ndim != 1 or p.shape != (n,) or xi.shape != (n,) or b.shape != (n, n) or a.shape != (n, n):
        raise ValueError(f"weights, breakage_probability, surface_loss must have shape ({n},) and the "
                         f"matrices ({n}, {n})")
    p[-1] = 0.0    # the pan is a sink
    xi[-1] = 0.0
    unbroken = w * (1.0 - p) * (1.0 - xi)
    return unbroken + b @ (w * p) + a @ (w * xi * (1.0 - p))


@dataclass(frozen=True)
class StressingEventResult:
    """Outcome of :func:`single_stressing_event`, per class (pan last; its P, t10, ξ are 0)."""

    size_classes: SizeClasses
    specific_energy: float           # Ek [J/kg]
    absorbed_specific_energy: float  # eEk [J/kg]
    median_fracture_energy: np.ndarray         # E50 per class, Eq. 10 [J/kg]
    breakage_probability: np.ndarray           # P per class, Eqs. 7-8
    median_fracture_energy_of_broken: np.ndarray  # E50b per class, Eq. 20 [J/kg]
    t10: np.ndarray                            # per class, Eq. 20 (fraction)
    surface_loss: np.ndarray                   # ξ per class, Eq. 15 (fraction)
    body_matrix: np.ndarray                    # b_ij
    surface_matrix: np.ndarray                 # a_ij
    weights_before: np.ndarray
    weights_after: np.ndarray                  # w*, Eq. 23

    @property
    def cumulative_passing(self) -> np.ndarray:
        """Fraction of the product finer than each sieve (after the event)."""
        retained_above = np.cumsum(self.weights_after)
        total = retained_above[-1]
        return (total - np.concatenate([[0.0], retained_above[:-1]])) / total


def single_stressing_event(material, size_classes: SizeClasses, weights, specific_energy, *,
                           stiffness_ratio=0.0):
    """Eq. 23 for a batch of ``material`` stressed once at ``specific_energy`` Ek [J/kg].

    Every class absorbs e·Ek, with e = 1/(1 + kp/ks) (Eq. 9) and the same
    ``stiffness_ratio`` kp/ks in Eq. 10 (the stressing surface taken to be
    that of the test the parameters come from; 0: rigid, e = 1).  Needs from
    ``material`` (a :class:`breakdem.materials.Material`): E_inf, d0, phi,
    sigma, Emax_over_E50, A, b_prime, tn_*; D_star/eta if it has them; and
    kappa, plus dA and lambda_ when kappa > 0.  Returns a
    :class:`StressingEventResult`.
    """
    E_inf, d0, phi, sigma, emax_ratio, A, b_prime, kappa = material.require(
        "E_inf", "d0", "phi", "sigma", "Emax_over_E50", "A", "b_prime", "kappa")
    tn = dict(n=np.array(material.tn_n), alpha=np.array(material.tn_alpha), beta=np.array(material.tn_beta))
    if not isinstance(size_classes, SizeClasses):
        size_classes = SizeClasses(size_classes)
    w = non_negative(weights, "weights")
    if w.shape != (len(size_classes),):
        raise ValueError(f"weights must have one value per class ({len(size_classes)}, pan last), "
                         f"got shape {w.shape}")
    ek = float(non_negative(specific_energy, "specific_energy"))
    absorbed = ek * float(energy_share(stiffness_ratio))
    sieves = size_classes.sieves
    d = size_classes.representative_sizes                  # classes above the pan
    n = len(size_classes)

    e50 = median_fracture_energy(d, E_inf, d0, phi, stiffness_ratio=stiffness_ratio)
    p = fracture_energy_cdf(absorbed, e50, sigma, emax_ratio)
    e50b = median_fracture_energy_of_broken(absorbed, e50, sigma, emax_ratio)
    t10 = t10_continuum(absorbed, e50b, A, b_prime) if absorbed > 0 else np.zeros_like(d)
    xi = surface_mass_loss(d, absorbed, kappa)

    # Body breakage: B at x = s_i / d_j for every sieve i and parent class j.
    non_normalizable = {}
    if material.D_star is not None and material.eta is not None:
        non_normalizable = dict(parent_size=d[None, :], D_star=material.D_star, eta=material.eta)
    g_body = np.ones((n, n))
    g_body[:, :-1] = progeny_cdf(sieves[:, None] / d[None, :], t10[None, :], **non_normalizable, **tn)
    body = distribution_matrix(g_body)

    # Surface breakage: Eq. 19 at the sieve sizes (absolute, not relative to the parent).
    if kappa > 0:
        dA, lam = material.require("dA", "lambda_")
        g_surface = np.ones((n, n))
        g_surface[:, :-1] = surface_products_cdf(sieves, dA, lam)[:, None]
        surface = distribution_matrix(g_surface)
    else:
        surface = np.eye(n)   # ξ = 0: never used

    pad = lambda values: np.concatenate([values, [0.0]])  # the pan: no breakage
    w_star = stressing_event_product(w, pad(p), pad(xi), body, surface)
    return StressingEventResult(size_classes, ek, absorbed, pad(e50), pad(p), pad(e50b), pad(t10),
                                pad(xi), body, surface, w, w_star)


def per_particle_product(material, diameter, sieves, absorbed_specific_energy, E50, *, nodes=4000,
                         t10_of=None, broken_only=False):
    """Eq. 23 for particles of one size that break with their own t10 (Eq. 21): passing each sieve.

    The product a DEM with per-particle breakage reproduces in expectation:
    a particle of fracture energy E ≤ eEk breaks (probability P, Eqs. 7-8)
    into B(s/d; t10) with t10 = A [1 − exp(−b' k eEk/E)] (Eq. 21, k from
    :func:`breakdem.model.eq21_k`: consistent with Eq. 20 unless the material
    fixes it); the others lose ξ of Eq. 15 as products of Eq. 19 and pass a
    sieve s when d (1 − ξ)^(1/3) ≤ s.  Averaged over the broken particles'
    E by the midpoint rule on u = F(E) in (0, P) (``nodes`` points; B is
    smooth in u, so the rule's error is far below 1e-6).  ``diameter`` d [m],
    ``sieves`` [m], eEk and E50 [J/kg].  ``t10_of(E)`` replaces Eq. 21;
    ``broken_only``: the mean product of the broken alone, E[B | E ≤ eEk].
    Differs from :func:`single_stressing_event` (Eq. 20's t10 at E50b for
    all broken) because B is not linear in t10.
    """
    sigma, emax_ratio, A, b_prime, kappa = material.require("sigma", "Emax_over_E50", "A", "b_prime", "kappa")
    tn = dict(n=np.array(material.tn_n), alpha=np.array(material.tn_alpha), beta=np.array(material.tn_beta))
    sieves = np.asarray(sieves, dtype=float)
    d, absorbed, e50 = float(diameter), float(absorbed_specific_energy), float(E50)
    p = float(fracture_energy_cdf(absorbed, e50, sigma, emax_ratio))
    u = (np.arange(nodes) + 0.5) / nodes * p
    E = fracture_energy_inverse_cdf(u, e50, sigma, emax_ratio)
    if t10_of is None:
        k = float(eq21_k(absorbed, e50, sigma, emax_ratio, b_prime=b_prime, k=material.k))
        t10 = t10_particle(absorbed, E, A, b_prime, k)
    else:
        t10 = t10_of(E)
    non_normalizable = {}
    if material.D_star is not None and material.eta is not None:
        non_normalizable = dict(parent_size=d, D_star=material.D_star, eta=material.eta)
    broken = np.mean(progeny_cdf(sieves[None, :] / d, t10[:, None], **non_normalizable, **tn), axis=0) \
        if p > 0 else np.zeros_like(sieves)
    if broken_only:
        return broken
    xi = float(surface_mass_loss(d, absorbed, kappa))
    surface = surface_products_cdf(sieves, *material.require("dA", "lambda_")) if kappa > 0 else 0.0
    resolved = np.where(d * (1 - xi) ** (1 / 3) <= sieves, 1.0 - xi, 0.0)
    return p * broken + (1 - p) * (xi * surface + resolved)
