"""Host-side (numpy) views of the engine state: particles, contacts, energies.

These copy the device fields once and compute in numpy, in a fixed order,
so they are deterministic and cost nothing while the engine steps.  The
contacts are picked out of the Verlet list on the device
(:mod:`kernels.contact_views`), so that only active contacts are copied.
"""

from __future__ import annotations

import numpy as np

from breakdem.engine.surfaces import (
    mesh_contact_geometry,
    wall_effective_radius,  # R* of sphere surfaces
)
from breakdem.kernels import contact_views as views
from breakdem.kernels.contact_views import gather_wall_slots
from breakdem.kernels.field_group import read, read_one

# Simulation.particles() keys and the particle fields they come from
PARTICLE_KEYS = (("velocity", "v"), ("angular_velocity", "w"), ("radius", "radius"), ("mass", "mass"),
                 ("material", "material"), ("force", "force"), ("torque", "torque"),
                 ("normal_work_loading", "normal_work_loading"), ("normal_work_net", "normal_work_net"),
                 ("fracture_energy", "fracture_energy"),
                 ("damage", "damage"), ("generation", "generation"), ("parent_id", "parent_id"),
                 ("family", "family"), ("cell", "cell"))


def _live(sim, *names):
    """``(n, alive, arrays)``: the slots in use, which of them are live, and the particle fields
    ``names`` (copied in one transfer, :func:`breakdem.kernels.field_group.read`)."""
    n = sim.P.n_live[None]
    arrays = read(sim.P, "alive", *names, rows=n)
    return n, arrays["alive"][:n] == 1, arrays


def particle_arrays(sim):
    """Live particles (see ``Simulation.particles``), copied from the device in one transfer."""
    n, alive, arrays = _live(sim, "id", "x", *(name for _, name in PARTICLE_KEYS))
    out = {"id": arrays["id"][:n][alive].astype(np.int64),
           "position": arrays["x"][sim.state.parity, :n][alive]}
    for key, name in PARTICLE_KEYS:
        out[key] = arrays[name][:n][alive]
    return out


def contact_arrays(sim):
    """Active contacts of the last step, each pair once (pairs whose spheres overlap, δ > 0).

    Keys: i, j (index into the arrays of ``particles()``; a wall is
    j = −1 − wall index), overlap [m] (the effective overlap δ_eff =
    max(δ − δ0, 0) the contact law sees), initial_overlap δ0 [m] (of a
    sibling pair, ``Simulation.add_sibling_overlaps``; 0 for every other
    contact; after a step the geometric overlap is overlap + initial_overlap),
    normal (unit, from j to i),
    normal_force [N] (signed), tangential_force [N] (vec3, on i), work [J]
    (normal loading work of the contact since it formed), tangential_history ξ [m],
    normal_work_loading_i, normal_work_loading_j [J] (its split by the
    compliance shares).

    Between a change of the particles (``add_particles``, ``remove_particles``,
    breakage) and the next step's set-up the Verlet list is that of the last
    step: contacts of removed particles are left out, and particles added since
    have no particle–particle contacts yet.
    """

    P, G, L, S = sim.P, sim.G, sim.L, sim.S
    n = P.n_live[None]
    particles = read(P, "material", "alive", rows=n)
    mat = particles["material"][:n]
    share = sim.setup.host_tables["energy_share"]
    # pairs: found and copied out on the device (kernels/contact_views.py), only the active slots travel
    listed = min(n, int(G.built_n_live[None])) if sim.state.setup_pending else n   # rows the list has
    start = read_one(G, "row_start")[: listed + 1]
    # both kernels run even with nothing to copy (arrays of at least one entry), so that their
    # first use, at the first contact of a run, is not a compilation in the middle of it
    total = int(start[-1])
    overlap, row = np.zeros(max(total, 1)), np.zeros(max(total, 1), np.int32)
    views.pair_overlaps(P, G, L, sim.state.parity, listed, overlap, row)
    overlap, row = overlap[:total], row[:total]
    slots = np.nonzero(overlap > 0.0)[0]
    k = len(slots)
    room = max(k, 1)
    i, j, normal = np.zeros(room, np.int32), np.zeros(room, np.int32), np.zeros((room, 3))
    normal_force, tangential_force, work = np.zeros(room), np.zeros((room, 3)), np.zeros(room)
    history, initial = np.zeros((room, 3)), np.zeros(room)
    i[:k] = row[slots]
    slot = np.zeros(room, np.int32)
    slot[:k] = slots
    views.gather_pair_slots(P, L, sim.state.parity, k, slot, i, j, normal, normal_force, tangential_force, work,
                            history, initial)
    i, j, normal, normal_force, tangential_force, work, history, initial = (
        a[:k] for a in (i, j, normal, normal_force, tangential_force, work, history, initial))
    parts = {"i": i, "j": j, "overlap": np.maximum(overlap[slots] - initial, 0.0), "normal": normal,
             "normal_force": normal_force, "tangential_force": tangential_force, "work": work,
             "tangential_history": history,
             "normal_work_loading_i": share[mat[i], mat[j]] * work,
             "normal_work_loading_j": share[mat[j], mat[i]] * work}
    # planes, then mesh and sphere surfaces: geometry per kind, history through one gather
    nw = S.n_walls[None]
    if nw and n:
        overlap_w = np.zeros((nw, n))
        views.plane_overlaps(P, S, sim.state.parity, n, overlap_w)
        w_idx, p_idx = np.nonzero(overlap_w > 0.0)
        normal_w = read_one(S, "plane_normal")[:nw][w_idx]
        plane_parts = _wall_contact_parts(sim, w_idx, p_idx, overlap_w[w_idx, p_idx], normal_w, mat, share)
        parts = _append(parts, plane_parts)
    mesh = mesh_contact_geometry(sim, n)
    if mesh is not None:
        parts = _append(parts, _wall_contact_parts(sim, *mesh, mat, share))
    parts["initial_overlap"] = np.concatenate([initial, np.zeros(len(parts["i"]) - len(initial))])
    parts["i"] = parts["i"].astype(np.int64)
    parts["j"] = parts["j"].astype(np.int64)
    alive = particles["alive"][:n] == 1
    if not np.all(alive):   # only between a removal and the set-up: index into the live particles
        index = np.cumsum(alive) - 1
        on = alive[parts["i"]] & ((parts["j"] < 0) | alive[np.maximum(parts["j"], 0)])
        parts = {k: v[on] for k, v in parts.items()}
        parts["i"] = index[parts["i"]]
        parts["j"] = np.where(parts["j"] < 0, parts["j"], index[np.maximum(parts["j"], 0)])
    return parts


def _wall_contact_parts(sim, wall, particle, overlap, normal, mat, share):
    """The (wall ``wall[k]``, particle ``particle[k]``) contacts of :func:`contact_arrays`, given their
    overlap [m] and unit normal; their history is copied from the device."""

    m = len(wall)
    # launched with nothing to copy too (arrays of at least one entry), so that its first use, at
    # the first wall contact of a run, is not a compilation in the middle of it
    room = max(m, 1)
    slots = np.zeros((2, room), np.int32)
    slots[0, :m], slots[1, :m] = wall, particle
    normal_force, tangential_force, work, history = (np.zeros(room), np.zeros((room, 3)), np.zeros(room),
                                                     np.zeros((room, 3)))
    gather_wall_slots(sim.H, m, slots[0], slots[1], normal_force, tangential_force, work, history)
    normal_force, tangential_force, work, history = (a[:m] for a in (normal_force, tangential_force, work, history))
    wall, particle = slots[0, :m], slots[1, :m]
    wmat = read_one(sim.S, "wall_material")
    return {"i": particle, "j": -1 - wall, "overlap": overlap, "normal": normal, "normal_force": normal_force,
            "tangential_force": tangential_force, "work": work, "tangential_history": history,
            "normal_work_loading_i": share[mat[particle], wmat[wall]] * work,
            "normal_work_loading_j": share[wmat[wall], mat[particle]] * work}


def _append(parts, more):
    return {key: np.concatenate([parts[key], more[key]]) for key in parts}


def energies(sim):
    """Kinetic, gravitational and elastic energies [J] of the current state."""
    n, alive, arrays = _live(sim, "mass", "inertia", "v", "w", "x")
    m, inertia = arrays["mass"][:n], arrays["inertia"][:n]
    v, w = arrays["v"][:n], arrays["w"][:n]
    x = arrays["x"][sim.state.parity, :n]
    out = {"kinetic_translational": float(np.sum((0.5 * m * np.sum(v * v, axis=1))[alive])),
           "kinetic_rotational": float(np.sum((0.5 * inertia * np.sum(w * w, axis=1))[alive])),
           "gravitational_potential": float(np.sum((-m * (x @ sim.gravity))[alive]))}
    elastic_n = elastic_t = 0.0
    if not sim.state.setup_pending and n:
        _, normal, tangential = contact_elastic_energies(sim)
        elastic_n, elastic_t = float(np.sum(normal)), float(np.sum(tangential))
    out["elastic_normal"] = elastic_n
    out["elastic_tangential"] = elastic_t
    out["total"] = sum(out.values())
    return out


def contact_elastic_energies(sim):
    """``(contacts, normal, tangential)``: :func:`contact_arrays` and the elastic energy [J] each
    contact stores, normal 8/15 Y* √R* δ_eff^(5/2) and tangential ½ k_t |ξ|² (a synchronised
    state: not while a set-up is pending)."""
    n, _, arrays = _live(sim, "radius", "material")
    c = contact_arrays(sim)
    if not n or not len(c["i"]):
        empty = np.zeros(len(c["i"]))
        return c, empty, empty
    Y = sim.setup.host_tables["youngs_modulus_eff"]
    Gs = sim.setup.host_tables["shear_modulus_eff"]
    r, mat = arrays["radius"][:n], arrays["material"][:n]
    is_wall = c["j"] < 0
    wmat = read_one(sim.S, "wall_material")[:sim.S.n_walls[None]]
    wall_index = np.where(is_wall, -1 - c["j"], 0)
    # a scene without walls has an empty wall table: nothing to look up
    wall_material = wmat[wall_index] if len(wmat) else np.zeros_like(wall_index)
    mj = np.where(is_wall, wall_material, mat[np.where(is_wall, 0, c["j"])])
    rj = np.where(is_wall, np.inf, r[np.where(is_wall, 0, c["j"])])
    ri = r[c["i"]]
    R = np.where(is_wall, ri, ri * np.where(is_wall, 1.0, rj) / (ri + np.where(is_wall, 1.0, rj)))
    R = np.where(is_wall, wall_effective_radius(sim, -1 - c["j"], ri), R)
    y = Y[mat[c["i"]], mj]
    delta = c["overlap"]  # δ_eff: a sibling pair stores energy only beyond its δ0
    normal = 8.0 / 15.0 * y * np.sqrt(R) * delta ** 2.5
    kt = 8.0 * Gs[mat[c["i"]], mj] * np.sqrt(R * delta)
    # the elastic part of F_t is −k_t ξ: the spring stores ½ k_t |ξ|²
    xi = c["tangential_history"]
    tangential = 0.5 * kt * np.sum(xi * xi, axis=1)
    return c, normal, tangential

