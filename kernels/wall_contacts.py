"""Particle–wall contacts: history per (wall, particle), reaction forces onto the bodies.

The contact law is the pair law of :mod:`contact_response` with R* = r
(planes, meshes) or r R_s/(r + R_s) (sphere surfaces) and the damping mass
m* = m for walls of fixed and prescribed bodies, m M/(M + f m) for walls of a
rigid body of mass M, f = Σ a_k n_k² its mobility along the contact normal
(a_k = 1 on its free axes): m M/(m + M) when free along n, m when locked
(``tests/engine/test_rigid_body_damping.py``).

The history arrays are indexed ``[w, i]`` (wall, particle slot) and follow
the particles through the rebuild sort (:func:`sort_wall_history`).  The
contact force of wall w on particle i is kept in ``force[w, i]`` so the
force on each body is a deterministic sum (fixed chunks of particles, then
the chunks in order) instead of float atomics.

**Far walls.**  Looping over every wall for every particle each step costs
as much as the pair contacts of a sparse bed (six planes of a box).  At each
neighbour rebuild :func:`mark_far_walls` sets bit w of ``far[i]`` when plane
w belongs to a *fixed* body and particle i's centre is farther than
r_i + skin from it (for the first 32 walls); the step then skips those
walls.  This is exact: until the next rebuild a particle moves at most
skin/2 (the rebuild criterion) and a fixed plane not at all, so it cannot
reach overlap > 0, and its history with that wall is zero.  Planes of moving
bodies, meshes and spheres are always evaluated.  ``far`` starts at 0
(nothing skipped), so a buffer that missed a rebuild is slow, never wrong.
"""

import taichi as ti

from .bodies import FIXED, PLANE, RIGID, body_of_contact
from .contact_response import contact_response, normal_work_increment
from .field_group import FieldGroup, real_type
from .mesh_contacts import MESH, SPHERE
from .schedule import loop_end

CHUNK = 256  # particles per partial sum of the body-force reduction
FAR_BITS = 32  # walls 0..31 can be marked far (one i32 mask per particle)

HISTORY_NAMES = ("xi", "delta_prev", "normal_force_prev", "work", "tangential_force", "force")


class WallContactHistory:
    def __init__(self, capacity: int, max_walls: int):
        self.capacity = int(capacity)
        self.max_walls = int(max_walls)
        self.n_chunks = (self.capacity + CHUNK - 1) // CHUNK
        real = real_type()
        g = self.group = FieldGroup()
        shape = (self.max_walls, self.capacity)
        g.vector(self, "xi", real, shape)
        g.scalar(self, "delta_prev", real, shape)
        g.scalar(self, "normal_force_prev", real, shape)
        g.scalar(self, "work", real, shape)
        g.vector(self, "tangential_force", real, shape)
        g.vector(self, "force", real, shape)  # total force of wall w on particle i [N]
        for name in self.vector_names:
            g.vector(self, "scratch_" + name, real, shape)
        for name in self.real_names:
            g.scalar(self, "scratch_" + name, real, shape)
        g.vector(self, "partial", real, (self.max_walls, self.n_chunks))
        g.scalar(self, "far", ti.i32, self.capacity)  # bit w: wall w out of reach until the next rebuild
        g.finalize()
        names = self.vector_names + self.real_names
        self.sorted_fields = tuple(getattr(self, n) for n in names)
        self.scratch_fields = tuple(getattr(self, "scratch_" + n) for n in names)

    vector_names = ("xi", "tangential_force", "force")
    real_names = ("delta_prev", "normal_force_prev", "work")


@ti.func
def wall_contact_forces(
    particles: ti.template(),
    walls: ti.template(),
    wall_history: ti.template(),
    contact_table: ti.template(),
    control: ti.template(),
    i,
    parity,
    update_history,
    surfaces: ti.template(),
    normal_sum_before,
):
    """Force and torque of all walls on particle i; returns them with max δ/r, i's loading work and
    ``normal_sum_before`` + Σ max(F_n, 0) over the walls [N] (wall order: with the pairs' sum
    before, the terms of :func:`kernels.breakage.total_normal_force`, whose pair part may be summed in
    another order, see :mod:`pair_blocks`)."""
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
    normal_sum = normal_sum_before
    far = wall_history.far[i]
    for w in range(walls.n_walls[None]):
        if w < FAR_BITS and (far >> w) & 1 == 1:
            continue
        b = body_of_contact(walls, particles, w, i)
        overlap = 0.0
        distance = 0.0
        normal = ti.Vector([0.0, 0.0, 1.0])
        R_eff = ri
        if walls.wall_kind[w] == PLANE:
            normal = walls.plane_normal[w]
            distance = (xi - walls.plane_point[w] - walls.displacement[b]).dot(normal)
            overlap = ri - distance
        elif walls.wall_kind[w] == MESH:
            # one contact slot of a triangle mesh (kernels/mesh_contacts.py), in the mesh's frame;
            # a mesh is two-sided, so no centre is "behind" it
            overlap, normal = surfaces.slot_contact(w, xi - walls.displacement[b], ri)
            distance = ri
        elif walls.wall_kind[w] == SPHERE:
            # an exact sphere surface (ball striker): Hertz R* = r R_s / (r + R_s)
            overlap, normal, R_eff = surfaces.sphere_contact(w, xi - walls.displacement[b], ri)
            distance = ri
        # a centre behind the surface is not a contact of this surface
        if overlap > 0.0 and distance > 0.0:
            mat_w = walls.wall_material[w]
            c_i = ri - 0.5 * overlap
            # damping mass m* (Tsuji): m against a fixed or prescribed wall (M infinite); against
            # a rigid body of mass M free along the axes a_k (0/1), whose acceleration along the
            # normal per unit normal force is f / M with f = Σ a_k n_k², m* = m M / (M + f m):
            # the reduced mass m M / (m + M) when free along n, m when n is locked
            m_eff = mi
            if walls.body_kind[b] == RIGID:
                M_b = walls.body_mass[b]
                mobility = (walls.body_free_axes[b] * normal * normal).sum()
                m_eff = mi * M_b / (M_b + mobility * mi)
            fn, ft, hist, tq, _ = contact_response(
                contact_table,
                control,
                mat_i,
                mat_w,
                R_eff,
                m_eff,
                overlap,
                normal,
                vi - walls.velocity_half[b],
                normal.cross(c_i * wi),
                wi,
                c_i,
                wall_history.xi[w, i],
            )
            wall_force = fn * normal + ft
            wall_history.force[w, i] = wall_force
            force += wall_force
            torque += tq
            normal_sum += ti.max(fn, 0.0)
            max_ratio = ti.max(max_ratio, overlap / ri)
            if update_history == 1:
                dW = normal_work_increment(
                    overlap,
                    wall_history.delta_prev[w, i],
                    fn,
                    wall_history.normal_force_prev[w, i],
                    -(vi - walls.velocity_half[b]).dot(normal),
                    m_eff,
                    control.dt[None],
                )
                wall_history.work[w, i] = wall_history.work[w, i] + dW  # (not +=: an atomic add)
                work_share += contact_table.energy_share[mat_i, mat_w] * dW
                wall_history.xi[w, i] = hist
                wall_history.delta_prev[w, i] = overlap
                wall_history.normal_force_prev[w, i] = fn
                wall_history.tangential_force[w, i] = ft
        elif wall_history.delta_prev[w, i] != 0.0 or update_history == 0:
            # the contact ended in this step (only then is there anything to reset)
            wall_history.force[w, i] = ti.Vector([0.0, 0.0, 0.0])
            if update_history == 1:
                wall_history.xi[w, i] = ti.Vector([0.0, 0.0, 0.0])
                wall_history.delta_prev[w, i] = 0.0
                wall_history.normal_force_prev[w, i] = 0.0
                wall_history.work[w, i] = 0.0
                wall_history.tangential_force[w, i] = ti.Vector([0.0, 0.0, 0.0])
    return force, torque, max_ratio, work_share, normal_sum


@ti.func
def sum_wall_forces_on_bodies(particles: ti.template(), walls: ti.template(), wall_history: ti.template()):
    """Body force = −Σ (wall forces on particles), in a fixed order (deterministic).

    Walls of one body: partial sums over fixed chunks of particles, then the
    chunks in order.  Per-cell walls (:mod:`bodies`): one pass over the
    particles in slot order, each force onto its own cell's body (serial:
    one add per particle; the particles of a cell are too few to chunk)."""
    n = particles.n_live[None]
    nw = walls.n_walls[None]
    for c, w in ti.ndrange(wall_history.n_chunks, wall_history.max_walls):
        total = ti.Vector([0.0, 0.0, 0.0])
        if w < nw and walls.wall_per_cell[w] == 0:
            for i in range(c * CHUNK, ti.min(n, (c + 1) * CHUNK)):
                total -= wall_history.force[w, i]
        wall_history.partial[w, c] = total
    ti.loop_config(serialize=True)
    for b in range(walls.n_bodies[None]):
        total = ti.Vector([0.0, 0.0, 0.0])
        for w in range(nw):
            if walls.wall_body[w] == b and walls.wall_per_cell[w] == 0:
                for c in range(wall_history.n_chunks):
                    total += wall_history.partial[w, c]
        walls.force[b] = total
    ti.loop_config(serialize=True)
    for w in range(nw):
        if walls.wall_per_cell[w] == 1:
            for i in range(n):
                b = body_of_contact(walls, particles, w, i)
                walls.force[b] -= wall_history.force[w, i]


@ti.kernel
def sort_wall_history(wall_history: ti.template(), walls: ti.template(), grid: ti.template(), n_before_sort: ti.i32):
    """Apply the rebuild's permutation (``grid.order``) to the per-(wall, particle) history."""
    nw = walls.n_walls[None]
    for w, a in ti.ndrange(loop_end(nw, walls.max_walls), loop_end(n_before_sort, wall_history.capacity)):
        if w < nw and a < n_before_sort:
            old = grid.order[a]
            for f, tmp in ti.static(zip(wall_history.sorted_fields, wall_history.scratch_fields)):
                tmp[w, a] = f[w, old]
    for w, a in ti.ndrange(loop_end(nw, walls.max_walls), loop_end(n_before_sort, wall_history.capacity)):
        if w < nw and a < n_before_sort:
            for f, tmp in ti.static(zip(wall_history.sorted_fields, wall_history.scratch_fields)):
                f[w, a] = tmp[w, a]


@ti.kernel
def mark_far_walls(
    particles: ti.template(), walls: ti.template(), wall_history: ti.template(), grid: ti.template(), parity: ti.i32
):
    """Set ``wall_history.far[i]`` at a rebuild: bit w for fixed planes w farther than r_i + skin [m] from x_i.

    The history of a marked (wall, particle) is zeroed (it is zero already
    unless a particle jumped by more than a skin in one step).
    """
    nw = ti.min(walls.n_walls[None], FAR_BITS)
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            xi = particles.x[parity, i]
            reach = particles.radius[i] + grid.skin[None]
            far = 0
            for w in range(nw):
                b = body_of_contact(walls, particles, w, i)
                if walls.wall_kind[w] == PLANE and walls.body_kind[b] == FIXED:
                    distance = (xi - walls.plane_point[w] - walls.displacement[b]).dot(walls.plane_normal[w])
                    if distance > reach:
                        far |= 1 << w
                    if distance > reach and (wall_history.delta_prev[w, i] != 0.0 or wall_history.force[w, i].any()):
                        # (a history is nonzero only while in contact: reading two values, not writing six)
                        wall_history.force[w, i] = ti.Vector([0.0, 0.0, 0.0])
                        wall_history.xi[w, i] = ti.Vector([0.0, 0.0, 0.0])
                        wall_history.tangential_force[w, i] = ti.Vector([0.0, 0.0, 0.0])
                        wall_history.delta_prev[w, i] = 0.0
                        wall_history.normal_force_prev[w, i] = 0.0
                        wall_history.work[w, i] = 0.0
            wall_history.far[i] = far


@ti.kernel
def sum_body_forces(particles: ti.template(), walls: ti.template(), wall_history: ti.template()):
    """The force on every body from the last force evaluation (read-out)."""
    sum_wall_forces_on_bodies(particles, walls, wall_history)
