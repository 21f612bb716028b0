"""Hertz–Mindlin contact laws in numpy: the oracle twins of ``kernels/contact_laws.py``.

Each law here has the same name and argument order as the ``@ti.func`` of
the engine, and is the reference the kernel is tested against on random
input (``tests/contact/test_contact_laws.py``).  The pair-mixing helpers
(``effective_*``, ``damping_beta_*``, ``energy_share``) run on the host:
they turn per-material constants into per-pair constants before a run.

The law is the one of LIGGGHTS-PUBLIC 3.8.0,
``pair_style gran model hertz tangential history`` with its defaults
(``benchmarks/settle/SPEC.md`` §2; ``docs/contact.md`` lists the laws and their checks):

- normal force       F_n = 4/3 Y* √R* δ^(3/2) − γ_n v_n            (Hertz 1882)
- normal stiffness   S_n = 2 Y* √(R* δ)
- tangential stiffn. S_t = 8 G* √(R* δ)                             (Mindlin 1949)
- damping            γ = −2 √(5/6) β √(S m*),  β = ln e / √(ln² e + π²)
                      (Tsuji, Tanaka & Ishida 1992; LIGGGHTS form)

SI units throughout: Pa, m, kg, N, s.  Every function accepts scalars or
numpy arrays (broadcast element-wise) and imports no Taichi.
"""

from __future__ import annotations

import math

import numpy as np

from breakdem.contact.restitution import damping_beta_for_restitution as _invert

# 2 √(5/6): the factor of the LIGGGHTS/Tsuji damping coefficient.
_DAMPING_FACTOR = 2.0 * math.sqrt(5.0 / 6.0)


# --------------------------------------------------------------------------
# laws evaluated per contact (twins of the @ti.func in kernels/contact_laws.py)
# --------------------------------------------------------------------------

def hertz_normal_force(Y_eff, R_eff, overlap):
    """Elastic Hertz normal force F = 4/3 Y* √R* δ^(3/2) [N].

    ``Y_eff`` effective Young's modulus Y* [Pa], ``R_eff`` effective radius
    R* [m], ``overlap`` δ ≥ 0 [m] (Hertz 1882; Johnson, Contact Mechanics,
    Eq. 4.22).
    """
    return 4.0 / 3.0 * Y_eff * np.sqrt(R_eff) * np.power(overlap, 1.5)


def hertz_normal_stiffness(Y_eff, R_eff, overlap):
    """Tangent normal stiffness S_n = dF/dδ = 2 Y* √(R* δ) [N/m]."""
    return 2.0 * Y_eff * np.sqrt(R_eff * overlap)


def mindlin_tangential_stiffness(G_eff, R_eff, overlap):
    """No-slip Mindlin tangential stiffness S_t = 8 G* √(R* δ) [N/m].

    ``G_eff`` effective shear modulus G* [Pa] (Mindlin 1949; Johnson,
    Contact Mechanics, Eq. 7.40, with contact radius a = √(R* δ)).
    """
    return 8.0 * G_eff * np.sqrt(R_eff * overlap)


def viscous_damping_coefficient(beta, stiffness, m_eff):
    """Viscous damping coefficient γ = −2 √(5/6) β √(S m*) [N s/m], γ ≥ 0.

    ``beta`` the damping ratio β ≤ 0 from the restitution
    (``damping_beta_from_restitution`` or ``damping_beta_for_restitution``),
    ``stiffness`` S_n or S_t [N/m], ``m_eff`` effective mass m* [kg]
    (LIGGGHTS ``normal_model_hertz.h``; Tsuji et al. 1992).  A wall has
    m* = m of the particle.
    """
    return -_DAMPING_FACTOR * beta * np.sqrt(stiffness * m_eff)


def tangential_force_with_history(history, tangential_velocity, normal, dt,
                                  tangential_stiffness, tangential_damping, friction, normal_force):
    """Mindlin tangential force with an elastic history and a Coulomb limit; returns ``(F_t, ξ_new)``.

    ``history`` ξ [m] (…, 3), the accumulated tangential displacement of
    the previous step; ``tangential_velocity`` v_t [m/s] (…, 3), the
    velocity of i's contact point relative to j's, in the tangent plane;
    ``normal`` e_n (…, 3), unit, from j to i; ``dt`` [s];
    ``tangential_stiffness`` k_t = S_t [N/m]; ``tangential_damping`` γ_t
    [N s/m]; ``friction`` μ; ``normal_force`` F_n [N], signed total.
    SPEC §2 / LIGGGHTS ``tangential_model_history.h``:

    1. ξ ← ξ + v_t dt, then ξ ← ξ − (ξ·e_n) e_n (projected, not rescaled);
    2. F_t = −k_t ξ;
    3. if |F_t| > μ|F_n|: F_t ← F_t μ|F_n|/|F_t| and ξ ← −F_t/k_t, with no
       damping in that step; otherwise F_t ← F_t − γ_t v_t.

    The Coulomb test is on the spring force alone (as in LIGGGHTS), so in
    the else branch the damped force may exceed μ|F_n|.
    """
    history = np.asarray(history, dtype=float)
    tangential_velocity = np.asarray(tangential_velocity, dtype=float)
    normal = np.asarray(normal, dtype=float)
    stiffness = np.asarray(tangential_stiffness, dtype=float)[..., None]
    damping = np.asarray(tangential_damping, dtype=float)[..., None]
    dt = np.asarray(dt, dtype=float)[..., None]
    xi = history + tangential_velocity * dt
    xi = xi - np.sum(xi * normal, axis=-1, keepdims=True) * normal
    force = -stiffness * xi
    magnitude = np.linalg.norm(force, axis=-1, keepdims=True)
    limit = np.asarray(friction, dtype=float)[..., None] * np.abs(np.asarray(normal_force, dtype=float))[..., None]
    sliding = magnitude > limit
    with np.errstate(divide="ignore", invalid="ignore"):
        scaled = force * (limit / magnitude)
        sliding_history = -scaled / stiffness
    force = np.where(sliding, scaled, force - damping * tangential_velocity)
    xi = np.where(sliding, sliding_history, xi)
    return force, xi


def rolling_resistance_torque(rolling_friction, R_eff, normal_force, relative_angular_velocity):
    """Constant directional rolling-resistance torque on i [N m] (…, 3).

    M_r = −μ_r R* |F_n| ω_rel/|ω_rel| with ω_rel = ω_i − ω_j [rad/s]:
    model "type A" of Ai, Chen, Rotter & Ooi (2011), Powder Technol. 206,
    269–282, Eq. 11.  Zero when μ_r = 0 or ω_rel = 0.
    """
    omega = np.asarray(relative_angular_velocity, dtype=float)
    spin = np.linalg.norm(omega, axis=-1, keepdims=True)
    coefficient = (np.asarray(rolling_friction, dtype=float) * np.asarray(R_eff, dtype=float)
                   * np.abs(np.asarray(normal_force, dtype=float)))[..., None]
    active = (coefficient > 0.0) & (spin > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        torque = -coefficient / spin * omega
    return np.where(active, torque, 0.0)


# --------------------------------------------------------------------------
# host-side pair mixing
# --------------------------------------------------------------------------

def _surface_compliance(E, nu):
    """(1 − ν²)/E [1/Pa]; an infinitely stiff body (E = inf) gives 0."""
    E = np.asarray(E, dtype=float)
    nu = np.asarray(nu, dtype=float)
    _check_elastic(E, nu)
    return (1.0 - nu * nu) / E


def _shear_compliance(E, nu):
    """(2 − ν)/G = 2 (2 − ν)(1 + ν)/E [1/Pa]; E = inf gives 0."""
    E = np.asarray(E, dtype=float)
    nu = np.asarray(nu, dtype=float)
    _check_elastic(E, nu)
    return 2.0 * (2.0 - nu) * (1.0 + nu) / E


def _check_elastic(E, nu):
    if np.any(~(E > 0.0)):
        raise ValueError(f"young_modulus must be > 0 (inf for a rigid body), got {E}")
    if np.any(~((nu > -1.0) & (nu < 0.5))):
        raise ValueError(f"poisson_ratio must lie in (-1, 0.5), got {nu}")


def effective_youngs_modulus(E_i, nu_i, E_j, nu_j):
    """Effective Young's modulus Y* [Pa]: 1/Y* = (1−ν_i²)/E_i + (1−ν_j²)/E_j.

    E = inf (a rigid wall) contributes 0, so sphere on rigid plane gives
    Y* = E/(1 − ν²) (Johnson, Contact Mechanics, Eq. 4.22).  Two rigid
    bodies have no finite Y* and are refused.
    """
    compliance = _surface_compliance(E_i, nu_i) + _surface_compliance(E_j, nu_j)
    if np.any(compliance == 0.0):
        raise ValueError("effective_youngs_modulus: both bodies are rigid (young_modulus = inf)")
    return 1.0 / compliance


def effective_shear_modulus(E_i, nu_i, E_j, nu_j):
    """Effective shear modulus G* [Pa]: 1/G* = 2(2−ν_i)(1+ν_i)/E_i + 2(2−ν_j)(1+ν_j)/E_j.

    The same as 1/G* = (2−ν_i)/G_i + (2−ν_j)/G_j with G = E/(2(1+ν))
    (Mindlin 1949; LIGGGHTS ``global_properties.cpp``).  E = inf contributes 0.
    """
    compliance = _shear_compliance(E_i, nu_i) + _shear_compliance(E_j, nu_j)
    if np.any(compliance == 0.0):
        raise ValueError("effective_shear_modulus: both bodies are rigid (young_modulus = inf)")
    return 1.0 / compliance


def effective_radius(r_i, r_j):
    """Effective radius R* = r_i r_j / (r_i + r_j) [m]; a wall (r = inf) gives R* = r of the other."""
    return _reduced(r_i, r_j, "radius")


def effective_mass(m_i, m_j):
    """Effective mass m* = m_i m_j / (m_i + m_j) [kg]; a wall (m = inf) gives m* = m of the other."""
    return _reduced(m_i, m_j, "mass")


def _reduced(a, b, name):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if np.any(~(a > 0.0)) or np.any(~(b > 0.0)):
        raise ValueError(f"effective {name}: both values must be > 0 (inf for a wall), got {a}, {b}")
    if np.any(np.isinf(a) & np.isinf(b)):
        raise ValueError(f"effective {name}: both bodies are walls (inf)")
    # 1/(1/a + 1/b) handles inf exactly (1/inf = 0) and never overflows
    result = 1.0 / (1.0 / a + 1.0 / b)
    return result if result.ndim else float(result)


def damping_beta_from_restitution(e):
    """LIGGGHTS/Tsuji damping ratio β = ln e / √(ln² e + π²) (≤ 0) for restitution e ∈ (0, 1].

    This is the exact relation for a *linear* spring–dashpot.  For the
    Hertz law with γ ∝ √(S_n m*) it gives a rebound restitution that
    differs from e (see ``breakdem.contact.restitution``); ``e = 1`` gives β = 0.
    """
    e = np.asarray(e, dtype=float)
    if np.any(~((e > 0.0) & (e <= 1.0))):
        raise ValueError(f"restitution must lie in (0, 1], got {e}")
    log_e = np.log(e)
    beta = log_e / np.sqrt(log_e * log_e + math.pi ** 2)
    return beta if beta.ndim else float(beta)


def damping_beta_for_restitution(e, clipped):
    """β that makes the Hertz law *as implemented* rebound with restitution e.

    ``clipped`` False: the LIGGGHTS law (normal force may turn attractive
    at the end of a contact); True: the force clipped at zero.  Found by
    inverting the solved single-contact equation; see
    ``breakdem.contact.restitution.damping_beta_for_restitution``.
    """

    return _invert(e, clipped)


def energy_share(E_i, nu_i, E_j, nu_j):
    """Share of the normal contact work taken by body i: c_i/(c_i + c_j), c = (1 − ν²)/E.

    In a Hertz contact the approach splits between the two bodies in
    proportion to their surface compliances c, and so does the work (force
    times each body's own share of the approach).  This is the DEM
    counterpart of Tavares 2022, Eq. 9, e = 1/(1 + k_p/k_s) with
    k = Y/(1 − ν²): a particle on a rigid wall takes all (1), two bodies of
    one material take ½ each.
    """
    c_i = _surface_compliance(E_i, nu_i)
    c_j = _surface_compliance(E_j, nu_j)
    total = c_i + c_j
    if np.any(total == 0.0):
        raise ValueError("energy_share: both bodies are rigid (young_modulus = inf)")
    share = c_i / total
    return share if share.ndim else float(share)
