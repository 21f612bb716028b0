"""Read-out of the active contacts for the host (``breakdem.engine.views.contact_arrays``).

The contact table of a run is a subset of the list: at N = 64 000 in the
settled bed of the benchmark, half of the 458 000 list slots hold a pair
seen from its smaller index (i < j) and 145 000 of those overlap, in a list
allocated for 1 024 000 slots.  Copying every list field to numpy to pick
them out cost ~0.1 s a call; these kernels find the active contacts where
the list lives and copy out only those slots (0.03–0.04 s).  The geometry is
computed with the expressions of the step (:mod:`pair_contacts`,
:mod:`wall_contacts`), on the positions of the parity slot given.

Outputs are numpy arrays (``ti.types.ndarray``) allocated by the caller, of
exactly the shape the kernel writes in full: Taichi does not copy an array
that a kernel only writes to the device (Vulkan), so an element it leaves
alone comes back holding whatever that device buffer last held.
"""

import taichi as ti

from .bodies import PLANE, body_of_contact
from .schedule import loop_end


@ti.kernel
def pair_overlaps(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    parity: ti.i32,
    listed: ti.i32,
    overlap: ti.types.ndarray(),
    row: ti.types.ndarray(),
):
    """``overlap[s]`` = r_i + r_j − |x_i − x_j| [m] of every list slot s of the rows i < ``listed``
    whose partner j > i (each pair once), and 0 for the slots of pairs seen from j < i;
    ``row[s]`` = i, the particle whose row holds slot s.

    A pair is in contact where ``overlap[s] > 0`` (the geometric overlap; a
    sibling pair's δ0 is not subtracted here).
    """
    for i in range(loop_end(listed, particles.capacity)):
        if i < listed:
            xi = particles.x[parity, i]
            ri = particles.radius[i]
            for s in range(grid.row_start[i], grid.row_start[i + 1]):
                j = pair_list.partner[s]
                value = 0.0
                if i < j:
                    value = ri + particles.radius[j] - (xi - particles.x[parity, j]).norm()
                overlap[s] = value
                row[s] = i


@ti.kernel
def gather_pair_slots(
    particles: ti.template(),
    pair_list: ti.template(),
    parity: ti.i32,
    count: ti.i32,
    slot: ti.types.ndarray(),
    row: ti.types.ndarray(),
    partner: ti.types.ndarray(),
    normal: ti.types.ndarray(),
    normal_force: ti.types.ndarray(),
    tangential_force: ti.types.ndarray(),
    work: ti.types.ndarray(),
    xi: ti.types.ndarray(),
    initial_overlap: ti.types.ndarray(),
):
    """Copy the state of the list slots ``slot[k]`` (of row ``row[k]``), k < ``count``, into the k-th
    output entries.

    ``partner`` (index j), ``normal`` (unit, from j to i; (k, 3)), ``normal_force`` [N]
    (signed), ``tangential_force`` [N] on i (k, 3), ``work`` [J] (normal loading work),
    ``xi`` tangential history ξ [m] (k, 3), ``initial_overlap`` sibling δ0 [m].
    """
    for k in range(loop_end(count, pair_list.list_capacity)):
        if k < count:
            s, i = slot[k], row[k]
            j = pair_list.partner[s]
            d = particles.x[parity, i] - particles.x[parity, j]
            n = d / d.norm()
            partner[k] = j
            normal_force[k] = pair_list.normal_force_prev[s]
            work[k] = pair_list.work[s]
            initial_overlap[k] = pair_list.initial_overlap[s]
            for c in ti.static(range(3)):
                normal[k, c] = n[c]
                tangential_force[k, c] = pair_list.tangential_force[s][c]
                xi[k, c] = pair_list.xi[s][c]


@ti.kernel
def plane_overlaps(
    particles: ti.template(), walls: ti.template(), parity: ti.i32, n: ti.i32, overlap: ti.types.ndarray()
):
    """``overlap[w, i]`` = r_i − d [m] where particle i's centre lies at distance d > 0 in front of
    plane w (as in :func:`wall_contacts.wall_contact_forces`), else 0; 0 for walls that are no plane."""
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            xi = particles.x[parity, i]
            for w in range(walls.n_walls[None]):
                value = 0.0
                if walls.wall_kind[w] == PLANE:
                    b = body_of_contact(walls, particles, w, i)
                    distance = (xi - walls.plane_point[w] - walls.displacement[b]).dot(
                        walls.plane_normal[w]
                    )
                    if distance > 0.0:
                        value = ti.max(particles.radius[i] - distance, 0.0)
                overlap[w, i] = value


@ti.kernel
def gather_wall_slots(
    wall_history: ti.template(),
    count: ti.i32,
    wall: ti.types.ndarray(),
    particle: ti.types.ndarray(),
    normal_force: ti.types.ndarray(),
    tangential_force: ti.types.ndarray(),
    work: ti.types.ndarray(),
    xi: ti.types.ndarray(),
):
    """Copy the history of the (wall ``wall[k]``, particle ``particle[k]``) contacts, k < ``count``, into
    the k-th output entries (the wall counterparts of :func:`gather_pair_slots`; the arrays may be
    longer than ``count``)."""
    for k in range(loop_end(count, wall_history.capacity * wall_history.max_walls)):
        if k < count:
            w, i = wall[k], particle[k]
            normal_force[k] = wall_history.normal_force_prev[w, i]
            work[k] = wall_history.work[w, i]
            for c in ti.static(range(3)):
                tangential_force[k, c] = wall_history.tangential_force[w, i][c]
                xi[k, c] = wall_history.xi[w, i][c]
