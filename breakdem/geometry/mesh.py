"""Triangle-mesh walls: loading (meshio), validation and contact topology.

A :class:`TriangleMesh` is a rigid surface made of triangles, read from any
file meshio reads (STL ascii/binary, OBJ, PLY, VTK, ...) by
:func:`load_mesh`, or built from arrays by :meth:`TriangleMesh.from_arrays`.
Lengths are metres inside; ``scale`` converts the file's unit (``scale=1e-3``
for a file in millimetres) and ``translation`` [m] moves the mesh after
scaling.  Quad cells are split into two triangles (0,1,2) and (0,2,3).
Coincident vertices are merged (STL stores every triangle with its own
corners), so that triangles know their neighbours.  A binary STL stores
float32 coordinates: about 7 significant digits.

Orientation
-----------
Face normals follow the right-hand rule of the vertex order.  If the mesh is
closed (every edge shared by exactly two triangles) and consistently wound,
and its signed volume is negative, every triangle is flipped so that the
normals point outward.  Contact is two-sided in every case (the force pushes
a sphere away from the surface on whichever side it is); the face normal is
only used when a sphere centre lies exactly on the surface.

One contact per feature ("local-minimum" rule)
---------------------------------------------
A sphere touching an edge shared by two triangles, or a vertex shared by
six, must get one contact, not one per triangle.  breakdem uses the
closest-feature classification (Kremmer & Favier 2001, Int. J. Numer. Meth.
Engng 51, 1407–1421; Hu, Hu, Fang & Zhang 2013, Int. J. Numer. Meth. Engng
94, 787–804) in its local-minimum form: for a sphere at p each triangle T
gives its closest point q_T (Ericson 2005, §5.1.5) and the feature of T that
q_T lies on (face interior, edge, vertex; snapped with one absolute
``feature_tolerance`` per mesh, :func:`breakdem.geometry.triangles.triangle_feature`).

- a face contact is always accepted (q_T is then a local minimum of the
  distance from p to the surface);
- an edge or vertex contact is accepted only if *every* triangle sharing
  that edge or vertex also has its closest point on it (otherwise a
  neighbour has a strictly closer point and q_T is not a local minimum),
  and then only by the lowest-numbered of those triangles (one contact per
  shared feature).

This gives one contact over a flat or convex (cube edge, cube corner)
patch, and one contact per touched wall in a concave corner, where a
sphere does touch several walls.  The simpler rule "reject an edge contact
if a neighbour has a face contact" is not enough: over a fan of six
triangles round a vertex, a triangle two steps away from the one under the
sphere reports an edge whose own neighbours have no face contact.
Feature snapping makes neighbours agree up to round-off; only at exactly
``feature_tolerance`` from a vertex or edge can round-off still make two
triangles disagree (then a contact can be missed for one step).
"""

from __future__ import annotations

import contextlib
import io
import os
from dataclasses import dataclass, field

import numpy as np

from breakdem.geometry import triangles as tg

#: default feature snapping tolerance, relative to the bounding-box diagonal
RELATIVE_FEATURE_TOLERANCE = 1e-9


class MeshError(ValueError):
    """A mesh file or array that cannot be used as a wall; the message names the source."""


@dataclass(frozen=True)
class TriangleMesh:
    """A rigid triangle surface with the topology the contact rule needs.

    Arrays (T triangles, V vertices, E edges):

    - ``vertices`` (V, 3) [m], ``triangles`` (T, 3) vertex indices;
    - ``triangle_vertices`` (T, 3, 3) [m]: corners a, b, c of each triangle;
    - ``normals`` (T, 3): unit face normals (module docstring: orientation);
    - ``areas`` (T,) [m²];
    - ``edges`` (E, 2) vertex indices (sorted pair); ``triangle_edges``
      (T, 3) edge ids of edges ab, bc, ca of each triangle;
    - ``edge_triangle_offsets`` (E+1,), ``edge_triangle_indices``: CSR list
      of the triangles sharing each edge (ascending);
    - ``vertex_triangle_offsets`` (V+1,), ``vertex_triangle_indices``: CSR
      list of the triangles sharing each vertex (ascending);
    - ``feature_tolerance`` [m]: distance under which a closest point counts
      as on an edge or vertex; ``closed``: every edge has two triangles;
      ``name``: where the mesh came from (file path or given name).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    name: str = "mesh"
    feature_tolerance: float = 0.0
    closed: bool = False
    triangle_vertices: np.ndarray = field(repr=False, default=None)
    normals: np.ndarray = field(repr=False, default=None)
    areas: np.ndarray = field(repr=False, default=None)
    edges: np.ndarray = field(repr=False, default=None)
    triangle_edges: np.ndarray = field(repr=False, default=None)
    edge_triangle_offsets: np.ndarray = field(repr=False, default=None)
    edge_triangle_indices: np.ndarray = field(repr=False, default=None)
    vertex_triangle_offsets: np.ndarray = field(repr=False, default=None)
    vertex_triangle_indices: np.ndarray = field(repr=False, default=None)

    @property
    def num_triangles(self) -> int:
        return int(self.triangles.shape[0])

    @property
    def num_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corners of the axis-aligned bounding box [m]."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @classmethod
    def from_arrays(cls, vertices, triangles, *, name="mesh", scale=1.0, translation=(0.0, 0.0, 0.0),
                    feature_tolerance=None, orient_outward=True) -> "TriangleMesh":
        """Build and validate a mesh from ``vertices`` (V, 3) and ``triangles`` (T, 3).

        ``scale`` multiplies the coordinates (unit conversion), then
        ``translation`` (3,) [m] is added.  ``feature_tolerance`` [m]
        defaults to ``RELATIVE_FEATURE_TOLERANCE`` × bounding-box diagonal.
        Raises :class:`MeshError` naming ``name`` for NaN/inf coordinates,
        bad indices or degenerate triangles.
        """
        scale = _positive_finite(scale, "scale", name)
        translation = np.asarray(translation, dtype=float)
        if translation.shape != (3,) or not np.all(np.isfinite(translation)):
            raise MeshError(f"{name}: translation must be 3 finite numbers [m], got {translation!r}")
        points = np.asarray(vertices, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise MeshError(f"{name}: vertices must have shape (V, 3), got {points.shape}")
        if not np.all(np.isfinite(points)):
            bad = np.flatnonzero(~np.all(np.isfinite(points), axis=1))
            raise MeshError(f"{name}: {bad.size} vertices have NaN or infinite coordinates "
                            f"(first indices {bad[:5].tolist()})")
        cells = np.asarray(triangles)
        if cells.ndim != 2 or cells.shape[1] != 3 or cells.shape[0] == 0:
            raise MeshError(f"{name}: triangles must have shape (T, 3) with T >= 1, got {cells.shape}")
        if not np.issubdtype(cells.dtype, np.integer):
            raise MeshError(f"{name}: triangles must be integer vertex indices, got dtype {cells.dtype}")
        if cells.min() < 0 or cells.max() >= points.shape[0]:
            raise MeshError(f"{name}: triangle vertex indices must lie in [0, {points.shape[0] - 1}], "
                            f"got range [{cells.min()}, {cells.max()}]")
        points = points * scale + translation
        points, cells = _merge_vertices(points, cells.astype(np.int64))

        lower, upper = points.min(axis=0), points.max(axis=0)
        diagonal = float(np.linalg.norm(upper - lower))
        if feature_tolerance is None:
            feature_tolerance = RELATIVE_FEATURE_TOLERANCE * diagonal
        feature_tolerance = _positive_finite(feature_tolerance, "feature_tolerance", name)

        corners = points[cells]
        cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        double_area = np.linalg.norm(cross, axis=1)
        longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
        # smallest height of each triangle; a sliver thinner than a few
        # snapping tolerances has no well-defined face interior
        height = np.divide(double_area, longest, out=np.zeros_like(double_area), where=longest > 0)
        repeated = (cells[:, 0] == cells[:, 1]) | (cells[:, 1] == cells[:, 2]) | (cells[:, 0] == cells[:, 2])
        degenerate = repeated | (height <= 10.0 * feature_tolerance)
        if np.any(degenerate):
            bad = np.flatnonzero(degenerate)
            raise MeshError(
                f"{name}: {bad.size} degenerate triangles (zero area, repeated vertex or height "
                f"<= 10 x feature_tolerance = {10 * feature_tolerance:.3g} m); first indices {bad[:5].tolist()}")

        edges, triangle_edges, edge_offsets, edge_tris = _edge_topology(cells)
        counts = np.diff(edge_offsets)
        closed = bool(np.all(counts == 2))
        if orient_outward and closed and _consistently_wound(cells, triangle_edges, edges):
            signed_volume = np.sum(np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2]))) / 6.0
            if signed_volume < 0.0:
                cells = cells[:, [0, 2, 1]]
                edges, triangle_edges, edge_offsets, edge_tris = _edge_topology(cells)
                corners = points[cells]
                cross = -cross
        normals = cross / double_area[:, None]
        vertex_offsets, vertex_tris = _csr(cells.ravel(), np.repeat(np.arange(cells.shape[0]), 3), points.shape[0])
        return cls(vertices=points, triangles=cells, name=name, feature_tolerance=float(feature_tolerance),
                   closed=closed, triangle_vertices=corners, normals=normals, areas=0.5 * double_area,
                   edges=edges, triangle_edges=triangle_edges, edge_triangle_offsets=edge_offsets,
                   edge_triangle_indices=edge_tris, vertex_triangle_offsets=vertex_offsets,
                   vertex_triangle_indices=vertex_tris)

    def translated(self, offset) -> "TriangleMesh":
        """The same mesh moved by ``offset`` (3,) [m] (topology kept)."""
        return TriangleMesh.from_arrays(self.vertices, self.triangles, name=self.name, translation=offset,
                                        feature_tolerance=self.feature_tolerance, orient_outward=False)

    def triangles_of_edge(self, edge: int) -> np.ndarray:
        return self.edge_triangle_indices[self.edge_triangle_offsets[edge]:self.edge_triangle_offsets[edge + 1]]

    def triangles_of_vertex(self, vertex: int) -> np.ndarray:
        return self.vertex_triangle_indices[self.vertex_triangle_offsets[vertex]:self.vertex_triangle_offsets[vertex + 1]]

    def global_feature(self, triangle: int, feature: int) -> tuple[int, int]:
        """(kind, id) of a triangle's local feature: (0, triangle), (1, edge id) or (2, vertex id)."""
        kind = tg.FEATURE_KIND[feature]
        if kind == tg.KIND_FACE:
            return kind, int(triangle)
        if kind == tg.KIND_EDGE:
            return kind, int(self.triangle_edges[triangle, feature - tg.EDGE_AB])
        return kind, int(self.triangles[triangle, feature - tg.VERTEX_A])


def load_mesh(path, *, scale=1.0, translation=(0.0, 0.0, 0.0), feature_tolerance=None) -> TriangleMesh:
    """Read a triangle mesh file with meshio (STL, OBJ, or any format meshio reads).

    ``scale`` converts the file's length unit to metres (1e-3 for mm);
    ``translation`` [m] is added after scaling.  Triangle cells are used and
    quad cells split in two; other cell types (lines, points, volumes) are
    ignored.  Raises ``FileNotFoundError`` for a missing file and
    :class:`MeshError` (naming the file) for an unreadable file, a file with
    no triangle or quad cells, NaN coordinates or degenerate triangles.
    """
    import meshio

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"mesh file {path!r} does not exist")
    said = io.StringIO()
    try:
        # meshio prints why a reader failed, then ends the process with sys.exit(1) (SystemExit,
        # not an Exception); it raises many other kinds too (ReadError, ValueError, struct.error, ...)
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            data = meshio.read(path)
    except (Exception, SystemExit) as error:
        why = " ".join(said.getvalue().split()) or f"{type(error).__name__}: {error}"
        raise MeshError(f"{path}: meshio could not read this file as a mesh ({why})") from None
    blocks = []
    for block in data.cells:
        if block.type == "triangle":
            blocks.append(np.asarray(block.data))
        elif block.type == "quad":
            quads = np.asarray(block.data)
            blocks.append(np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]))
    if not blocks:
        found = sorted({block.type for block in data.cells}) or ["none"]
        raise MeshError(f"{path}: no triangle or quad cells (found cell types: {', '.join(found)})")
    return TriangleMesh.from_arrays(data.points[:, :3] if data.points.shape[1] >= 3 else data.points,
                                    np.concatenate(blocks), name=path, scale=scale,
                                    translation=translation, feature_tolerance=feature_tolerance)


def as_mesh(path_or_mesh, **kwargs) -> TriangleMesh:
    """A :class:`TriangleMesh` from a mesh, a file path, or a ``meshio.Mesh``."""
    if isinstance(path_or_mesh, TriangleMesh):
        if kwargs.get("scale", 1.0) != 1.0 or np.any(np.asarray(kwargs.get("translation", (0, 0, 0))) != 0):
            m = path_or_mesh
            return TriangleMesh.from_arrays(m.vertices, m.triangles, name=m.name, **kwargs)
        return path_or_mesh
    if isinstance(path_or_mesh, (str, os.PathLike)):
        return load_mesh(path_or_mesh, **kwargs)
    if hasattr(path_or_mesh, "points") and hasattr(path_or_mesh, "cells"):
        cells = [np.asarray(b.data) for b in path_or_mesh.cells if b.type == "triangle"]
        cells += [np.concatenate([np.asarray(b.data)[:, [0, 1, 2]], np.asarray(b.data)[:, [0, 2, 3]]])
                  for b in path_or_mesh.cells if b.type == "quad"]
        if not cells:
            raise MeshError("meshio.Mesh: no triangle or quad cells")
        return TriangleMesh.from_arrays(path_or_mesh.points, np.concatenate(cells), name="meshio.Mesh", **kwargs)
    raise TypeError(f"expected a TriangleMesh, a file path or a meshio.Mesh, got {type(path_or_mesh).__name__}")


# --------------------------------------------------------------------------
# the contact rule on the host (numpy oracle of the kernel's rule)
# --------------------------------------------------------------------------

def accepts_contact(mesh: TriangleMesh, center, triangle: int, feature: int) -> bool:
    """Local-minimum rule (module docstring): does ``triangle`` own its contact?

    ``feature`` is the snapped feature of the triangle's closest point to
    ``center``.  Face: yes.  Edge/vertex: yes iff every triangle sharing it
    has its closest point on it too and ``triangle`` is the lowest of them.
    """
    kind, ident = mesh.global_feature(triangle, feature)
    if kind == tg.KIND_FACE:
        return True
    sharing = mesh.triangles_of_edge(ident) if kind == tg.KIND_EDGE else mesh.triangles_of_vertex(ident)
    for other in sharing:
        a, b, c = mesh.triangle_vertices[other]
        q, _ = tg.closest_point_on_triangle(center, a, b, c)
        if mesh.global_feature(other, tg.triangle_feature(q, a, b, c, mesh.feature_tolerance)) != (kind, ident):
            return False
    return int(sharing[0]) == int(triangle)


def mesh_sphere_contacts(mesh: TriangleMesh, center, radius) -> list[dict]:
    """All accepted contacts of a sphere with a mesh (brute force over triangles).

    Returns a list of dicts: ``triangle``, ``feature`` (local code),
    ``kind`` and ``feature_id`` (global), ``overlap`` [m] (> 0), ``normal``
    (unit, mesh → sphere), ``point`` [m].  The host-side oracle of the
    kernel's contact loop; not for large particle counts.
    """
    contacts = []
    for t in range(mesh.num_triangles):
        a, b, c = mesh.triangle_vertices[t]
        overlap, normal, point, feature = tg.sphere_triangle_contact(
            center, radius, a, b, c, mesh.normals[t], mesh.feature_tolerance)
        if overlap > 0.0 and accepts_contact(mesh, center, t, feature):
            kind, ident = mesh.global_feature(t, feature)
            contacts.append(dict(triangle=t, feature=feature, kind=kind, feature_id=ident,
                                 overlap=overlap, normal=normal, point=point))
    return contacts


# --------------------------------------------------------------------------
# topology helpers
# --------------------------------------------------------------------------

def _positive_finite(value, what, name):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise MeshError(f"{name}: {what} must be a positive number, got {value!r}") from None
    if not (np.isfinite(value) and value > 0.0):
        raise MeshError(f"{name}: {what} must be a positive finite number, got {value!r}")
    return value


def _merge_vertices(points, cells):
    """Merge bit-identical vertices and drop unused ones; renumber the triangles."""
    used = np.unique(cells)
    unique_points, inverse = np.unique(points[used], axis=0, return_inverse=True)
    remap = np.full(points.shape[0], -1, dtype=np.int64)
    remap[used] = inverse.ravel()
    return unique_points, remap[cells]


def _csr(keys, values, num_keys):
    """CSR lists: for each key in [0, num_keys), the ascending values paired with it."""
    order = np.lexsort((values, keys))
    counts = np.bincount(keys, minlength=num_keys)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return offsets, values[order].astype(np.int64)


def _edge_topology(cells):
    """Unique edges, each triangle's edge ids (ab, bc, ca), and edge → triangles (CSR)."""
    local = np.stack([cells[:, [0, 1]], cells[:, [1, 2]], cells[:, [2, 0]]], axis=1)  # (T, 3, 2)
    pairs = np.sort(local.reshape(-1, 2), axis=1)
    edges, inverse = np.unique(pairs, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    triangle_edges = inverse.reshape(-1, 3)
    offsets, tris = _csr(inverse, np.repeat(np.arange(cells.shape[0]), 3), edges.shape[0])
    return edges, triangle_edges, offsets, tris


def _consistently_wound(cells, triangle_edges, edges):
    """True if every interior edge is traversed in opposite directions by its two triangles."""
    local = np.stack([cells[:, [0, 1]], cells[:, [1, 2]], cells[:, [2, 0]]], axis=1).reshape(-1, 2)
    forward = local[:, 0] < local[:, 1]  # direction relative to the sorted edge
    ids = triangle_edges.ravel()
    balance = np.zeros(edges.shape[0], dtype=np.int64)
    np.add.at(balance, ids, np.where(forward, 1, -1))
    return bool(np.all(balance == 0))
