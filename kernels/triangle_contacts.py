"""Point–triangle and sphere–triangle geometry in Taichi, and the mesh contact rule.

Twins of :mod:`breakdem.geometry.triangles` (same names, arguments and
arithmetic; feature codes in that module's table) and of
:func:`breakdem.geometry.mesh.accepts_contact` (the local-minimum rule that gives one
contact per shared edge or vertex; :mod:`breakdem.geometry.mesh` explains it).

:class:`TriangleMeshFields` holds one or more :class:`breakdem.geometry.mesh.TriangleMesh`
in Taichi fields, concatenated (triangle, edge and vertex ids are global),
with a body index per triangle so that an engine can move each mesh and sum
the contact forces onto its body.
"""

import numpy as np
import taichi as ti

from .field_group import FieldGroup, real_type, write

FACE = 0
VERTEX_A, VERTEX_B, VERTEX_C = 1, 2, 3
EDGE_AB, EDGE_BC, EDGE_CA = 4, 5, 6
KIND_FACE, KIND_EDGE, KIND_VERTEX = 0, 1, 2


@ti.func
def closest_point_on_triangle(p, a, b, c):
    """Closest point q of triangle (a, b, c) to p [m] and its Voronoi region code.

    Ericson, *Real-Time Collision Detection* (2005), §5.1.5,
    ``ClosestPtPointTriangle``; written with one exit so that Taichi
    compiles it as straight-line code.
    """
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = ab.dot(ap)
    d2 = ac.dot(ap)
    q = a
    region = VERTEX_A
    done = False
    if d1 <= 0.0 and d2 <= 0.0:
        done = True
    bp = p - b
    d3 = ab.dot(bp)
    d4 = ac.dot(bp)
    if not done and d3 >= 0.0 and d4 <= d3:
        q = b
        region = VERTEX_B
        done = True
    vc = d1 * d4 - d3 * d2
    if not done and vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        q = a + v * ab
        region = EDGE_AB
        done = True
    cp = p - c
    d5 = ab.dot(cp)
    d6 = ac.dot(cp)
    if not done and d6 >= 0.0 and d5 <= d6:
        q = c
        region = VERTEX_C
        done = True
    vb = d5 * d2 - d1 * d6
    if not done and vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        q = a + w * ac
        region = EDGE_CA
        done = True
    va = d3 * d6 - d5 * d4
    if not done and va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        q = b + w * (c - b)
        region = EDGE_BC
        done = True
    if not done:
        denom = 1.0 / (va + vb + vc)
        v = vb * denom
        w = vc * denom
        q = a + ab * v + ac * w
        region = FACE
    return q, region


@ti.func
def point_segment_distance(q, a, b):
    """Distance [m] from point q to the segment ab."""
    ab = b - a
    t = (q - a).dot(ab) / ab.dot(ab)
    t = ti.min(ti.max(t, 0.0), 1.0)
    return (q - (a + t * ab)).norm()


@ti.func
def triangle_feature(q, a, b, c, tolerance):
    """Feature code of a point q of triangle (a, b, c), snapped with ``tolerance`` [m].

    Vertex within ``tolerance`` (nearest wins), else edge within
    ``tolerance`` (nearest wins), else face.
    """
    feature = FACE
    da = (q - a).norm()
    db = (q - b).norm()
    dc = (q - c).norm()
    dmin = ti.min(da, db, dc)
    if dmin <= tolerance:
        feature = VERTEX_C
        if da == dmin:
            feature = VERTEX_A
        elif db == dmin:
            feature = VERTEX_B
    else:
        eab = point_segment_distance(q, a, b)
        ebc = point_segment_distance(q, b, c)
        eca = point_segment_distance(q, c, a)
        emin = ti.min(eab, ebc, eca)
        if emin <= tolerance:
            feature = EDGE_CA
            if eab == emin:
                feature = EDGE_AB
            elif ebc == emin:
                feature = EDGE_BC
    return feature


@ti.func
def sphere_triangle_contact(center, radius, a, b, c, face_normal, tolerance):
    """Overlap δ = radius − |center − q| [m], unit normal (triangle → centre), q, feature.

    Two-sided; where |center − q| ≤ ``tolerance`` the ``face_normal`` is used.
    """
    q, region = closest_point_on_triangle(center, a, b, c)
    offset = center - q
    distance = offset.norm()
    normal = face_normal
    if distance > tolerance:
        normal = offset / distance
    feature = triangle_feature(q, a, b, c, tolerance)
    return radius - distance, normal, q, feature


def even(n):
    """n rounded up to an even number.

    Taichi 1.7.4 on Vulkan (lavapipe) corrupted fields of SNode trees mixing
    f64 fields with i32 fields of odd lengths (seen with [f64 × 1, i32 × 1],
    [f64 × 5, i32 × 3], [vec3 f64 × 3, i32 × 7, i32 × 6] and in a mesh table
    set; never with even i32 lengths in these trials), so every i32 table of
    the mesh kernels gets an even length.
    """
    return int(n) + int(n) % 2


def padded(values):
    """``values`` (1-d or rows) padded with zero rows to an even length (see :func:`even`)."""
    values = np.asarray(values)
    extra = even(values.shape[0]) - values.shape[0]
    if extra:
        values = np.concatenate([values, np.zeros((extra,) + values.shape[1:], dtype=values.dtype)])
    return values


def _f32_floor(mesh):
    """Smallest useful feature tolerance [m] at the running precision.

    Snapping only makes neighbouring triangles agree if the tolerance is far
    above the round-off of the closest points: ~1e-16 × |coordinates| in f64
    (the mesh's own tolerance, 1e-9 × its size, is enough), ~6e-8 × in f32,
    where 1e-5 × (size + distance from the origin) is used instead.
    """
    if ti.lang.impl.get_runtime().default_fp == ti.f64:
        return 0.0
    lower, upper = mesh.bounds
    return 1e-5 * (float(np.linalg.norm(upper - lower)) + float(np.abs(mesh.vertices).max()))


class TriangleMeshFields:
    """Triangle meshes in Taichi fields, concatenated, with the contact rule.

    Fields (T triangles in all): ``corners`` (T, 3) vec3 [m] corners a, b, c
    in the mesh's own frame (a body that moves by a translation d is handled
    by querying with centre − d: the corners never change); ``normals`` (T,) vec3;
    ``triangle_vertex`` and ``triangle_edge`` (T, 3) global vertex and edge
    ids; ``tolerance`` (T,) [m] feature tolerance of the triangle's mesh
    (raised in f32, :func:`_f32_floor`);
    ``body`` (T,) the index of the body each triangle belongs to (given per
    mesh); CSR lists ``edge_offsets``/``edge_triangles`` and
    ``vertex_offsets``/``vertex_triangles``.
    """

    def __init__(self, meshes, bodies=None):
        meshes = list(meshes)
        if not meshes:
            raise ValueError("TriangleMeshFields: at least one mesh is needed")
        bodies = list(range(len(meshes))) if bodies is None else list(bodies)
        corners, normals, tri_vertex, tri_edge, tolerance, body = [], [], [], [], [], []
        edge_off, edge_tris, vert_off, vert_tris = [np.zeros(1, np.int64)], [], [np.zeros(1, np.int64)], []
        t0 = v0 = e0 = 0
        for mesh, b in zip(meshes, bodies):
            corners.append(mesh.triangle_vertices)
            normals.append(mesh.normals)
            tri_vertex.append(mesh.triangles + v0)
            tri_edge.append(mesh.triangle_edges + e0)
            tolerance.append(np.full(mesh.num_triangles, max(mesh.feature_tolerance, _f32_floor(mesh))))
            body.append(np.full(mesh.num_triangles, b))
            edge_off.append(mesh.edge_triangle_offsets[1:] + edge_off[-1][-1])
            edge_tris.append(mesh.edge_triangle_indices + t0)
            vert_off.append(mesh.vertex_triangle_offsets[1:] + vert_off[-1][-1])
            vert_tris.append(mesh.vertex_triangle_indices + t0)
            t0 += mesh.num_triangles
            v0 += mesh.num_vertices
            e0 += mesh.edges.shape[0]
        self.num_triangles = t0
        self.triangle_offsets = np.cumsum([0] + [m.num_triangles for m in meshes])
        host = dict(
            corners=np.concatenate(corners),
            normals=np.concatenate(normals),
            triangle_vertex=np.concatenate(tri_vertex).astype(np.int32),
            triangle_edge=np.concatenate(tri_edge).astype(np.int32),
            tolerance=np.concatenate(tolerance),
            body=np.concatenate(body).astype(np.int32),
            edge_offsets=np.concatenate(edge_off).astype(np.int32),
            edge_triangles=np.concatenate(edge_tris).astype(np.int32),
            vertex_offsets=np.concatenate(vert_off).astype(np.int32),
            vertex_triangles=np.concatenate(vert_tris).astype(np.int32),
        )
        self.host = host = {name: padded(values) for name, values in host.items()}
        T = even(t0)
        # one FieldsBuilder tree (the engine's FieldGroup): fields created one by one
        # after a kernel ran were seen to alias on Vulkan
        real = real_type()
        g = self.group = FieldGroup()
        # every i32 table has an even length (padded rows are never read): see even()
        g.vector(self, "corners", real, (T, 3))
        g.vector(self, "normals", real, T)
        g.scalar(self, "tolerance", real, T)
        g.scalar(self, "triangle_vertex", ti.i32, (T, 3))
        g.scalar(self, "triangle_edge", ti.i32, (T, 3))
        g.scalar(self, "body", ti.i32, T)
        for name in ("edge_offsets", "edge_triangles", "vertex_offsets", "vertex_triangles"):
            g.scalar(self, name, ti.i32, host[name].size)
        g.finalize()
        write(self, host)

    @ti.func
    def contact(self, center, radius, t):
        """Sphere–triangle contact of triangle t: (overlap, normal, point, feature)."""
        return sphere_triangle_contact(
            center,
            radius,
            self.corners[t, 0],
            self.corners[t, 1],
            self.corners[t, 2],
            self.normals[t],
            self.tolerance[t],
        )

    @ti.func
    def global_feature(self, t, feature):
        """(kind, global id) of triangle t's local feature code."""
        kind = KIND_FACE
        ident = t
        if feature >= EDGE_AB:
            kind = KIND_EDGE
            ident = self.triangle_edge[t, feature - EDGE_AB]
        elif feature >= VERTEX_A:
            kind = KIND_VERTEX
            ident = self.triangle_vertex[t, feature - VERTEX_A]
        return kind, ident

    @ti.func
    def snapped_feature_of(self, center, t):
        """Global (kind, id) of the feature triangle t's closest point to ``center`` lies on."""
        a = self.corners[t, 0]
        b = self.corners[t, 1]
        c = self.corners[t, 2]
        q, region = closest_point_on_triangle(center, a, b, c)
        return self.global_feature(t, triangle_feature(q, a, b, c, self.tolerance[t]))

    @ti.func
    def accepts_contact(self, center, t, feature):
        """Local-minimum rule: face → yes; edge/vertex → every sharing triangle agrees, lowest owns it."""
        kind, ident = self.global_feature(t, feature)
        accepted = True
        if kind != KIND_FACE:
            start = 0
            stop = 0
            if kind == KIND_EDGE:
                start = self.edge_offsets[ident]
                stop = self.edge_offsets[ident + 1]
            else:
                start = self.vertex_offsets[ident]
                stop = self.vertex_offsets[ident + 1]
            owner = -1
            for k in range(start, stop):
                other = self.vertex_triangles[k]
                if kind == KIND_EDGE:
                    other = self.edge_triangles[k]
                if owner < 0:
                    owner = other
                other_kind, other_ident = self.snapped_feature_of(center, other)
                if other_kind != kind or other_ident != ident:
                    accepted = False
            if owner != t:
                accepted = False
        return accepted
