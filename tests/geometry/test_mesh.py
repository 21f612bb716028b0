"""Loading triangle meshes with meshio: formats, units, validation, topology, bundled meshes."""

import subprocess
import sys

import meshio
import numpy as np
import pytest

from breakdem.geometry.mesh import MeshError, TriangleMesh, as_mesh, load_mesh
from support.paths import REPO

SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)


def cube_quads():
    """Unit cube as 6 outward-wound quads (meshio cell block)."""
    points = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
    quads = np.array([[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]])
    return points, quads


@pytest.mark.parametrize("suffix, binary", [(".stl", True), (".stl", False), (".obj", None)])
def test_formats_round_trip_with_scale_and_translation(tmp_path, suffix, binary):
    path = tmp_path / f"square{suffix}"
    kwargs = {} if binary is None else {"binary": binary}
    # a square of 100 mm side written in millimetres
    meshio.write(path, meshio.Mesh(100.0 * SQUARE, [("triangle", np.array([[0, 1, 2], [0, 2, 3]]))]), **kwargs)
    mesh = load_mesh(path, scale=1e-3, translation=(0.0, 0.0, 0.5))
    assert mesh.num_triangles == 2 and mesh.num_vertices == 4
    lower, upper = mesh.bounds
    np.testing.assert_allclose(lower, [0, 0, 0.5], atol=1e-12)
    np.testing.assert_allclose(upper, [0.1, 0.1, 0.5], atol=1e-12)
    assert mesh.areas.sum() == pytest.approx(0.01, rel=1e-12)
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1], [0, 0, 1]], atol=1e-12)
    assert not mesh.closed and mesh.name == str(path)
    # the shared diagonal is one edge with both triangles; the 4 outer edges have one
    assert mesh.edges.shape[0] == 5
    assert sorted(np.diff(mesh.edge_triangle_offsets).tolist()) == [1, 1, 1, 1, 2]


def test_quads_are_split_and_a_closed_mesh_is_detected(tmp_path):
    points, quads = cube_quads()
    path = tmp_path / "cube.obj"
    meshio.write(path, meshio.Mesh(points, [("quad", quads)]))
    mesh = load_mesh(path)
    assert mesh.num_triangles == 12 and mesh.num_vertices == 8 and mesh.edges.shape[0] == 18
    assert mesh.closed
    assert mesh.areas.sum() == pytest.approx(6.0, rel=1e-12)
    centres = mesh.triangle_vertices.mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", mesh.normals, centres - 0.5) > 0)


def test_inward_wound_closed_mesh_is_flipped_outward():
    points, quads = cube_quads()
    triangles = np.concatenate([quads[:, [0, 2, 1]], quads[:, [0, 3, 2]]])  # every triangle reversed
    mesh = TriangleMesh.from_arrays(points, triangles)
    centres = mesh.triangle_vertices.mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", mesh.normals, centres - 0.5) > 0)


def test_stl_duplicate_corners_are_merged_into_shared_vertices():
    # STL-like input: each triangle with its own copies of the corners
    vertices = SQUARE[[0, 1, 2, 0, 2, 3]]
    mesh = TriangleMesh.from_arrays(vertices, [[0, 1, 2], [3, 4, 5]])
    assert mesh.num_vertices == 4
    assert len(mesh.triangles_of_vertex(int(mesh.triangles[0, 0]))) == 2


def test_missing_file_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.stl"):
        load_mesh(tmp_path / "nothere.stl")


def test_unreadable_file_is_named(tmp_path):
    path = tmp_path / "garbage.stl"
    path.write_bytes(b"solid x\n this is not an stl file\n")
    with pytest.raises(MeshError, match="garbage.stl.*could not read"):
        load_mesh(path)


def test_file_without_triangles_is_named(tmp_path):
    path = tmp_path / "lines.vtu"
    meshio.write(path, meshio.Mesh(SQUARE, [("line", np.array([[0, 1], [1, 2]]))]))
    with pytest.raises(MeshError, match=r"lines.vtu: no triangle or quad cells \(found cell types: line\)"):
        load_mesh(path)


def test_nan_coordinates_and_degenerate_triangles_are_refused():
    bad = SQUARE.copy()
    bad[2, 1] = np.nan
    with pytest.raises(MeshError, match="anvil: 1 vertices have NaN"):
        TriangleMesh.from_arrays(bad, [[0, 1, 2]], name="anvil")
    collinear = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], dtype=float)
    with pytest.raises(MeshError, match=r"striker: 1 degenerate triangles.*first indices \[1\]"):
        TriangleMesh.from_arrays(collinear, [[0, 1, 3], [0, 1, 2]], name="striker")
    with pytest.raises(MeshError, match="repeated vertex"):
        TriangleMesh.from_arrays(SQUARE, [[0, 1, 1]])
    with pytest.raises(MeshError, match=r"indices must lie in \[0, 3\]"):
        TriangleMesh.from_arrays(SQUARE, [[0, 1, 4]])
    with pytest.raises(MeshError, match="scale must be a positive"):
        TriangleMesh.from_arrays(SQUARE, [[0, 1, 2]], scale=0.0)


def test_as_mesh_accepts_paths_meshes_and_meshio_objects(tmp_path):
    m = meshio.Mesh(SQUARE, [("quad", np.array([[0, 1, 2, 3]]))])
    path = tmp_path / "sq.stl"
    meshio.write(path, meshio.Mesh(SQUARE, [("triangle", np.array([[0, 1, 2], [0, 2, 3]]))]))
    for source in (m, path, str(path), as_mesh(m)):
        assert as_mesh(source).num_triangles == 2
    assert as_mesh(m, scale=2.0).areas.sum() == pytest.approx(4.0)
    with pytest.raises(TypeError, match="TriangleMesh, a file path or a meshio.Mesh"):
        as_mesh(42)


def test_bundled_meshes_are_current_and_valid(tmp_path):
    """scenes/meshes/make_meshes.py regenerates the committed files exactly, and each loads."""
    script = REPO / "scenes" / "meshes" / "make_meshes.py"
    subprocess.run([sys.executable, str(script), "--out", str(tmp_path)], check=True)
    committed = sorted(p.name for p in (REPO / "scenes" / "meshes").glob("*.stl"))
    assert committed == sorted(p.name for p in tmp_path.glob("*.stl")) and len(committed) >= 4
    for name in committed:
        fresh = load_mesh(tmp_path / name)
        stored = load_mesh(REPO / "scenes" / "meshes" / name)
        np.testing.assert_array_equal(fresh.vertices, stored.vertices)
        np.testing.assert_array_equal(fresh.triangles, stored.triangles)
    # the ball encloses the volume of its sphere: an icosphere with 3 subdivisions
    # (vertices on the sphere) is inscribed, 0.9 % smaller; 1.5 % allows that
    ball = load_mesh(REPO / "scenes" / "meshes" / "ball_striker_r25mm.stl")
    assert ball.closed
    signed_volume = np.sum(np.einsum("ij,ij->i", ball.triangle_vertices[:, 0],
                                     np.cross(ball.triangle_vertices[:, 1], ball.triangle_vertices[:, 2]))) / 6
    assert signed_volume == pytest.approx(4 / 3 * np.pi * 0.025 ** 3, rel=0.015)
