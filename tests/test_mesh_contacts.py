"""Mesh-wall slots and broad phase (kernels/mesh_contacts.py) against the numpy contact rule."""

import numpy as np
import pytest

from breakdem.mesh import load_mesh, mesh_sphere_contacts

from test_triangle_contacts import _tolerance_for_precision, at_kernel_precision, cube, flat_fan, inside_corner

MESHES = "scenes/meshes"


@pytest.mark.taichi
def test_slots_list_the_accepted_contacts_in_triangle_order(ti_arch):
    import pathlib

    import taichi as ti
    from breakdem.kernels.mesh_contacts import MeshWalls

    repo = pathlib.Path(__file__).resolve().parents[1]
    ball = load_mesh(repo / MESHES / "ball_striker_r25mm.stl")
    meshes = [at_kernel_precision(m) for m in (cube(), inside_corner(), flat_fan(), ball)]
    slots = [3, 3, 1, 2]
    first_walls = [2, 5, 8, 9]  # as if two planes came first
    radius = 0.1
    walls = MeshWalls(meshes, first_walls, slots, reach=radius)
    rng = np.random.default_rng(7)
    centres, owner = [], []
    for m, mesh in enumerate(meshes):
        lower, upper = mesh.bounds
        r = radius if m < 3 else 0.004
        count = 150 if m < 3 else 40  # the numpy oracle is brute force over the ball's 1280 triangles
        centres.append(rng.uniform(lower - 1.2 * r, upper + 1.2 * r, size=(count, 3)))
        owner += [m] * count
    centres = np.concatenate(centres)
    radii = np.where(np.array(owner) < 3, radius, 0.004)
    n = len(centres)
    n_walls = 12
    centre_field = ti.Vector.field(3, float, shape=n)
    radius_field = ti.field(float, shape=n)
    overlap = ti.field(float, shape=(n_walls, n))
    normal = ti.Vector.field(3, float, shape=(n_walls, n))
    centre_field.from_numpy(centres)
    radius_field.from_numpy(radii)

    @ti.kernel
    def evaluate():
        for w, i in overlap:
            o, nrm = walls.slot_contact(w, centre_field[i], radius_field[i])
            overlap[w, i] = o
            normal[w, i] = nrm

    evaluate()
    got_overlap = overlap.to_numpy()
    got_normal = normal.to_numpy()
    assert walls.overflow[None] == 0
    assert np.all(got_overlap[[0, 1, 11]] == 0.0)  # not mesh slots
    checked = 0
    rtol = _tolerance_for_precision()
    for i in range(n):
        m = owner[i]
        expected = mesh_sphere_contacts(meshes[m], centres[i], radii[i])
        for k in range(slots[m]):
            w = first_walls[m] + k
            if k < len(expected):
                assert got_overlap[w, i] == pytest.approx(expected[k]["overlap"], rel=rtol, abs=rtol * radii[i])
                # in f32 the snapping band (~1e-6 m here) can pick a neighbouring feature
                # whose normal differs by band/distance ~ 3e-4; f64 agrees to round-off
                np.testing.assert_allclose(got_normal[w, i], expected[k]["normal"], rtol=rtol,
                                           atol=rtol if rtol < 1e-6 else 1e-3)
                checked += 1
            else:
                assert got_overlap[w, i] == 0.0
    assert checked > 150
