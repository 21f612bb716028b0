"""Small triangle meshes with known contact geometry, and the kernels' tolerances on them."""

import math
import os

import numpy as np

from breakdem.geometry.mesh import TriangleMesh

# f64 round-off of a few dot products of O(1) numbers is ~1e-16; 1e-12 leaves
# room for a different operation order (FMA contraction) in the compiled kernel.
RTOL_F64 = 1e-12


def flat_square():
    """Unit square in z = 0 as two triangles sharing the diagonal (0,0)-(1,1)."""
    vertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    return TriangleMesh.from_arrays(vertices, [[0, 1, 2], [0, 2, 3]], name="flat square")


def flat_fan(n=6):
    """Regular hexagon (n-gon) in z = 0 split into n triangles round the centre vertex 0."""
    angles = 2 * math.pi * np.arange(n) / n
    vertices = np.vstack([[0.0, 0.0, 0.0], np.c_[np.cos(angles), np.sin(angles), np.zeros(n)]])
    triangles = [[0, 1 + k, 1 + (k + 1) % n] for k in range(n)]
    return TriangleMesh.from_arrays(vertices, triangles, name="flat fan")


def cube():
    """Unit cube [0,1]^3, 12 triangles; faces through corners (0,0,0) and (1,1,1) are split on
    diagonals through those corners, so each of these two corners is shared by 6 triangles."""
    vertices = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
    # quads wound outward, each starting at corner 0 or corner 7 so the split (0,1,2)+(0,2,3)
    # puts the diagonal through that corner
    quads = [[0, 2, 3, 1],   # z = 0
             [0, 1, 5, 4],   # y = 0
             [0, 4, 6, 2],   # x = 0
             [7, 5, 1, 3],   # x = 1
             [7, 3, 2, 6],   # y = 1
             [7, 6, 4, 5]]   # z = 1
    triangles = [[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads]
    return TriangleMesh.from_arrays(vertices, triangles, name="cube")


def inside_corner():
    """Concave L: floor z = 0 (x, y in [0, 1]) and wall x = 0 (y in [0, 1], z in [0, 1])."""
    vertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [0, 1, 1]]
    triangles = [[0, 1, 2], [0, 2, 3], [0, 3, 5], [0, 5, 4]]
    return TriangleMesh.from_arrays(vertices, triangles, name="inside corner")


def at_kernel_precision(mesh):
    """The mesh with the feature tolerance the kernel uses at the running precision (f32 raises it)."""
    from breakdem.kernels.triangle_contacts import _f32_floor

    floor = _f32_floor(mesh)
    if floor <= mesh.feature_tolerance:
        return mesh
    return TriangleMesh.from_arrays(mesh.vertices, mesh.triangles, name=mesh.name, feature_tolerance=floor,
                                    orient_outward=False)


def tolerance_for_precision():
    # f32: ~1e-7 relative round-off on O(1) input; 1e-4 leaves room for the
    # different operation order of a few dot products and a division.
    return RTOL_F64 if os.environ.get("BREAKDEM_TEST_PRECISION", "f64") == "f64" else 1e-4
