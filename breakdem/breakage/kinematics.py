"""Velocities of the progeny from the parent's rigid-body motion, and what replacement does to energy.

The broken parent moved as a rigid body: velocity v [m/s] of its centre and
angular velocity ω [rad/s].  Each fragment k keeps that rigid motion at its
own place:

    v_k = v + ω × s_k,   ω_k = ω,   s_k = c_k − c_com,

with c_k the fragment's centre offset from the parent centre and c_com the
mass-weighted centre of the resolved fragments, Σ m_k s_k = 0.  The fines
leave the DEM with the parent velocity v (their momentum m_f v is returned
with them).  Then, in exact arithmetic,

    linear momentum   Σ m_k v_k + m_f v = (Σ m_k + m_f) v = m v   (conserved),

because Σ m_k (ω × s_k) = ω × Σ m_k s_k = 0.  Kinetic energy (translational
+ rotational, I = 0.4 m r² for a solid sphere): before ½ m v² + ½ ωᵀ I_p ω,
I_p = 0.4 m R² 1; after, with the cross terms gone for the same reason,

    KE_after = ½ m v² + ½ ωᵀ I_family ω,
    I_family = Σ_k m_k [(0.4 r_k² + |s_k|²) 1 − s_k s_kᵀ]  (about c_com),
    ΔKE = KE_after − KE_before = ½ ωᵀ (I_family − I_p) ω,

which is zero for ω = 0 and otherwise of either sign: the family's inertia
differs from the parent's (overlapping fragments, fines removed, a
discrete size set).  The angular momentum about the centre of mass changes
likewise, ΔL = (I_family − I_p) ω.  The fines' share of the parent's
rotational energy is counted in ΔKE (the fines carry ½ m_f v² only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ReplacementKinematics:
    """Fragment velocities and the momentum/energy balance of one replacement (SI).

    ``velocities`` (N, 3) [m/s], ``angular_velocities`` (N, 3) [rad/s],
    ``momentum_before``/``momentum_after`` [kg m/s] (after = fragments +
    fines at v), ``kinetic_energy_before``/``kinetic_energy_after`` [J]
    (after = fragments' translational + rotational + fines' ½ m_f v²),
    ``kinetic_energy_change`` [J] = ½ ωᵀ(I_family − I_p)ω (closed form, not
    the difference of the two sums), ``fines_momentum`` [kg m/s].
    """

    velocities: np.ndarray
    angular_velocities: np.ndarray
    momentum_before: np.ndarray
    momentum_after: np.ndarray
    fines_momentum: np.ndarray
    kinetic_energy_before: float
    kinetic_energy_after: float
    kinetic_energy_change: float


def _vector(value, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite 3-vector, got {value!r}")
    return v


def family_inertia(offsets, masses, radii) -> np.ndarray:
    """Inertia tensor [kg m²] of solid spheres about their common centre of mass."""
    c = np.asarray(offsets, dtype=float)
    m = np.asarray(masses, dtype=float)
    r = np.asarray(radii, dtype=float)
    if m.size == 0:
        return np.zeros((3, 3))
    s = c - (m[:, None] * c).sum(axis=0) / m.sum()
    own = 0.4 * np.sum(m * r ** 2)
    return (own + np.sum(m * np.sum(s * s, axis=1))) * np.eye(3) - (m[:, None] * s).T @ s


def fragment_velocities(parent_velocity, parent_angular_velocity, parent_mass, parent_radius,
                        offsets, masses, radii, fines_mass) -> ReplacementKinematics:
    """Rigid-body velocities of the fragments and the balance of momentum and energy.

    ``parent_velocity`` v [m/s] and ``parent_angular_velocity`` ω [rad/s]
    (3-vectors), ``parent_mass`` m [kg], ``parent_radius`` R [m],
    ``offsets`` c_k (N, 3) [m] from the parent centre (after any rotation
    the engine applies), ``masses`` m_k [kg], ``radii`` r_k [m],
    ``fines_mass`` m_f [kg] (m = Σ m_k + m_f).  Formulas: module docstring.
    """
    v = _vector(parent_velocity, "parent_velocity")
    w = _vector(parent_angular_velocity, "parent_angular_velocity")
    c = np.asarray(offsets, dtype=float).reshape(-1, 3)
    m = np.asarray(masses, dtype=float).ravel()
    r = np.asarray(radii, dtype=float).ravel()
    if not (c.shape[0] == m.size == r.size):
        raise ValueError(f"offsets ({c.shape[0]}), masses ({m.size}) and radii ({r.size}) "
                         "must have the same length")
    if not (np.all(np.isfinite(c)) and np.all(m > 0) and np.all(r > 0)):
        raise ValueError("offsets must be finite, masses and radii > 0")
    M, R, mf = float(parent_mass), float(parent_radius), float(fines_mass)
    if not (M > 0 and R > 0 and mf >= 0):
        raise ValueError("parent_mass and parent_radius must be > 0, fines_mass ≥ 0")
    if m.size:
        s = c - (m[:, None] * c).sum(axis=0) / m.sum()
    else:
        s = c
    velocities = v + np.cross(w, s)
    angular = np.tile(w, (m.size, 1))
    fines_momentum = mf * v
    momentum_after = (m[:, None] * velocities).sum(axis=0) + fines_momentum
    parent_inertia = 0.4 * M * R ** 2
    ke_before = 0.5 * M * (v @ v) + 0.5 * parent_inertia * (w @ w)
    ke_after = (0.5 * np.sum(m * np.sum(velocities ** 2, axis=1))
                + 0.5 * np.sum(0.4 * m * r ** 2) * (w @ w) + 0.5 * mf * (v @ v))
    change = 0.5 * w @ (family_inertia(c, m, r) - parent_inertia * np.eye(3)) @ w
    return ReplacementKinematics(
        velocities=velocities, angular_velocities=angular, momentum_before=M * v,
        momentum_after=momentum_after, fines_momentum=fines_momentum,
        kinetic_energy_before=float(ke_before), kinetic_energy_after=float(ke_after),
        kinetic_energy_change=float(change))
