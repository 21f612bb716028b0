"""One contact, evaluated: Hertz–Mindlin forces, torque and the normal loading work.

Shared by particle–particle (:mod:`pair_contacts`) and particle–wall
(:mod:`wall_contacts`) contacts, so both use the same law (SPEC §2).
"""

import taichi as ti

from .contact_laws import (
    hertz_normal_force,
    hertz_normal_stiffness,
    mindlin_tangential_stiffness,
    rolling_resistance_torque,
    tangential_force_with_history,
    viscous_damping_coefficient,
)


@ti.func
def contact_response(
    contact_table: ti.template(),
    control: ti.template(),
    material_i,
    material_j,
    R_eff,
    m_eff,
    overlap,
    normal,
    relative_velocity,
    spin_velocity,
    relative_angular_velocity,
    contact_radius_i,
    history,
):
    """Forces of one contact on body i.

    Inputs: pair table ``contact_table``, run control ``control`` (dt, force clip), the two
    material ids, R* [m], m* [kg], overlap δ > 0 [m], unit ``normal`` e_n
    from j to i, ``relative_velocity`` v_i − v_j [m/s], ``spin_velocity``
    e_n × (c_i ω_i + c_j ω_j) [m/s], ``relative_angular_velocity`` ω_i − ω_j
    [rad/s], contact radius c_i = r_i − δ/2 [m], tangential history ξ [m].

    Returns ``(F_n, F_t, ξ_new, τ_i, M_r)``: signed normal force [N] (along
    e_n), tangential force vector on i [N], new history, torque on i [N m]
    and its rolling-resistance part M_r [N m] (j's torque is
    −c_j e_n × F_t − M_r: :mod:`pair_contacts`).
    """
    Y = contact_table.youngs_modulus_eff[material_i, material_j]
    G = contact_table.shear_modulus_eff[material_i, material_j]
    beta = contact_table.damping_beta[material_i, material_j]
    normal_velocity = relative_velocity.dot(normal)
    normal_stiffness = hertz_normal_stiffness(Y, R_eff, overlap)
    normal_force = (
        hertz_normal_force(Y, R_eff, overlap)
        - viscous_damping_coefficient(beta, normal_stiffness, m_eff) * normal_velocity
    )
    if control.clip_normal_force[None] == 1:
        normal_force = ti.max(normal_force, 0.0)
    tangential_stiffness = mindlin_tangential_stiffness(G, R_eff, overlap)
    tangential_velocity = relative_velocity - normal_velocity * normal + spin_velocity
    tangential_force, history_new = tangential_force_with_history(
        history,
        tangential_velocity,
        normal,
        control.dt[None],
        tangential_stiffness,
        viscous_damping_coefficient(beta, tangential_stiffness, m_eff),
        contact_table.friction[material_i, material_j],
        normal_force,
    )
    rolling = rolling_resistance_torque(
        contact_table.rolling_friction[material_i, material_j], R_eff, normal_force, relative_angular_velocity
    )
    torque = -contact_radius_i * normal.cross(tangential_force) + rolling
    return normal_force, tangential_force, history_new, torque, rolling


@ti.func
def normal_work_increment(overlap, overlap_prev, normal_force, normal_force_prev, approach_rate, m_eff, dt):
    """Normal work done on the contact in one step [J]: > 0 while it loads, < 0 while it unloads.

    The kinetic energy the contact takes in the step, in the velocity-Verlet scheme the
    particles move by (kernels/integrate.py):

        dW = ½ (F_n + F_n,prev) Δδ − dt² (F_n² − F_n,prev²) / (8 m*)

    with F_n the total normal force (elastic + damping) clipped at ≥ 0 and Δδ = δ − δ_prev:
    for a contact whose particles feel only it this is exactly K(t) − K(t + dt), K = ½ m* u²
    at the full-step velocities, at every step, loading or unloading (the trapezoid alone
    differs by the second term, +0.4 % of an impact's work at 0.2 T_R at the peak; the term
    telescopes: the sum is the trapezoid less dt² F_n² / (8 m*) of the current step only).
    In the step in which the contact began (δ_prev = 0) Δδ is the whole drift dt·u, gap
    included: the scheme's kicks act over the whole step (δ alone would miss ½ F_n times the
    gap, 0.4-2.6 % of an impact's work at 0.2 T_R, by where in the step the contact began:
    the damping part of F_n is large at first touch).  ``approach_rate`` u = dδ/dt at the
    half-step velocities [m/s] (the ones the step's forces are evaluated with), ``m_eff`` m*
    [kg], ``dt`` [s].

    Signed, so that the sum over a stressing event is the work done on the particle (elastic
    energy stored and dissipated): a particle squeezed between two bodies (a drop weight's
    striker and anvil, a bed) takes load at one contact while the other gives some back, and
    summing only the loading steps of each contact would count that exchange again and again
    (+62 % of the striker's energy at 0.2 T_R in the drop weight).  The particle's loading
    work of an event is the largest value of its running sum (kernels/step.py), which for
    an isolated impact misses the kinetic energy of the sample nearest the peak:
    ½ m* u_k², |u_k| ≤ ½ dt F_max / m*.
    """
    force = ti.max(normal_force, 0.0)
    force_prev = ti.max(normal_force_prev, 0.0)
    travel = overlap - overlap_prev
    if overlap_prev == 0.0:
        travel = ti.max(dt * approach_rate, overlap)
    return 0.5 * (force + force_prev) * travel - dt * dt * (force * force - force_prev * force_prev) / (8.0 * m_eff)
