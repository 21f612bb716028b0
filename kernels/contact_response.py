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
def loading_work_increment(overlap, overlap_prev, normal_force, normal_force_prev):
    """Normal work done on the contact in one step while it loads (δ increasing) [J].

    dW = ½ (F_n + F_n,prev) (δ − δ_prev) for δ > δ_prev, else 0, with F_n
    the total normal force (elastic + damping) clipped at ≥ 0: the
    trapezoidal form of F_n dδ, second order in dt, whose sum over the
    loading phase of an elastic impact is the stored energy
    8/15 Y* √R* δ_max^(5/2) (Tavares 2022, Eq. 5 counterpart).
    """
    work = 0.0
    if overlap > overlap_prev:
        work = 0.5 * (ti.max(normal_force, 0.0) + ti.max(normal_force_prev, 0.0)) * (overlap - overlap_prev)
    return work
