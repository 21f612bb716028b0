"""Triangle meshes and spheres as surfaces of the engine's wall bodies.

``Simulation.add_mesh`` and ``Simulation.add_sphere`` call :func:`add_mesh`
and :func:`add_sphere` here.

A mesh becomes K consecutive walls of kind ``MESH`` in the engine's wall
table, its *contact slots* (:mod:`breakdem.kernels.mesh_contacts`), all on
one body: fixed, prescribed velocity, or rigid with a mass moving under
gravity and the contact forces (a drop-weight striker).  The contact law,
the per-(wall, particle) history and loading work, and the sum of the forces
onto the body are the engine's, shared with the planes.

A sphere surface (a ball striker) is one wall of kind ``SPHERE``: the
exact sphere, so the contact has Hertz's R* = r R_s/(r + R_s), which a
triangulated ball (flat facets, R* = r) does not give.

Hooks in the engine (each a line or two): ``Simulation.add_mesh`` /
``add_sphere`` call :func:`add_mesh` / :func:`add_sphere`; the set-up calls
:func:`mesh_walls` and passes the result ``sim.M`` to
``compute_forces_and_advance`` (``wall_contact_forces`` branches on the wall
kinds ``MESH`` and ``SPHERE``); ``_raise_on_events`` calls
:func:`check_mesh_overflow`; ``breakdem.engine.views.contact_arrays`` appends
the contacts of :func:`mesh_contact_geometry` and ``breakdem.engine.views.energies`` takes R* of sphere
walls from :func:`wall_effective_radius`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from breakdem.engine.handles import CapacityError, Wall
from breakdem.geometry.mesh import TriangleMesh, as_mesh
from breakdem.kernels.field_group import shared
from breakdem.kernels.mesh_contacts import MESH, SPHERE, MeshWalls, mesh_slot_geometry

DEFAULT_CONTACTS_PER_PARTICLE = 3


@dataclass(frozen=True)
class MeshSurface:
    """Handle of a mesh surface: its contact-slot walls, its body and the mesh."""

    walls: tuple
    body: object
    mesh: TriangleMesh


def add_mesh(sim, path_or_mesh, material, *, velocity=None, body=None, kinematics=None, mass=None,
             free_axes=None, scale=1.0, translation=(0.0, 0.0, 0.0), contacts_per_particle=None):
    """Attach a triangle mesh to a body of ``sim``; returns a :class:`MeshSurface`.

    ``path_or_mesh``: a file meshio reads (STL, OBJ, ...), a
    :class:`~breakdem.geometry.mesh.TriangleMesh` or a ``meshio.Mesh``; ``scale``
    converts the file's length unit to metres, ``translation`` [m] places it.
    ``material`` a material id (``young_modulus=inf`` for a rigid wall).
    The body is ``body`` if given, else a new one of ``kinematics``
    ("fixed", "prescribed" with ``velocity`` [m/s], "rigid" with ``mass``
    [kg] and optional ``free_axes``); its ``position`` is the centre of the
    mesh's bounding box plus the body's displacement.
    ``contacts_per_particle`` (default 3) bounds the contacts one particle
    may have with this mesh at once: 1 is enough on a flat or convex
    surface, a concave corner of three faces needs 3; exceeding it stops the
    run with an error that names this setting.
    """

    sim.check_material(material)
    mesh = as_mesh(path_or_mesh, scale=scale, translation=translation)
    slots = DEFAULT_CONTACTS_PER_PARTICLE if contacts_per_particle is None else int(contacts_per_particle)
    if not 1 <= slots <= 16:
        raise ValueError(f"contacts_per_particle must lie in [1, 16], got {contacts_per_particle!r}")
    handle = sim.body_for(body, kinematics, velocity, mass, free_axes)
    displacement = np.asarray(sim.S.displacement[handle.index].to_numpy(), dtype=float)
    if np.any(displacement != 0.0):
        mesh = mesh.translated(-displacement)  # stored in the body frame (displacement zero)
    walls = [Wall(_new_wall(sim, MESH, handle, material), handle) for _ in range(slots)]
    info = sim.setup.bodies[handle.index]
    if not np.any(info.reference):
        lower, upper = mesh.bounds
        info.reference = 0.5 * (lower + upper)
    surfaces = sim.setup.mesh_surfaces
    surfaces.append((mesh, walls[0].index, slots))
    sim.setup.mesh_surfaces = surfaces
    _retire(sim, getattr(sim, "M", None))
    sim.M = None  # rebuilt (with the new mesh) at the next set-up
    sim.state.setup_pending = True
    return MeshSurface(tuple(walls), handle, mesh)


def _new_wall(sim, kind, handle, material):
    w = sim.S.n_walls[None]
    if w >= sim.S.max_walls:
        sim.grow_walls()
    S = sim.S
    S.wall_kind[w] = kind
    S.wall_body[w] = handle.index
    S.wall_material[w] = int(material)
    S.plane_point[w] = [0.0, 0.0, 0.0]
    S.plane_normal[w] = [0.0, 0.0, 0.0]
    S.n_walls[None] = w + 1
    sim.setup.wall_materials.append(int(material))
    return w


def add_sphere(sim, center, radius, material, *, velocity=None, body=None, kinematics=None, mass=None,
               free_axes=None):
    """Attach an exact sphere surface (centre [m], radius [m]) to a body; returns a ``Wall``.

    Particles outside the sphere are pushed out (Hertz sphere–sphere, R* =
    r R_s/(r + R_s)).  Body keywords as :func:`add_mesh`; the body's
    ``position`` is the sphere centre plus its displacement.
    """

    sim.check_material(material)
    center = np.asarray(center, dtype=float).reshape(-1)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise ValueError(f"add_sphere: center must be 3 finite numbers [m], got {center!r}")
    if not (np.isfinite(radius) and radius > 0.0):
        raise ValueError(f"add_sphere: radius must be a finite number > 0 m, got {radius!r}")
    handle = sim.body_for(body, kinematics, velocity, mass, free_axes)
    displacement = np.asarray(sim.S.displacement[handle.index].to_numpy(), dtype=float)
    w = _new_wall(sim, SPHERE, handle, material)
    info = sim.setup.bodies[handle.index]
    if not np.any(info.reference):
        info.reference = center.copy()
    spheres = sim.setup.sphere_surfaces
    spheres.append((w, center - displacement, float(radius)))
    sim.setup.sphere_surfaces = spheres
    _retire(sim, getattr(sim, "M", None))
    sim.M = None
    sim.state.setup_pending = True
    return Wall(w, handle)


def wall_effective_radius(sim, wall, particle_radius):
    """R* [m] of contacts of particles (radius (N,)) with walls (index (N,)): r, or r R_s/(r + R_s) on spheres."""
    R = np.asarray(particle_radius, dtype=float).copy()
    for w, _, R_s in sim.setup.sphere_surfaces:
        on = np.asarray(wall) == w
        R[on] = R[on] * R_s / (R[on] + R_s)
    return R


def mesh_walls(sim, reach):
    """The :class:`~breakdem.kernels.mesh_contacts.MeshWalls` of ``sim`` for particles up to ``reach`` [m].

    Re-made only when a surface was added or the largest radius grew (a new
    instance: compiled kernels keep the fields of the one they saw, so the
    old one is kept alive by ``sim.keep_alive``, never destroyed).
    """

    surfaces = sim.setup.mesh_surfaces
    spheres = sim.setup.sphere_surfaces
    current = getattr(sim, "M", None)
    if current is not None and current.num_meshes == len(surfaces) and current.num_spheres == len(spheres) \
            and (not surfaces or reach <= current.reach):
        return current
    _retire(sim, current)
    if not surfaces and not spheres:
        # one shared empty table per Taichi program, so that simulations without
        # meshes keep reusing the compiled kernels of the engine's container pool

        return shared("empty MeshWalls", MeshWalls)
    if not surfaces:
        return MeshWalls(spheres=spheres)
    meshes, first, slots = zip(*surfaces)
    # 5 % margin so a slightly larger fragment does not force a rebuild
    return MeshWalls(meshes, first, slots, reach=1.05 * float(reach), spheres=spheres)


def _retire(sim, tables):
    """Keep replaced surface tables alive for the life of ``sim`` (kernels compiled for them remain)."""
    if tables is not None:
        sim.keep_alive(tables)


def check_mesh_overflow(sim):
    """Raise ``CapacityError`` if a particle had more mesh contacts than its mesh has slots."""

    M = getattr(sim, "M", None)
    if M is not None and M.num_meshes and M.overflow[None]:
        raise CapacityError(
            "a particle touched a triangle mesh at more places than the mesh has contact slots; "
            "pass a larger contacts_per_particle to sim.add_mesh (now "
            f"{', '.join(str(s) for s in M.slots)})")


def mesh_contact_geometry(sim, n):
    """``(wall, particle, overlap [m], normal)`` of the mesh and sphere-surface contacts of the first
    ``n`` particles, for ``breakdem.engine.views.contact_arrays``; None without such surfaces."""
    M = getattr(sim, "M", None)
    if M is None or not (M.num_meshes or M.num_spheres):
        return None
    P, S = sim.P, sim.S
    # exactly the elements the kernel writes (on Vulkan the others would come back undefined)
    nw = S.n_walls[None]
    if not nw or not n:
        return None
    overlap = np.zeros((nw, n))
    normal = np.zeros((nw, n, 3))

    mesh_slot_geometry(M, P, S, sim.state.parity, n, overlap, normal)
    w_idx, p_idx = np.nonzero(overlap > 0.0)
    return w_idx, p_idx, overlap[w_idx, p_idx], normal[w_idx, p_idx]
