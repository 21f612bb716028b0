"""Point–triangle and sphere–triangle geometry in numpy: the oracle twins of
``kernels/triangle_contacts.py``.

Each function here has the same name, arguments and arithmetic as the
``@ti.func`` of the kernel module and is the reference it is tested against
on random input (``tests/geometry/test_triangle_contacts.py``).  Arguments are single
3-vectors (numpy arrays of shape (3,)), lengths in metres.  No Taichi.

Features of a triangle (a, b, c) are small integer codes:

==========  =====  =========================================
code        value  closest point lies ...
==========  =====  =========================================
FACE        0      in the interior of the face
VERTEX_A    1      on vertex a (VERTEX_B = 2, VERTEX_C = 3)
EDGE_AB     4      in the interior of edge ab (EDGE_BC = 5, EDGE_CA = 6)
==========  =====  =========================================

Two classifications exist, on purpose:

- :func:`closest_point_on_triangle` returns the *Voronoi region* Ericson's
  algorithm ends in (exact, but on a shared edge or vertex two neighbouring
  triangles may disagree by round-off);
- :func:`triangle_feature` classifies the closest point by its distance to
  the vertices and edges with an absolute ``tolerance`` [m], the same for
  every triangle of a mesh, so that all triangles sharing an edge or a
  vertex agree on it.  The mesh contact rule (:mod:`breakdem.geometry.mesh`) uses
  this one.
"""

from __future__ import annotations

import numpy as np

FACE = 0
VERTEX_A, VERTEX_B, VERTEX_C = 1, 2, 3
EDGE_AB, EDGE_BC, EDGE_CA = 4, 5, 6

#: the feature kind of each feature code: 0 face, 1 edge, 2 vertex
KIND_FACE, KIND_EDGE, KIND_VERTEX = 0, 1, 2
FEATURE_KIND = (KIND_FACE, KIND_VERTEX, KIND_VERTEX, KIND_VERTEX, KIND_EDGE, KIND_EDGE, KIND_EDGE)


def closest_point_on_triangle(p, a, b, c):
    """Closest point q of triangle (a, b, c) to point p, and its Voronoi region.

    Returns ``(q, region)``: q (3,) [m] and a feature code (module table).
    Ericson, *Real-Time Collision Detection* (2005), §5.1.5,
    ``ClosestPtPointTriangle``: the region is found from the signs of the
    dot products d1…d6 and the barycentric numerators va, vb, vc, without
    computing the plane projection first.
    """
    p, a, b, c = (np.asarray(x, dtype=float) for x in (p, a, b, c))
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = np.dot(ab, ap)
    d2 = np.dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        return a.copy(), VERTEX_A
    bp = p - b
    d3 = np.dot(ab, bp)
    d4 = np.dot(ac, bp)
    if d3 >= 0.0 and d4 <= d3:
        return b.copy(), VERTEX_B
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a + v * ab, EDGE_AB
    cp = p - c
    d5 = np.dot(ab, cp)
    d6 = np.dot(ac, cp)
    if d6 >= 0.0 and d5 <= d6:
        return c.copy(), VERTEX_C
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a + w * ac, EDGE_CA
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return b + w * (c - b), EDGE_BC
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return a + ab * v + ac * w, FACE


def point_segment_distance(q, a, b):
    """Distance [m] from point q to the segment ab."""
    q, a, b = (np.asarray(x, dtype=float) for x in (q, a, b))
    ab = b - a
    t = np.dot(q - a, ab) / np.dot(ab, ab)
    t = min(max(t, 0.0), 1.0)
    return np.linalg.norm(q - (a + t * ab))


def triangle_feature(q, a, b, c, tolerance):
    """Feature code of a point q of triangle (a, b, c), snapped with ``tolerance`` [m].

    q is a vertex if it lies within ``tolerance`` of it (the nearest vertex
    wins), else an edge if within ``tolerance`` of it (the nearest edge
    wins), else the face.  Because shared vertices and edges have the same
    coordinates in every triangle and the tolerance is one number per mesh,
    neighbouring triangles classify a shared feature alike even where
    round-off would put Ericson's regions on different sides.
    """
    q, a, b, c = (np.asarray(x, dtype=float) for x in (q, a, b, c))
    feature = FACE
    da = np.linalg.norm(q - a)
    db = np.linalg.norm(q - b)
    dc = np.linalg.norm(q - c)
    dmin = min(da, db, dc)
    if dmin <= tolerance:
        feature = VERTEX_A if da == dmin else (VERTEX_B if db == dmin else VERTEX_C)
    else:
        eab = point_segment_distance(q, a, b)
        ebc = point_segment_distance(q, b, c)
        eca = point_segment_distance(q, c, a)
        emin = min(eab, ebc, eca)
        if emin <= tolerance:
            feature = EDGE_AB if eab == emin else (EDGE_BC if ebc == emin else EDGE_CA)
    return feature


def sphere_triangle_contact(center, radius, a, b, c, face_normal, tolerance):
    """Overlap and contact normal of a sphere and one triangle (two-sided).

    Returns ``(overlap, normal, point, feature)``:

    - ``overlap`` δ = radius − |center − q| [m] (δ > 0: in contact), q the
      closest point of the triangle;
    - ``normal`` unit vector from the triangle to the sphere centre,
      (center − q)/|center − q|: the direction of the force on the sphere.
      The triangle is two-sided: a sphere on either side is pushed away.
      Where the centre lies on the triangle (|center − q| ≤ tolerance) the
      direction is undefined and ``face_normal`` (unit) is used;
    - ``point`` q [m]; ``feature`` :func:`triangle_feature` of q.
    """
    center = np.asarray(center, dtype=float)
    q, _ = closest_point_on_triangle(center, a, b, c)
    offset = center - q
    distance = np.linalg.norm(offset)
    if distance > tolerance:
        normal = offset / distance
    else:
        normal = np.asarray(face_normal, dtype=float).copy()
    feature = triangle_feature(q, a, b, c, tolerance)
    return radius - distance, normal, q, feature
