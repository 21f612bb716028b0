"""Analytical references for single contacts: Hertz impact, Rayleigh time, rigid-body oblique impact.

These are the closed-form lines the DEM engine is verified against
(``docs/contact.md``; Chung & Ooi 2011, Granular Matter 13,
643–656, doi:10.1007/s10035-011-0277-0).  ``simulate_sphere_plane_impact``
is the second kind of reference: the LIGGGHTS contact law of SPEC §2
integrated for one sphere on a plane in plain numpy, step by step as the
engine does it, so an engine run can be compared with the same law
without the engine's data structures.

SI units throughout.  Angles in radians, measured from the plane normal
(θ = 0 is a head-on impact).  Spin is given "in the rolling sense":
positive when the sphere turns the way it would roll along its tangential
velocity (Chung & Ooi plot it negative with their axes).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import beta as beta_function

from breakdem.contact import laws as contact_laws

# Moment of inertia of a solid sphere, I = 2/5 m R²; 1 + m R²/I = 7/2.
_INERTIA_FACTOR = 0.4
_ROLLING_FACTOR = 1.0 + 1.0 / _INERTIA_FACTOR   # 3.5

# t_c = (2 ∫_0^1 dx / √(1 − x^(5/2))) δ_max / v0 = (4/5) B(2/5, 1/2) δ_max / v0 = 2.9432 δ_max / v0
HERTZ_CONTACT_TIME_FACTOR = 0.8 * float(beta_function(0.4, 0.5))


# --------------------------------------------------------------------------
# elastic Hertz impact (docs/contact.md, "Closed-form references"; Johnson 1985, §11.4)
# --------------------------------------------------------------------------

def hertz_max_overlap(Y_eff, R_eff, m_eff, impact_speed):
    """Peak overlap of an elastic Hertz impact, δ_max = (15 m* v0² / (16 Y* √R*))^(2/5) [m].

    From ½ m* v0² = (8/15) Y* √R* δ_max^(5/2).
    """
    return (15.0 * m_eff * impact_speed ** 2 / (16.0 * Y_eff * np.sqrt(R_eff))) ** 0.4


def hertz_max_force(Y_eff, R_eff, m_eff, impact_speed):
    """Peak force of an elastic Hertz impact, F_max = 4/3 Y* √R* δ_max^(3/2) [N]."""
    return contact_laws.hertz_normal_force(Y_eff, R_eff, hertz_max_overlap(Y_eff, R_eff, m_eff, impact_speed))


def hertz_contact_time(Y_eff, R_eff, m_eff, impact_speed):
    """Duration of an elastic Hertz impact, t_c = 2.9432 δ_max / v0 = 2.8683 (m*²/(R* Y*² v0))^(1/5) [s]."""
    return HERTZ_CONTACT_TIME_FACTOR * hertz_max_overlap(Y_eff, R_eff, m_eff, impact_speed) / impact_speed


def rayleigh_time(radius, density, shear_modulus, poisson_ratio):
    """Rayleigh-wave time T_R = π R √(ρ/G) / (0.1631 ν + 0.8766) [s].

    The time a Rayleigh wave takes across a sphere of radius R (the
    LIGGGHTS ``fix check/timestep/gran`` form); DEM steps are a fraction of it.
    """
    return math.pi * radius * np.sqrt(density / shear_modulus) / (0.1631 * poisson_ratio + 0.8766)


# --------------------------------------------------------------------------
# rigid-body oblique impact of a solid sphere on a plane, Coulomb friction
# (Chung & Ooi 2011, test 4; Maw, Barber & Fawcett 1976 for the regimes)
# --------------------------------------------------------------------------

def gross_sliding_threshold(friction, restitution):
    """tan θ above which the contact slides for the whole impact: 3.5 μ (1 + e).

    A sphere without initial spin slides throughout when its tangential
    speed is larger than the speed the friction impulse μ(1+e) m v_n can
    remove from the contact point, (1 + m R²/I) μ (1+e) v_n = 3.5 μ(1+e) v_n.
    """
    return _ROLLING_FACTOR * friction * (1.0 + restitution)


def oblique_tangential_restitution(incidence_angle, friction, restitution):
    """Rigid-body tangential restitution of the centre, e_t = v_t'/v_t, for a sphere without spin.

    Gross sliding (tan θ > 3.5 μ(1+e)): e_t = 1 − μ (1+e) cot θ, exact for
    Coulomb friction whatever the contact compliance.  Otherwise the rigid
    sphere leaves rolling (contact-point velocity 0): e_t = 1 − 1/3.5 = 5/7.
    With tangential compliance (Mindlin) the contact point may reverse
    (Maw et al. 1976), so in that regime 5/7 is the rigid-body line only.
    """
    theta = np.asarray(incidence_angle, dtype=float)
    sliding = 1.0 - friction * (1.0 + restitution) / np.tan(theta)
    rolling = 1.0 - 1.0 / _ROLLING_FACTOR
    result = np.where(np.tan(theta) > gross_sliding_threshold(friction, restitution), sliding, rolling)
    return result if result.ndim else float(result)


def oblique_rebound_spin(incidence_angle, impact_speed, radius, friction, restitution):
    """Rigid-body rebound angular velocity [rad/s] in the rolling sense, for a sphere without spin.

    Gross sliding: ω' = 2.5 μ (1+e) v cos θ / R (Chung & Ooi write it
    −2.5 μ(1+e) v cos θ / R with their axes).  Otherwise rolling:
    ω' R = v_t' = (5/7) v sin θ.
    """
    theta = np.asarray(incidence_angle, dtype=float)
    sliding = friction * (1.0 + restitution) * impact_speed * np.cos(theta) / (_INERTIA_FACTOR * radius)
    rolling = (1.0 - 1.0 / _ROLLING_FACTOR) * impact_speed * np.sin(theta) / radius
    result = np.where(np.tan(theta) > gross_sliding_threshold(friction, restitution), sliding, rolling)
    return result if result.ndim else float(result)


def no_slip_contact_velocity_ratio(stiffness_ratio, beta=0.0):
    """Contact-point tangential velocity ratio v_c'/v_c of a sphere on a plane in the no-slip limit θ → 0.

    At near-normal incidence the tangential force never
    reaches μ F_n and the contact point is a tangential oscillator of mass
    m/3.5 on the Mindlin spring S_t = κ S_n (κ = ``stiffness_ratio`` =
    S_t/S_n = 4 G*/Y*), switched on and off by the Hertz normal impact
    (Maw, Barber & Fawcett 1976, the Ψ1 → 0 end of their curves).  With
    the damping of the law (ratio β on both springs), in the units of
    ``breakdem.contact.restitution`` (u the contact-point displacement over
    v_c δ0/v0):

        x'' = −x^(3/2) − √5|β| x^(1/4) x',
        u'' = −3.5 (3/2 κ x^(1/2) u + 2√(5/6)|β| √(3/2 κ) x^(1/4) u'),

    from x = u = 0, x' = u' = 1 to separation; returns u'(end).  The
    tangential restitution of the centre is then 1 − (1 − ratio)/3.5.
    A rigid rolling exit would be 0; values near +1 mean the spring gave
    the slip back almost fully, negative values a reversal.
    """
    kappa = float(stiffness_ratio)
    beta = float(beta)
    if not kappa > 0.0:
        raise ValueError(f"stiffness_ratio must be > 0, got {stiffness_ratio}")
    if not beta <= 0.0:
        raise ValueError(f"damping ratio beta must be <= 0, got {beta}")
    normal_damping = math.sqrt(5.0) * abs(beta)
    tangential_damping = 2.0 * math.sqrt(5.0 / 6.0) * abs(beta) * math.sqrt(1.5 * kappa)

    def rhs(_tau, y):
        x = max(y[0], 0.0)
        return [y[1], -x ** 1.5 - normal_damping * x ** 0.25 * y[1],
                y[3], -_ROLLING_FACTOR * (1.5 * kappa * math.sqrt(x) * y[2] + tangential_damping * x ** 0.25 * y[3])]

    def separation(_tau, y):
        return y[0]

    separation.terminal = True
    separation.direction = -1
    solution = solve_ivp(rhs, (0.0, 100.0), [0.0, 1.0, 0.0, 1.0], method="DOP853", rtol=1e-11, atol=1e-13,
                         events=separation)
    if solution.status != 1:
        raise RuntimeError(f"no separation (beta = {beta})")
    return float(solution.y[3, -1])


def tangential_restitution_from_contact_ratio(contact_velocity_ratio):
    """Centre tangential restitution v_t'/v_t = 1 − (1 − v_c'/v_c)/3.5 of a solid sphere without initial spin.

    Angular momentum about the contact point is conserved (the contact
    force acts there), so I Δω = R m Δv_t and Δv_c = 3.5 Δv_t.
    """
    return 1.0 - (1.0 - np.asarray(contact_velocity_ratio, dtype=float)) / _ROLLING_FACTOR


def spin_slip_ratio(normal_speed, radius, initial_spin, friction, restitution):
    """Chung & Ooi test 6 abscissa, 3.5 μ (1+e) v_n / (R ω0): the friction impulse over the slip to remove."""
    return _ROLLING_FACTOR * friction * (1.0 + restitution) * normal_speed / (radius * initial_spin)


def spin_tangential_restitution(slip_ratio):
    """Rigid-body tangential restitution at the contact point, v_c'/v_c, of a spinning sphere dropped on a plane.

    A sphere with spin ω0 and no tangential velocity hits the plane: the
    contact point slides at v_c = R ω0.  With X = 3.5 μ(1+e) v_n/(R ω0)
    (``spin_slip_ratio``) it slides throughout for X < 1 and leaves with
    v_c'/v_c = 1 − X; for X ≥ 1 it stops sliding and leaves rolling
    (v_c' = 0).  Chung & Ooi 2011, test 6.
    """
    x = np.asarray(slip_ratio, dtype=float)
    result = np.where(x < 1.0, 1.0 - x, 0.0)
    return result if result.ndim else float(result)


# --------------------------------------------------------------------------
# numerical reference: one sphere on a plane with the LIGGGHTS law, in numpy
# --------------------------------------------------------------------------

class SpherePlaneImpact(NamedTuple):
    """Outcome of ``simulate_sphere_plane_impact`` (full-step velocities after the contact ends)."""

    velocity: np.ndarray            # (3,) m/s
    angular_velocity: np.ndarray    # (3,) rad/s
    contact_time: float             # s, from the first to the last step with overlap > 0
    max_overlap: float              # m
    max_normal_force: float         # N
    min_normal_force: float         # N (negative: attraction at the end, unclipped law)
    steps: int


def simulate_sphere_plane_impact(radius, density, young_modulus, poisson_ratio, restitution, friction,
                                 velocity, angular_velocity=(0.0, 0.0, 0.0), dt=None, dt_fraction=0.02,
                                 plane_young_modulus=math.inf, plane_poisson_ratio=0.25,
                                 clipped=False, beta=None, max_steps=10_000_000):
    """Integrate one sphere hitting the plane z = 0 (normal +z, fixed) with the SPEC §2 law.

    The sphere starts just touching the plane (centre at z = R) with
    ``velocity`` (its z component < 0) and ``angular_velocity``; there is no
    gravity.  Velocity Verlet as LIGGGHTS ``fix nve/sphere``: half kick,
    drift, forces from the new positions and the half-step velocities,
    half kick.  The normal force is Hertz with the viscous damping of
    ``contact_laws`` (``beta`` defaults to the LIGGGHTS value from
    ``restitution``), not clipped unless ``clipped``; the tangential force
    is the LIGGGHTS ``tangential history`` model with Coulomb limit.
    ``dt`` defaults to ``dt_fraction`` × the elastic Hertz contact time.
    """
    velocity = np.array(velocity, dtype=float)
    angular_velocity = np.array(angular_velocity, dtype=float)
    mass = 4.0 / 3.0 * math.pi * radius ** 3 * density
    inertia = _INERTIA_FACTOR * mass * radius ** 2
    pair = (young_modulus, poisson_ratio, plane_young_modulus, plane_poisson_ratio)
    Y_eff = contact_laws.effective_youngs_modulus(*pair)
    G_eff = contact_laws.effective_shear_modulus(*pair)
    R_eff, m_eff = radius, mass   # a fixed plane: infinite radius and mass
    if beta is None:
        beta = contact_laws.damping_beta_from_restitution(restitution)
    approach_speed = -velocity[2]
    if not approach_speed > 0.0:
        raise ValueError(f"velocity[2] must be < 0 (towards the plane), got {velocity[2]}")
    if dt is None:
        dt = dt_fraction * hertz_contact_time(Y_eff, R_eff, m_eff, approach_speed)
    normal = np.array([0.0, 0.0, 1.0])

    position = np.array([0.0, 0.0, radius])
    history = np.zeros(3)
    force = np.zeros(3)
    torque = np.zeros(3)
    contact_steps = 0
    max_overlap = 0.0
    max_force = 0.0
    min_force = 0.0
    for step in range(1, max_steps + 1):
        velocity += 0.5 * dt * force / mass
        angular_velocity += 0.5 * dt * torque / inertia
        position += dt * velocity
        overlap = radius - position[2]
        if overlap > 0.0:
            contact_steps += 1
            normal_force, tangential_force, history = _sphere_plane_contact(
                overlap, velocity, angular_velocity, history, normal, radius, Y_eff, G_eff, R_eff, m_eff,
                beta, friction, dt, clipped)
            force = normal_force * normal + tangential_force
            # torque on the sphere: lever arm −c n to the contact point, c = R − δ/2
            torque = -(radius - 0.5 * overlap) * np.cross(normal, tangential_force)
            max_overlap = max(max_overlap, overlap)
            max_force = max(max_force, normal_force)
            min_force = min(min_force, normal_force)
        else:
            history[:] = 0.0
            force[:] = 0.0
            torque[:] = 0.0
        velocity += 0.5 * dt * force / mass
        angular_velocity += 0.5 * dt * torque / inertia
        if contact_steps and overlap <= 0.0:
            return SpherePlaneImpact(velocity.copy(), angular_velocity.copy(), contact_steps * dt,
                                     max_overlap, max_force, min_force, step)
    raise RuntimeError(f"the sphere was still in contact after {max_steps} steps")


def _sphere_plane_contact(overlap, velocity, angular_velocity, history, normal, radius,
                          Y_eff, G_eff, R_eff, m_eff, beta, friction, dt, clipped):
    """Normal force (scalar), tangential force (3,) and updated history for one sphere–plane contact (SPEC §2)."""
    normal_stiffness = contact_laws.hertz_normal_stiffness(Y_eff, R_eff, overlap)
    tangential_stiffness = contact_laws.mindlin_tangential_stiffness(G_eff, R_eff, overlap)
    normal_damping = contact_laws.viscous_damping_coefficient(beta, normal_stiffness, m_eff)
    tangential_damping = contact_laws.viscous_damping_coefficient(beta, tangential_stiffness, m_eff)
    normal_speed = float(velocity @ normal)
    normal_force = contact_laws.hertz_normal_force(Y_eff, R_eff, overlap) - normal_damping * normal_speed
    if clipped:
        normal_force = max(normal_force, 0.0)
    contact_radius = radius - 0.5 * overlap
    slip_velocity = velocity - normal_speed * normal + np.cross(normal, contact_radius * angular_velocity)
    tangential_force, history = contact_laws.tangential_force_with_history(
        history, slip_velocity, normal, dt, tangential_stiffness, tangential_damping, friction, normal_force)
    return float(normal_force), tangential_force, history
