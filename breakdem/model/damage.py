"""Weakening by repeated stressing: damage mechanics (Tavares 2022, Eqs. 11-14).

A particle that absorbs a specific energy eEk below its fracture energy E
does not break but is damaged: its fracture energy drops to

    E' = E (1 − D)                                        (Eq. 11)

with the damage D the root in [0, 1) of

    D = [ 2γ / (2γ − 5D + 5) · eEk / E ]^(2γ/5)           (Eq. 12)

γ is the damage accumulation coefficient (about 1.5-8.1, typically 3-4).

Solving Eq. 12.  With p = 2γ/5 and r = eEk/E, Eq. 12 reads
D = (p r / (p + 1 − D))^p.  Its logarithmic form

    h(D) = ln D − p ln(p r) + p ln(p + 1 − D) = 0

is strictly increasing (h' = 1/D − p/(p + 1 − D) > 0 for D < 1) and concave
on (0, 1), with h(0⁺) = −∞ and h(1) = −p ln r > 0 for r < 1: the root is
unique.  Newton's method on a concave increasing function started left of
the root converges monotonically from below, so :func:`damage` starts at the
first fixed-point iterate D₀ = (p r/(p + 1))^p (< root) and keeps a bracket
[lo, hi] with a bisection fallback as a guard against round-off.  As
r → 1 the root tends to 1 and becomes a near-double root of h (D ≈ 1 −
p √(2(1 − r)/(p + 1))): Newton then halves the distance per step until it
is within that gap and converges quadratically after, about 25 steps at
r = 1 − 1e-12.  The plain fixed-point iteration from D = 0 (what the paper
suggests) converges linearly with rate g'(D) = p D/(p + 1 − D) → 1: some
10⁴ iterations at r = 1 − 1e-6.  It is kept as
:func:`damage_fixed_point`, the slow reference the tests compare against.

The Taichi kernels mirror :func:`damage` line for line (same start, same
bracket, same iteration cap and tolerance, and D = 0 where the start
(p r/(p + 1))^p underflows: the root is at most e times the start).
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit, log_expit

from breakdem.model._checks import as_array, positive

DAMAGE_MAX_ITERATIONS = 60   # Newton steps; 25 suffice at eEk/E = 1 − 1e-12 (tested)
DAMAGE_TOLERANCE = 1e-13     # on |ΔD| / D between Newton steps (f64; a f32 kernel needs ~1e-6)


def _energy_ratio(energy_ratio) -> np.ndarray:
    r = as_array(energy_ratio, "energy_ratio")
    if (r < 0).any():
        raise ValueError("energy_ratio eEk/E must be ≥ 0")
    return r


def damage(energy_ratio, gamma, *, max_iterations=DAMAGE_MAX_ITERATIONS, tolerance=DAMAGE_TOLERANCE):
    """Damage D of one stressing event, the root of Tavares 2022 Eq. 12.

    ``energy_ratio``: r = eEk/E, the absorbed specific energy over the
    particle's fracture energy (dimensionless, ≥ 0); ``gamma``: γ > 0.
    Returns D in [0, 1): 0 for r = 0, → 1 as r → 1, and 1 for r ≥ 1 (the
    particle breaks: Eq. 12 does not apply).  Safeguarded Newton on the
    logarithmic form of Eq. 12 (see the module docstring), vectorised.
    """
    r = _energy_ratio(energy_ratio)
    p = 0.4 * positive(gamma, "gamma")        # p = 2γ/5
    r, p = np.broadcast_arrays(r, p)
    inside = (r > 0.0) & (r < 1.0)
    # The root D* = g(D*) lies in [g(0), e·g(0)] (g(D)/g(0) = ((p + 1)/(p + 1 − D))^p ≤ e), so where
    # the first iterate g(0) underflows to 0, D* < 1e-307: D = 0 there.
    solve = inside & ((p * np.where(inside, r, 0.5) / (p + 1.0)) ** p > 0.0)
    rr = np.where(solve, r, 0.5)              # placeholder where the answer is known
    log_pr = np.log(p * rr)
    lo = (p * rr / (p + 1.0)) ** p            # first fixed-point iterate g(0): h(lo) < 0
    hi = np.ones_like(rr)                     # h(1) = −p ln r > 0
    d = lo.copy()
    for _ in range(max_iterations):
        h = np.log(d) - p * log_pr + p * np.log(p + 1.0 - d)
        dh = 1.0 / d - p / (p + 1.0 - d)
        lo = np.where(h < 0.0, d, lo)
        hi = np.where(h > 0.0, d, hi)
        newton = d - h / dh
        # Newton from below stays in [lo, hi) in exact arithmetic; bisect if round-off says not.
        d_next = np.where((newton >= lo) & (newton < hi), newton, 0.5 * (lo + hi))
        step = np.abs(d_next - d)
        d = d_next
        if np.all(step[solve] <= tolerance * d[solve]):
            break
    return np.where(solve, d, np.where(r >= 1.0, 1.0, 0.0))


def damage_fixed_point(energy_ratio, gamma, *, tolerance=1e-13, max_iterations=2_000_000):
    """Damage D of Eq. 12 by the plain fixed-point iteration D ← g(D) from D = 0.

    The slow reference for :func:`damage` (see the module docstring).  The
    iterates increase monotonically to the root; iteration stops when the
    error bound ``step · g'/(1 − g')`` of a contraction falls below
    ``tolerance`` relative to D.  Raises RuntimeError if ``max_iterations`` do not suffice.
    """
    r = _energy_ratio(energy_ratio)
    p = 0.4 * positive(gamma, "gamma")
    r, p = np.broadcast_arrays(r, p)
    inside = (r > 0.0) & (r < 1.0)
    rr = np.where(inside, r, 0.5)
    d = np.zeros_like(rr)
    active = inside.copy()
    for _ in range(max_iterations):
        if not active.any():
            break
        g = (p[active] * rr[active] / (p[active] + 1.0 - d[active])) ** p[active]
        slope = p[active] * g / (p[active] + 1.0 - d[active])   # g'(D) at the new iterate, < 1
        step = g - d[active]
        d[active] = g
        done = step * slope / (1.0 - slope) <= tolerance * g
        idx = np.flatnonzero(active)
        active[idx[done]] = False
    else:
        raise RuntimeError(f"damage_fixed_point: no convergence in {max_iterations} iterations")
    return np.where(inside, d, np.where(r >= 1.0, 1.0, 0.0))


def weakened_fracture_energy(fracture_energy, damage_value):
    """Fracture energy after a stressing event, ``E' = E (1 − D)`` [J/kg] (Tavares 2022, Eq. 11)."""
    e = as_array(fracture_energy, "fracture_energy")
    d = as_array(damage_value, "damage_value")
    if ((d < 0) | (d > 1)).any():
        raise ValueError("damage_value must lie in [0, 1]")
    return e * (1.0 - d)


def stress_particles(fracture_energy, absorbed_specific_energy, gamma):
    """One stressing event on individual particles (Tavares 2022, Eqs. 11-12, per particle).

    ``fracture_energy`` E [J/kg] of each particle, ``absorbed_specific_energy``
    eEk [J/kg] each absorbs (its share by Eq. 9 of the event's energy),
    ``gamma`` γ.  A particle with eEk ≥ E breaks (body breakage); the others
    keep fracture energy E (1 − D).  Returns ``(broken, new_fracture_energy)``,
    the latter 0 for the broken ones.
    """
    e = positive(fracture_energy, "fracture_energy", allow_inf=True)
    ek = as_array(absorbed_specific_energy, "absorbed_specific_energy")
    if (ek < 0).any():
        raise ValueError("absorbed_specific_energy must be ≥ 0")
    broken = ek >= e
    d = damage(np.where(broken, 0.0, ek / e), gamma)
    return broken, np.where(broken, 0.0, e * (1.0 - d))


# -- the continuum form (Eqs. 13-14) ----------------------------------------------------
def _damage_after_impact(ratio_after, gamma, max_iterations, tolerance):
    """Root of Eq. 14 as (D, 1 − D), both to full relative precision.

    Solved for the logit t = ln(D/(1 − D)), so that neither D → 0 nor
    D → 1 (1 − D → 0) loses digits: with D = expit(t), 1 − D = expit(−t),
    k(t) = ln D − p ln(p s) − p ln(1 − D) + p ln(p + 1 − D) increases
    strictly in t (dk/dt = (1 − D) + p D − p D (1 − D)/(p + 1 − D) > 0).
    Newton's method inside a bisection bracket t ∈ [−800, 800].
    """
    p = 0.4 * positive(gamma, "gamma")
    s, p = np.broadcast_arrays(ratio_after, p)
    inside = s > 0.0
    log_ps = np.log(p * np.where(inside, s, 1.0))
    lo = np.full(s.shape, -800.0)
    hi = np.full(s.shape, 800.0)
    t = np.zeros(s.shape)
    for _ in range(max_iterations):
        d, u = expit(t), expit(-t)
        k = log_expit(t) - p * log_ps - p * log_expit(-t) + p * np.log(p + u)
        dk = u + p * d - p * d * u / (p + u)
        lo = np.where(k < 0.0, t, lo)
        hi = np.where(k > 0.0, t, hi)
        newton = t - k / dk
        t_next = np.where((newton > lo) & (newton < hi), newton, 0.5 * (lo + hi))
        step = np.abs(t_next - t)
        t = t_next
        if np.all(step[inside] <= tolerance * np.maximum(1.0, np.abs(t[inside]))):
            break
    return np.where(inside, expit(t), 0.0), np.where(inside, expit(-t), 1.0)


def damage_after_impact(energy_ratio_after, gamma, *, max_iterations=200, tolerance=1e-14):
    """Damage D of Eq. 14, given the fracture energy after the impact.

    Tavares 2022, Eq. 14: ``D = [2γ (1 − D) / (2γ − 5D + 5) · eEk / E']^(2γ/5)``
    with ``energy_ratio_after`` s = eEk/E' ≥ 0 (E' the fracture energy after
    the impact; any s > 0 is reachable, since E' → 0 as eEk/E → 1).  It is
    Eq. 12 with E = E'/(1 − D); with p = 2γ/5 its logarithmic form
    ln D − p ln(p s) − p ln(1 − D) + p ln(p + 1 − D) = 0 increases strictly
    from −∞ (D → 0) to +∞ (D → 1): a unique root, found by a bracketed
    Newton iteration on the logit of D.
    """
    s = as_array(energy_ratio_after, "energy_ratio_after")
    if (s < 0).any():
        raise ValueError("energy_ratio_after eEk/E' must be ≥ 0")
    return _damage_after_impact(s, gamma, max_iterations, tolerance)[0]


def fracture_energy_before_impact(fracture_energy_after, absorbed_specific_energy, gamma):
    """The fracture energy E a survivor had before an impact, given its E' after.

    E = E' / (1 − D) with D from Eq. 14: the inverse of E ↦ E (1 − D(eEk/E))
    for E > eEk (Eqs. 11-12).  E' = 0 maps to eEk (the limit: a particle
    stressed just below its fracture energy is left with almost none), and
    eEk = 0 leaves E' unchanged.  [J/kg]
    """
    e_after = as_array(fracture_energy_after, "fracture_energy_after")
    ek = as_array(absorbed_specific_energy, "absorbed_specific_energy")
    if (e_after < 0).any() or (ek < 0).any():
        raise ValueError("fracture_energy_after and absorbed_specific_energy must be ≥ 0")
    e_after, ek = np.broadcast_arrays(e_after, ek)
    regular = (e_after > 0) & (ek > 0)
    ratio = np.where(regular, ek / np.where(regular, e_after, 1.0), 0.0)
    _, survival = _damage_after_impact(ratio, gamma, 200, 1e-14)   # 1 − D, to full precision
    before = np.where(regular, e_after / survival, e_after)
    return np.where((e_after == 0) & (ek > 0), ek, before)


def surviving_fracture_energy_cdf(energy, impacts, absorbed_specific_energy, cdf, gamma):
    """CDF of fracture energy among the survivors of repeated impacts (Tavares 2022, Eq. 13).

    Eq. 13 maps the CDF P of the fracture energies before an impact at eEk to
    that of the survivors after it:
    ``P'(E') = [P(E'/(1 − D)) − P(eEk)] / [1 − P(eEk)]``, D from Eq. 14.
    Applied ``impacts`` times (k) at the same eEk it telescopes (by
    induction) to

        P_k(x) = [P_0(φᵏ(x)) − P_0(φᵏ⁻¹(eEk))] / [1 − P_0(φᵏ⁻¹(eEk))]

    with φ(E') = E'/(1 − D) (:func:`fracture_energy_before_impact`) and
    φ⁰ the identity; that closed form is what is evaluated (the literal
    recursion costs 2ᵏ evaluations; a test checks the two agree).
    ``cdf``: P_0, a function of energy (e.g. ``lambda E:
    fracture_energy_cdf(E, E50, sigma)``); ``energy`` x ≥ 0 [J/kg];
    ``impacts`` k ≥ 0; ``absorbed_specific_energy`` eEk [J/kg].  Where no
    particle survives (P_0(φᵏ⁻¹(eEk)) = 1) the result is 1.
    """
    k = int(impacts)
    if k < 0 or k != impacts:
        raise ValueError(f"impacts must be an integer ≥ 0, got {impacts!r}")
    x = as_array(energy, "energy")
    if (x < 0).any():
        raise ValueError("energy must be ≥ 0")
    ek = float(absorbed_specific_energy)
    if k == 0:
        return np.asarray(cdf(x), dtype=float)
    pre_image_x = x
    for _ in range(k):
        pre_image_x = fracture_energy_before_impact(pre_image_x, ek, gamma)
    pre_image_ek = np.asarray(ek)
    for _ in range(k - 1):
        pre_image_ek = fracture_energy_before_impact(pre_image_ek, ek, gamma)
    broken_before = float(cdf(pre_image_ek))
    if broken_before >= 1.0:
        return np.ones_like(x)
    result = (np.asarray(cdf(pre_image_x), dtype=float) - broken_before) / (1.0 - broken_before)
    return np.clip(result, 0.0, 1.0)


def proportion_broken_repeated_impacts(impacts, absorbed_specific_energy, cdf, gamma):
    """Cumulative proportion broken after 1 … n impacts at one energy (Tavares 2022, Eqs. 13-14).

    The proportion of the survivors that breaks in impact k is P_{k−1}(eEk)
    (the CDF of Eq. 13 after k − 1 impacts, :func:`surviving_fracture_energy_cdf`);
    the cumulative proportion broken after n impacts is
    1 − Π_{k ≤ n} (1 − P_{k−1}(eEk)), which equals P_0(φⁿ⁻¹(eEk)): the
    particles whose initial fracture energy is below the energy that
    n − 1 weakenings bring down to eEk.  Returns an array of n values.
    ``cdf``: the initial CDF P_0 (e.g. Eqs. 7-8 for one size class).
    """
    n = int(impacts)
    if n < 1 or n != impacts:
        raise ValueError(f"impacts must be an integer ≥ 1, got {impacts!r}")
    ek = float(absorbed_specific_energy)
    if ek < 0:
        raise ValueError("absorbed_specific_energy must be ≥ 0")
    surviving = 1.0
    cumulative = np.empty(n)
    for k in range(1, n + 1):
        broken_now = float(surviving_fracture_energy_cdf(ek, k - 1, ek, cdf, gamma))
        surviving *= 1.0 - broken_now
        cumulative[k - 1] = 1.0 - surviving
    return cumulative
