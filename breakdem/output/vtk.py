"""VTK snapshots through meshio (XML ``.vtu``): particles as points, walls as surfaces.

Particles are points (one ``vertex`` cell each) with point-data arrays named
with their units, as ParaView shows them: ``radius_m``, ``diameter_m`` (for
the Glyph filter's scale-by-array with a unit sphere of diameter 1),
``velocity_m_s``, ``angular_velocity_rad_s``, ``fracture_energy_J_kg``,
``damage``, ``generation``, ``parent_id``, ``family``, ``material``, ``id``.

Walls are finite surfaces: an infinite plane is drawn as its intersection
with the domain box (a convex polygon of 3 to 6 corners, a quad for an
axis-aligned plane), the anvil, striker face and target as squares of their
given size, meshes as their triangles.  Every surface carries the cell-data
array ``body`` (its index in the scene's geometry list).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import meshio
import numpy as np

from breakdem.output.atomic import atomic_path

# name in the particle dict given by the simulation -> (VTK array name, default when absent)
PARTICLE_ARRAYS = {
    "radius": ("radius_m", None),
    "velocity": ("velocity_m_s", 0.0),
    "angular_velocity": ("angular_velocity_rad_s", 0.0),
    "fracture_energy": ("fracture_energy_J_kg", np.nan),   # NaN: not sampled (breakage off)
    "damage": ("damage", 0.0),
    "generation": ("generation", 0),
    "parent_id": ("parent_id", -1),
    "family": ("family", 0),
    "cell": ("cell", 0),     # the test of a campaign (isolation cell)
    "material": ("material", 0),
    "id": ("id", None),
    "mass": ("mass_kg", np.nan),
}
VECTOR_ARRAYS = {"velocity", "angular_velocity"}
INTEGER_ARRAYS = {"generation", "parent_id", "family", "cell", "material", "id"}


def particle_mesh(particles: dict) -> meshio.Mesh:
    """A meshio Mesh of the particles (dict of numpy arrays, SI: position, radius, id, ...)."""
    position = np.asarray(particles["position"], dtype=np.float64).reshape(-1, 3)
    n = len(position)
    point_data = {}
    for key, (vtk_name, default) in PARTICLE_ARRAYS.items():
        if key in particles and particles[key] is not None:
            values = np.asarray(particles[key])
        elif default is None:
            raise KeyError(f"particle snapshot needs the array {key!r}")
        else:
            shape = (n, 3) if key in VECTOR_ARRAYS else (n,)
            values = np.full(shape, default)
        dtype = np.int64 if key in INTEGER_ARRAYS else np.float64
        values = values.astype(dtype).reshape((n, 3) if key in VECTOR_ARRAYS else (n,))
        point_data[vtk_name] = values
    point_data["diameter_m"] = 2.0 * point_data["radius_m"]
    cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
    return meshio.Mesh(position, cells, point_data=point_data)


@dataclass
class Surface:
    """A polygonal surface of one body: corner points and cells ([(cell type, index array)])."""

    body: int
    points: np.ndarray
    cells: list = field(default_factory=list)


def square(center, normal, size: float, body: int) -> Surface:
    """A square of side ``size`` centred at ``center`` in the plane of ``normal``."""
    return squares(np.reshape(center, (1, 3)), normal, size, body)


def squares(centers, normal, size: float, body: int) -> Surface:
    """Squares of side ``size`` centred at ``centers`` (K, 3) [m], all in planes of ``normal``: one
    surface of K quads (a campaign's anvils or strikers)."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    u, v = _tangent_basis(normal)
    h = 0.5 * size
    offsets = np.array([h * (su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    corners = (centers[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
    quads = np.arange(4 * len(centers), dtype=np.int64).reshape(-1, 4)
    return Surface(body, corners, [("quad", quads)])


def plane_in_box(point, normal, lower, upper, body: int) -> Surface | None:
    """The polygon where the plane (point, normal) cuts the box [lower, upper]; None if it misses.

    The corners are the intersections of the plane with the box's 12 edges,
    ordered by angle around their centroid (the section of a box by a plane
    is convex).
    """
    point, normal = np.asarray(point, float), np.asarray(normal, float)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    corners = np.array(list(itertools.product(*zip(lower, upper))))   # the 8 box corners
    signed = (corners - point) @ normal
    found = []
    for a, b in itertools.combinations(range(8), 2):
        if np.count_nonzero(corners[a] != corners[b]) != 1:
            continue   # not an edge
        sa, sb = signed[a], signed[b]
        if sa == 0.0:
            found.append(corners[a])
        if sa * sb < 0.0:
            found.append(corners[a] + sa / (sa - sb) * (corners[b] - corners[a]))
    if len(found) < 3:
        return None
    pts = np.unique(np.round(np.array(found), 14), axis=0)
    if len(pts) < 3:
        return None
    centroid = pts.mean(axis=0)
    u, v = _tangent_basis(normal)
    angles = np.arctan2((pts - centroid) @ v, (pts - centroid) @ u)
    pts = pts[np.argsort(angles)]
    kind = "quad" if len(pts) == 4 else ("triangle" if len(pts) == 3 else "polygon")
    return Surface(body, pts, [(kind, np.arange(len(pts)).reshape(1, -1))])


def box_faces(lower, upper, body: int) -> Surface:
    """The six faces of an axis-aligned box as quads."""
    corners = np.array(list(itertools.product(*zip(lower, upper))), dtype=np.float64)
    # corner index = 4 ix + 2 iy + iz
    faces = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
    return Surface(body, corners, [("quad", faces)])


def mesh_surface(points, triangles, body: int) -> Surface:
    return Surface(body, np.asarray(points, float), [("triangle", np.asarray(triangles, np.int64))])


def surfaces_mesh(surfaces: list[Surface]) -> meshio.Mesh:
    """One meshio Mesh of several surfaces, with cell data ``body``."""
    points, cells, body = [], [], []
    offset = 0
    for surface in surfaces:
        points.append(surface.points)
        for kind, index in surface.cells:
            cells.append((kind, np.asarray(index, np.int64) + offset))
            body.append(np.full(len(index), surface.body, dtype=np.int64))
        offset += len(surface.points)
    if not points:
        return meshio.Mesh(np.zeros((0, 3)), [])
    return meshio.Mesh(np.concatenate(points), cells, cell_data={"body": body})


# Meshes of at least this many points are written zlib-compressed: about 45 % smaller files of
# particle data, at 7-9 times the writing time (64 000 particles: 8.2 MB in 0.43 s against
# 15 MB in 0.05 s); a smaller file is written as plain binary (16 particles: 5.4 KB in 0.7 ms,
# 1.3 ms compressed)
COMPRESSED_FROM_POINTS = 1024


def write_vtu(path, mesh: meshio.Mesh, durable=True) -> None:
    """Write ``mesh`` as XML ``.vtu`` (binary; zlib-compressed from COMPRESSED_FROM_POINTS points)
    atomically (``durable``: :func:`breakdem.output.atomic.atomic_path`)."""
    compression = "zlib" if len(mesh.points) >= COMPRESSED_FROM_POINTS else None
    with atomic_path(path, durable) as tmp:
        meshio.write(tmp, mesh, file_format="vtu", binary=True, compression=compression)


def read_vtu(path) -> meshio.Mesh:
    """A ``.vtu`` file this module wrote, as a meshio Mesh."""
    return meshio.read(path, file_format="vtu")


def same_mesh(a: meshio.Mesh, b: meshio.Mesh) -> bool:
    """Whether two meshes hold the same points, cells and point and cell data (values; a snapshot
    that equals the series' last one is not written again, :class:`breakdem.output.writer.RunOutput`)."""
    if not np.array_equal(a.points, b.points) or len(a.cells) != len(b.cells):
        return False
    if any(x.type != y.type or not np.array_equal(x.data, y.data) for x, y in zip(a.cells, b.cells)):
        return False
    if a.point_data.keys() != b.point_data.keys() or a.cell_data.keys() != b.cell_data.keys():
        return False
    if not all(np.array_equal(a.point_data[k], b.point_data[k]) for k in a.point_data):
        return False
    return all(len(a.cell_data[k]) == len(b.cell_data[k])
               and all(np.array_equal(x, y) for x, y in zip(a.cell_data[k], b.cell_data[k]))
               for k in a.cell_data)


def _tangent_basis(normal) -> tuple[np.ndarray, np.ndarray]:
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)
