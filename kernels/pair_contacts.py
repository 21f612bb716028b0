"""Particle–particle contacts, gathered per particle over its neighbour row.

Every pair sits in both rows of the full list.  Which row evaluates it is
its slot's role (:mod:`pair_blocks`): an ``OWNER`` slot evaluates the pair
and adds the reaction to the partner's ``particles.pair_reaction``, a ``SKIP`` slot
leaves it to its owner, a ``BOTH`` slot evaluates it for its own particle
(the pair's other slot does the same).  Particle i starts from its reaction
sum and adds its own row in row order.  No float atomics: a CPU run is
bit-for-bit reproducible whatever the thread count and scheduling.  The
two sides of a pair compute exactly negated quantities (IEEE subtraction
and the cross product are antisymmetric), so a reaction is the partner's
own evaluation, Newton's third law holds, and both slots of a ``BOTH``
pair carry the same history (ξ and F_t negated).

**Sibling pairs (the δ0 ratchet).**  Fragments of one broken particle are
created overlapping (``breakdem.breakage.placement``).  A slot's
``initial_overlap`` δ0 [m] (0 for an ordinary pair; set by
``Simulation.add_sibling_overlaps``) shifts the law: the pair feels the
effective overlap δ_eff = max(δ − δ0, 0) in the Hertz–Mindlin forces, the
loading work and the stability ratio, and after each step
δ0 ← min(δ0, max(δ, 0)) — the rule of the numpy twin
``breakdem.breakage.placement.sibling_effective_overlap``.  So a pair
created with δ = δ0 exerts no force and stores no energy, siblings that
move apart never push, and siblings pressed together again repel from the
overlap they had reached.  While δ_eff = 0 the pair is out of contact for
the law (no normal or tangential force, history zero); the lever arm
c_i = r_i − δ/2 stays the geometric one.  δ and δ0 are the same in both
slots, so both sides still compute negated forces and update δ0 alike.
With δ0 = 0, δ − δ0 = δ exactly: ordinary contacts are unchanged bit for bit.
The step reads δ0 only in slots whose role carries ``SIBLING_FLAG``
(:mod:`pair_blocks`; set wherever a δ0 is written), so an ordinary packing
does not stream the array through every step.
"""

import taichi as ti

from .contact_response import contact_response, normal_work_increment
from .pair_blocks import OWNER, ROLE_MASK, SIBLING_FLAG


@ti.func
def pair_contact_forces(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    contact_table: ti.template(),
    control: ti.template(),
    i,
    parity,
    update_history,
    store_tangential_force,
):
    """Contact force and torque on particle i from its row; updates the row's history.

    Returns ``(force, torque, max_overlap_ratio, loading_work, normal_force_sum)``:
    the sums over i's contacts [N, N m], the largest δ_eff / min(r_i, r_j),
    i's share of the normal loading work done in this step [J] and
    Σ max(F_n, 0) over its contacts [N] (read by the breakage check,
    compiled out where nothing uses it): i's reaction sum (its flag cleared
    here), then its row in row order.  Must run in the order of
    :mod:`pair_blocks` (the rows of a block serially, in slot order: the
    reactions of i's pairs owned by earlier rows are then complete); writes
    the reaction sums of the partners of i's ``OWNER`` slots.

    ``store_tangential_force`` (0/1): write F_t into ``pair_list.tangential_force``
    (read by the host only: ``Simulation.contacts``).  The step passes 1 where
    it stores the particle forces too (the last step of a call, every step
    with breakage on), so the array is not streamed through in the other
    steps; an ended contact's F_t is zeroed in every step.
    """
    xi = particles.x[parity, i]
    vi = particles.vh[parity, i]
    wi = particles.wh[parity, i]
    ri = particles.radius[i]
    mi = particles.mass[i]
    mat_i = particles.material[i]
    force = ti.Vector([0.0, 0.0, 0.0])
    torque = ti.Vector([0.0, 0.0, 0.0])
    max_ratio = 0.0
    work_share = 0.0
    normal_sum = 0.0
    if particles.has_pair_reaction[i] == 1:  # (else pair_reaction[i] holds an old sum: not read)
        reaction = particles.pair_reaction[i]
        particles.has_pair_reaction[i] = 0
        force = ti.Vector([reaction[0], reaction[1], reaction[2]])
        torque = ti.Vector([reaction[3], reaction[4], reaction[5]])
        max_ratio = reaction[6]
        work_share = reaction[7]
        normal_sum = reaction[8]
    # the row's skipped slots (SKIP, after evaluated_end) are evaluated by their owner (pair_blocks)
    for s in range(grid.row_start[i], grid.evaluated_end[i]):
        role = pair_list.role[s] & ROLE_MASK
        sibling = pair_list.role[s] & SIBLING_FLAG  # (δ0 is read only where it may be nonzero)
        j = pair_list.partner[s]
        d = xi - particles.x[parity, j]
        rj = particles.radius[j]
        reach = ri + rj
        dist2 = d.dot(d)
        if dist2 < reach * reach:
            dist = ti.sqrt(dist2)
            normal = d / dist
            overlap = reach - dist
            initial = 0.0
            if sibling != 0:
                initial = pair_list.initial_overlap[s]
            effective = ti.max(overlap - initial, 0.0)  # δ_eff (module docstring)
            if effective > 0.0:
                mj = particles.mass[j]
                mat_j = particles.material[j]
                R_eff = ri * rj / (ri + rj)
                m_eff = mi * mj / (mi + mj)
                c_i = ri - 0.5 * overlap
                c_j = rj - 0.5 * overlap
                wj = particles.wh[parity, j]
                fn, ft, hist, tq, rolling = contact_response(
                    contact_table,
                    control,
                    mat_i,
                    mat_j,
                    R_eff,
                    m_eff,
                    effective,
                    normal,
                    vi - particles.vh[parity, j],
                    normal.cross(c_i * wi + c_j * wj),
                    wi - wj,
                    c_i,
                    pair_list.xi[s],
                )
                f_ij = fn * normal + ft
                ratio = effective / ti.min(ri, rj)
                force += f_ij
                torque += tq
                normal_sum += ti.max(fn, 0.0)
                max_ratio = ti.max(max_ratio, ratio)
                dW = 0.0
                if update_history == 1:
                    dW = normal_work_increment(
                        effective,
                        pair_list.delta_prev[s],
                        fn,
                        pair_list.normal_force_prev[s],
                        -(vi - particles.vh[parity, j]).dot(normal),
                        m_eff,
                        control.dt[None],
                    )
                    if dW != 0.0:  # (a contact at rest: no read-modify-write of W)
                        pair_list.work[s] = pair_list.work[s] + dW  # (not +=: on a field that is an atomic add)
                    work_share += contact_table.energy_share[mat_i, mat_j] * dW
                    pair_list.xi[s] = hist
                    pair_list.delta_prev[s] = effective
                    pair_list.normal_force_prev[s] = fn
                    if store_tangential_force == 1:  # (for the readers only: not in every step)
                        pair_list.tangential_force[s] = ft
                if role == OWNER:
                    # j's own evaluation, exactly: e_n, F_t and M_r change sign, c_j replaces c_i
                    torque_j = -c_j * normal.cross(ft) - rolling
                    contribution = ti.Vector(
                        [
                            -f_ij[0],
                            -f_ij[1],
                            -f_ij[2],
                            torque_j[0],
                            torque_j[1],
                            torque_j[2],
                            ratio,
                            contact_table.energy_share[mat_j, mat_i] * dW,
                            ti.max(fn, 0.0),
                        ]
                    )
                    if particles.has_pair_reaction[j] == 1:
                        r = particles.pair_reaction[j]
                        contribution = ti.Vector(
                            [
                                r[0] + contribution[0],
                                r[1] + contribution[1],
                                r[2] + contribution[2],
                                r[3] + contribution[3],
                                r[4] + contribution[4],
                                r[5] + contribution[5],
                                ti.max(r[6], ratio),
                                r[7] + contribution[7],
                                r[8] + contribution[8],
                            ]
                        )
                    else:
                        particles.has_pair_reaction[j] = 1  # the first term: written, not added (no read)
                    particles.pair_reaction[j] = contribution
            elif update_history == 1 and pair_list.delta_prev[s] != 0.0:
                # a sibling pair's effective contact ended: its law history restarts from zero
                pair_list.xi[s] = ti.Vector([0.0, 0.0, 0.0])
                pair_list.delta_prev[s] = 0.0
                pair_list.normal_force_prev[s] = 0.0
                pair_list.work[s] = 0.0
                pair_list.tangential_force[s] = ti.Vector([0.0, 0.0, 0.0])
            if update_history == 1 and overlap < initial:
                pair_list.initial_overlap[s] = overlap  # the ratchet δ0 ← min(δ0, δ), δ > 0 here (a store only
                #                                  when it moves: most contacts have δ0 = 0)
        elif update_history == 1:
            ended = pair_list.delta_prev[s] != 0.0
            if sibling != 0:
                ended = ended or pair_list.initial_overlap[s] != 0.0
            if ended:
                # the contact ended in this step: its history restarts from zero (SPEC §2), δ0 ← 0
                pair_list.xi[s] = ti.Vector([0.0, 0.0, 0.0])
                pair_list.delta_prev[s] = 0.0
                pair_list.normal_force_prev[s] = 0.0
                pair_list.work[s] = 0.0
                pair_list.tangential_force[s] = ti.Vector([0.0, 0.0, 0.0])
                if sibling != 0:
                    pair_list.initial_overlap[s] = 0.0
    return force, torque, max_ratio, work_share, normal_sum
