"""Particle–triangle-mesh contacts (broad phase, contact slots) and sphere surfaces.

A mesh attached to a body is registered in the engine's wall table as K
consecutive walls of kind ``MESH`` ("contact slots", K =
``contacts_per_particle``, default 3).  Slot k of a mesh gives, for particle
i, the k-th contact of i with that mesh accepted by the local-minimum rule
(one contact per shared edge or vertex, :mod:`breakdem.geometry.mesh`), in ascending
order of the owning triangle.  Everything downstream of the geometry is the
engine's plane code unchanged: the same contact law
(:func:`contact_response`), the per-(wall, particle) tangential history and
loading work, and the deterministic sum of the forces onto the body.

History: the tangential spring ξ lives per (particle, slot).  Over a flat or
convex patch a particle has one contact, always in slot 0, so its history
survives rolling from one triangle onto the next (face → edge → face).  In a
concave region with several contacts the slots are assigned in triangle
order, so history can swap between the contacts of one particle when that
order changes (a known limitation; more contacts than K set ``overflow``).

Broad phase: one uniform grid per mesh in the mesh's own frame (a body only
translates, so the grid is built once on the host when :class:`MeshWalls` is made);
a triangle is listed in every cell its bounding box, grown by the largest
particle radius ``reach``, overlaps, so the cell of a particle centre lists
every triangle it can touch.  It is separate from the particle cell grid
(whose cells follow the particle sizes, not the triangles).

Sphere surfaces (kind ``SPHERE``): a body surface that is an exact sphere
of radius R_s (a ball striker), so that the contact is Hertz's sphere–sphere
contact with R* = r R_s/(r + R_s).  A triangulated ball only gives contacts
with flat facets (R* = r): for a 25 mm ball on a 14.45 mm particle the
normal stiffness 2 Y* √(R* δ) would be 26 % too high at a given overlap.
"""

import numpy as np
import taichi as ti

from .field_group import FieldGroup, real_type, write
from .schedule import loop_end
from .triangle_contacts import TriangleMeshFields, even, padded

MESH = 1  # wall kinds (``bodies.PLANE`` = 0)
SPHERE = 2
MAX_GRID_CELLS = 1 << 21  # per mesh; the cell size grows to respect it


class MeshWalls:
    """The non-plane surfaces of a simulation: meshes (triangles, topology, broad-phase
    grids, wall slots) and spheres.

    ``meshes`` list of :class:`breakdem.geometry.mesh.TriangleMesh`; ``first_walls``
    the engine wall index of each mesh's slot 0; ``slots`` K per mesh;
    ``reach`` [m] the largest particle radius the broad phase must serve.
    ``spheres`` list of (wall index, centre (3,) in the body frame [m],
    radius [m]).  Empty lists give a placeholder (kernels compile, no
    surface is tested).
    Immutable once made: kernels compiled for one instance keep its fields,
    so a change (a new mesh, a larger reach) means a new instance.  A plain
    class (not ``ti.data_oriented``, like the engine's containers): it is a
    template argument keyed by identity, without per-launch attribute
    wrapping.
    """

    def __init__(self, meshes=(), first_walls=(), slots=(), reach=0.0, spheres=()):
        self.meshes = list(meshes)
        self.first_walls = list(first_walls)
        self.slots = list(slots)
        self.spheres = list(spheres)
        self.num_meshes = len(self.meshes)
        self.num_spheres = len(self.spheres)
        self.reach = float(reach)
        self.triangles = TriangleMeshFields(self.meshes) if self.num_meshes else None
        host = self._host_tables()
        # fields in one FieldsBuilder tree, 0-d ones in Taichi's default tree (the engine's
        # FieldGroup): fields created one by one after a kernel ran were seen to alias on Vulkan
        real = real_type()
        g = self.group = FieldGroup()
        g.vector(self, "sphere_center", real, host["sphere_center"].shape[0])
        g.vector(self, "grid_origin", real, host["grid_origin"].shape[0])
        g.scalar(self, "sphere_radius", real, host["sphere_radius"].shape[0])
        g.scalar(self, "grid_cell", real, host["grid_cell"].shape[0])
        g.vector(self, "grid_dims", ti.i32, host["grid_dims"].shape[0])
        for name in ("sphere_wall", "mesh_first_wall", "mesh_slots", "grid_base", "cell_start", "cell_triangles"):
            g.scalar(self, name, ti.i32, host[name].shape[0])
        for name in ("n_meshes", "n_spheres", "overflow"):
            g.scalar(self, name, ti.i32, ())
        g.finalize()
        write(self, host)
        self.n_meshes[None] = self.num_meshes
        self.n_spheres[None] = self.num_spheres
        self.overflow[None] = 0

    def _host_tables(self):
        """numpy arrays of every table (each at least one row, so placeholders compile)."""
        # even row counts: every i32 table then has an even number of elements (on
        # Vulkan, Taichi 1.7.4, a tree whose i32 fields hold an odd number of elements
        # in all corrupts its f64 fields; see triangle_contacts.even)
        ns = nm = even(max(1, self.num_spheres, self.num_meshes))
        host = dict(
            sphere_wall=np.full(ns, -1, np.int32),
            sphere_center=np.zeros((ns, 3)),
            sphere_radius=np.ones(ns),
            mesh_first_wall=np.full(nm, -1, np.int32),
            mesh_slots=np.zeros(nm, np.int32),
            grid_origin=np.zeros((nm, 3)),
            grid_cell=np.ones(nm),
            grid_dims=np.ones((nm, 3), np.int32),
            grid_base=np.zeros(nm, np.int32),
            cell_start=np.zeros(2, np.int32),
            cell_triangles=np.zeros(2, np.int32),
        )
        for k, (wall, center, radius) in enumerate(self.spheres):
            host["sphere_wall"][k] = int(wall)
            host["sphere_center"][k] = np.asarray(center, dtype=float)
            host["sphere_radius"][k] = float(radius)
        for m in range(self.num_meshes):
            host["mesh_first_wall"][m] = int(self.first_walls[m])
            host["mesh_slots"][m] = int(self.slots[m])
        if self.num_meshes:
            self._build_grids(self.reach, host)
        return {name: padded(values) for name, values in host.items()}

    def _build_grids(self, reach, host):
        """Broad-phase grids for particles of radius ≤ ``reach`` [m] (host, numpy) into ``host``."""
        starts, entries, base = [np.zeros(1, np.int64)], [], 0
        offsets = self.triangles.triangle_offsets if self.num_meshes else [0]
        for m, mesh in enumerate(self.meshes):
            corners = mesh.triangle_vertices
            low = corners.min(axis=1) - reach
            high = corners.max(axis=1) + reach
            origin = low.min(axis=0)
            extent = high.max(axis=0) - origin
            mean_edge = float(np.mean(np.linalg.norm(corners[:, 1] - corners[:, 0], axis=1)))
            cell = max(2.0 * reach, mean_edge, 1e-12)
            while np.prod(np.floor(extent / cell) + 1) > MAX_GRID_CELLS:
                cell *= 1.5
            dims = (np.floor(extent / cell) + 1).astype(np.int64)
            lo_cell = np.clip(np.floor((low - origin) / cell).astype(np.int64), 0, dims - 1)
            hi_cell = np.clip(np.floor((high - origin) / cell).astype(np.int64), 0, dims - 1)
            cell_ids, tri_ids = [], []
            for t in range(mesh.num_triangles):
                ranges = [np.arange(lo_cell[t, k], hi_cell[t, k] + 1) for k in range(3)]
                ix, iy, iz = np.meshgrid(*ranges, indexing="ij")
                linear = (ix * dims[1] + iy) * dims[2] + iz
                cell_ids.append(linear.ravel())
                tri_ids.append(np.full(linear.size, t + offsets[m]))
            cell_ids = np.concatenate(cell_ids)
            tri_ids = np.concatenate(tri_ids)
            order = np.lexsort((tri_ids, cell_ids))  # ascending triangles within a cell
            counts = np.bincount(cell_ids, minlength=int(np.prod(dims)))
            starts.append(np.cumsum(counts) + starts[-1][-1])
            entries.append(tri_ids[order])
            host["grid_origin"][m] = origin
            host["grid_cell"][m] = cell
            host["grid_dims"][m] = dims
            host["grid_base"][m] = base
            base += int(np.prod(dims))
        host["cell_start"] = padded(np.concatenate(starts).astype(np.int32))
        host["cell_triangles"] = padded(np.concatenate(entries).astype(np.int32))

    @ti.func
    def slot_of_wall(self, w):
        """(mesh, slot) of engine wall w (−1, −1 if w is no mesh slot)."""
        mesh = -1
        slot = -1
        for m in range(self.n_meshes[None]):
            first = self.mesh_first_wall[m]
            if w >= first and w < first + self.mesh_slots[m]:
                mesh = m
                slot = w - first
        return mesh, slot

    @ti.func
    def slot_contact(self, w, center, radius):
        """Contact of slot wall w with a sphere at ``center`` (mesh frame) [m] of ``radius`` [m].

        Returns ``(overlap, normal)``: the k-th accepted contact (k the slot
        of w) of the sphere with w's mesh, δ > 0 and the unit normal mesh →
        sphere; δ = 0 if there is none.  Sets ``overflow`` when the sphere
        has more accepted contacts with the mesh than the mesh has slots.
        """
        overlap = 0.0
        normal = ti.Vector([0.0, 0.0, 1.0])
        m, slot = self.slot_of_wall(w)
        if ti.static(self.num_meshes > 0):
            if m >= 0:
                h = self.grid_cell[m]
                dims = self.grid_dims[m]
                cell = ti.floor((center - self.grid_origin[m]) / h, ti.i32)
                if (cell >= 0).all() and (cell < dims).all():
                    linear = self.grid_base[m] + (cell[0] * dims[1] + cell[1]) * dims[2] + cell[2]
                    found = 0
                    for k in range(self.cell_start[linear], self.cell_start[linear + 1]):
                        t = self.cell_triangles[k]
                        # cheap rejection first: a sphere farther than its radius from the
                        # triangle's plane cannot touch the triangle
                        height = (center - self.triangles.corners[t, 0]).dot(self.triangles.normals[t])
                        if ti.abs(height) < radius:
                            o, n, q, feature = self.triangles.contact(center, radius, t)
                            if o > 0.0:
                                if self.triangles.accepts_contact(center, t, feature):
                                    if found == slot:
                                        overlap = o
                                        normal = n
                                    found += 1
                    if found > self.mesh_slots[m]:
                        self.overflow[None] = 1
        return overlap, normal

    @ti.func
    def sphere_contact(self, w, center, radius):
        """Contact of sphere-surface wall w with a particle at ``center`` (body frame) [m].

        Returns ``(overlap, normal, R_eff)``: δ = r + R_s − |x − c| [m]
        (δ ≤ 0: none), unit normal from the surface's centre c to the
        particle, and R* = r R_s/(r + R_s) [m] (Hertz sphere–sphere).
        """
        overlap = 0.0
        normal = ti.Vector([0.0, 0.0, 1.0])
        R_eff = radius
        if ti.static(self.num_spheres > 0):
            for k in range(self.n_spheres[None]):
                if self.sphere_wall[k] == w:
                    offset = center - self.sphere_center[k]
                    distance = offset.norm()
                    R_s = self.sphere_radius[k]
                    overlap = radius + R_s - distance
                    if distance > 0.0:
                        normal = offset / distance
                    R_eff = radius * R_s / (radius + R_s)
        return overlap, normal, R_eff


@ti.kernel
def mesh_slot_geometry(
    surfaces: ti.template(),
    particles: ti.template(),
    walls: ti.template(),
    parity: ti.i32,
    n: ti.i32,
    overlap: ti.types.ndarray(),
    normal: ti.types.ndarray(),
):
    """Read-out: overlap [m] and unit normal of every (mesh-slot or sphere wall, particle) at ``parity``.

    Inputs: surfaces ``surfaces`` (:class:`MeshWalls`), the engine's particles ``particles``
    and walls ``walls``, the parity slot and particle count ``n``; outputs
    ``overlap`` (walls, n) and ``normal`` (walls, n, 3), of shape (``walls.n_walls``, n)
    at least; ``overlap`` is 0 where a wall is not a mesh slot or sphere.
    """
    nw = walls.n_walls[None]
    for w, i in ti.ndrange(loop_end(nw, walls.max_walls), loop_end(n, particles.capacity)):
        if w < nw and i < n:
            overlap[w, i] = 0.0
            local = particles.x[parity, i] - walls.displacement[walls.wall_body[w]]
            o = 0.0
            nv = ti.Vector([0.0, 0.0, 1.0])
            if walls.wall_kind[w] == MESH:
                o, nv = surfaces.slot_contact(w, local, particles.radius[i])
            elif walls.wall_kind[w] == SPHERE:
                o, nv, R_eff = surfaces.sphere_contact(w, local, particles.radius[i])
            if walls.wall_kind[w] == MESH or walls.wall_kind[w] == SPHERE:
                overlap[w, i] = o
            # every element is written: a write-only ndarray is not copied to the device (Vulkan),
            # so an element left alone comes back holding whatever that device buffer held
            for k in ti.static(range(3)):
                normal[w, i, k] = nv[k]
