"""Particle–particle contacts, gathered per particle over its neighbour row.

Every pair sits in both rows of the full list and is evaluated from both
sides: particle i sums the forces on itself only, in the fixed order of its
row.  This costs two evaluations per pair but needs no float atomics, so a
CPU run is bit-for-bit reproducible whatever the thread count and
scheduling, and the same code runs on GPUs.  The two sides compute exactly
negated quantities (IEEE subtraction and the cross product are
antisymmetric), so Newton's third law holds to rounding and both slots
carry the same history.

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
"""

import taichi as ti

from .contact_response import contact_response, loading_work_increment


@ti.func
def pair_contact_forces(P: ti.template(), G: ti.template(), L: ti.template(), T: ti.template(),
                        C: ti.template(), i, parity, update_history):
    """Contact force and torque on particle i from its row; updates the row's history.

    Returns ``(force, torque, max_overlap_ratio, loading_work, normal_force_sum)``:
    the sums over i's contacts [N, N m], the largest δ_eff / min(r_i, r_j),
    i's share of the normal loading work done in this step [J] and
    Σ max(F_n, 0) over its contacts [N] (in row order; read by the breakage
    check, compiled out where nothing uses it).
    """
    xi = P.x[parity, i]
    vi = P.vh[parity, i]
    wi = P.wh[parity, i]
    ri = P.radius[i]
    mi = P.mass[i]
    mat_i = P.material[i]
    force = ti.Vector([0.0, 0.0, 0.0])
    torque = ti.Vector([0.0, 0.0, 0.0])
    max_ratio = 0.0
    work_share = 0.0
    normal_sum = 0.0
    for s in range(G.row_start[i], G.row_start[i + 1]):
        j = L.partner[s]
        d = xi - P.x[parity, j]
        rj = P.radius[j]
        reach = ri + rj
        dist2 = d.dot(d)
        if dist2 < reach * reach:
            dist = ti.sqrt(dist2)
            normal = d / dist
            overlap = reach - dist
            initial = L.initial_overlap[s]
            effective = ti.max(overlap - initial, 0.0)  # δ_eff (module docstring)
            if effective > 0.0:
                mj = P.mass[j]
                mat_j = P.material[j]
                R_eff = ri * rj / (ri + rj)
                m_eff = mi * mj / (mi + mj)
                c_i = ri - 0.5 * overlap
                c_j = rj - 0.5 * overlap
                wj = P.wh[parity, j]
                fn, ft, hist, tq = contact_response(T, C, mat_i, mat_j, R_eff, m_eff, effective, normal,
                                                    vi - P.vh[parity, j], normal.cross(c_i * wi + c_j * wj),
                                                    wi - wj, c_i, L.xi[s])
                force += fn * normal + ft
                torque += tq
                normal_sum += ti.max(fn, 0.0)
                max_ratio = ti.max(max_ratio, effective / ti.min(ri, rj))
                if update_history == 1:
                    dW = loading_work_increment(effective, L.delta_prev[s], fn, L.normal_force_prev[s])
                    L.work[s] += dW
                    work_share += T.energy_share[mat_i, mat_j] * dW
                    L.xi[s] = hist
                    L.delta_prev[s] = effective
                    L.normal_force_prev[s] = fn
                    L.tangential_force[s] = ft
            elif update_history == 1 and L.delta_prev[s] != 0.0:
                # a sibling pair's effective contact ended: its law history restarts from zero
                L.xi[s] = ti.Vector([0.0, 0.0, 0.0])
                L.delta_prev[s] = 0.0
                L.normal_force_prev[s] = 0.0
                L.work[s] = 0.0
                L.tangential_force[s] = ti.Vector([0.0, 0.0, 0.0])
            if update_history == 1 and overlap < initial:
                L.initial_overlap[s] = overlap  # the ratchet δ0 ← min(δ0, δ), δ > 0 here (a store only
                #                                  when it moves: most contacts have δ0 = 0)
        elif update_history == 1 and (L.delta_prev[s] != 0.0 or L.initial_overlap[s] != 0.0):
            # the contact ended in this step: its history restarts from zero (SPEC §2), δ0 ← 0
            L.xi[s] = ti.Vector([0.0, 0.0, 0.0])
            L.delta_prev[s] = 0.0
            L.normal_force_prev[s] = 0.0
            L.work[s] = 0.0
            L.tangential_force[s] = ti.Vector([0.0, 0.0, 0.0])
            L.initial_overlap[s] = 0.0
    return force, torque, max_ratio, work_share, normal_sum
