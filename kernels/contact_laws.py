"""Hertz–Mindlin contact laws as Taichi functions (one ``@ti.func`` per law).

The law is LIGGGHTS-PUBLIC 3.8.0 ``pair_style gran model hertz tangential
history`` with its defaults (``benchmarks/settle/SPEC.md`` §2; ``docs/contact.md``).
Each function has a numpy twin of the same name and argument order in
:mod:`breakdem.contact.laws`, the oracle it is tested against
(``tests/contact/test_contact_laws.py``).  SI units: Pa, m, kg, N, s.

Particle–particle and particle–wall contacts call the same functions; a wall
enters with infinite radius and mass (R* = r, m* = m of the particle) and its
own velocity.
"""

import taichi as ti

# 2 √(5/6): the factor of the LIGGGHTS/Tsuji damping coefficient.
DAMPING_FACTOR = 1.8257418583505538


@ti.func
def hertz_normal_force(Y_eff, R_eff, overlap):
    """Elastic Hertz normal force k_n δ = 4/3 Y* √(R* δ) δ [N] (Hertz 1882; Johnson Eq. 4.22)."""
    return 4.0 / 3.0 * Y_eff * ti.sqrt(R_eff * overlap) * overlap


@ti.func
def hertz_normal_stiffness(Y_eff, R_eff, overlap):
    """Tangent normal stiffness S_n = 2 Y* √(R* δ) [N/m]."""
    return 2.0 * Y_eff * ti.sqrt(R_eff * overlap)


@ti.func
def mindlin_tangential_stiffness(G_eff, R_eff, overlap):
    """No-slip Mindlin tangential stiffness S_t = 8 G* √(R* δ) [N/m] (Mindlin 1949)."""
    return 8.0 * G_eff * ti.sqrt(R_eff * overlap)


@ti.func
def viscous_damping_coefficient(beta, stiffness, m_eff):
    """Damping coefficient γ = −2 √(5/6) β √(S m*) [N s/m], ≥ 0 for β ≤ 0 (Tsuji et al. 1992)."""
    return -DAMPING_FACTOR * beta * ti.sqrt(stiffness * m_eff)


@ti.func
def tangential_force_with_history(
    history, tangential_velocity, normal, dt, tangential_stiffness, tangential_damping, friction, normal_force
):
    """Mindlin tangential force with an elastic history and a Coulomb limit.

    Arguments, in order: ``history`` ξ [m] (vec3, the accumulated tangential
    displacement of the previous step), ``tangential_velocity`` v_t [m/s]
    (vec3, relative velocity of i's contact point over j's, in the tangent
    plane), ``normal`` e_n (unit vec3 from j to i), ``dt`` [s],
    ``tangential_stiffness`` k_t = S_t [N/m], ``tangential_damping`` γ_t
    [N s/m], ``friction`` μ, ``normal_force`` F_n [N] (signed total).

    Returns ``(F_t, ξ_new)``: the tangential force on i [N] and the new history.
    SPEC §2 / LIGGGHTS ``tangential_model_history.h``:
    ξ ← ξ + v_t dt, projected onto the tangent plane (magnitude not rescaled);
    F_t = −k_t ξ; if |F_t| > μ|F_n| the force is scaled to μ|F_n| and
    ξ ← −F_t/k_t (no damping in that step), else F_t ← F_t − γ_t v_t.
    """
    xi = history + tangential_velocity * dt
    xi -= xi.dot(normal) * normal
    force = -tangential_stiffness * xi
    magnitude = force.norm()
    limit = friction * ti.abs(normal_force)
    if magnitude > limit:
        force *= limit / magnitude
        xi = -force / tangential_stiffness
    else:
        force -= tangential_damping * tangential_velocity
    return force, xi


@ti.func
def rolling_resistance_torque(rolling_friction, R_eff, normal_force, relative_angular_velocity):
    """Constant directional rolling-resistance torque on i [N m].

    M_r = −μ_r R* |F_n| ω_rel/|ω_rel| with ω_rel = ω_i − ω_j: model "type A"
    of Ai, Chen, Rotter & Ooi (2011), Powder Technol. 206, 269–282, Eq. 11.
    Zero when μ_r = 0 or ω_rel = 0.
    """
    torque = ti.Vector([0.0, 0.0, 0.0])
    if rolling_friction > 0.0:  # (no square root for the pairs without rolling resistance)
        spin = relative_angular_velocity.norm()
        if spin > 0.0:
            torque = -rolling_friction * R_eff * ti.abs(normal_force) / spin * relative_angular_velocity
    return torque
