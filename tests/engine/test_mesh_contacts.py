"""Mesh-wall slots and broad phase (kernels/mesh_contacts.py) against the numpy contact rule."""

import numpy as np
import pytest

from breakdem.geometry.mesh import load_mesh, mesh_sphere_contacts

from support.meshes import at_kernel_precision, cube, flat_fan, inside_corner, tolerance_for_precision
from support.paths import REPO

MESHES = "scenes/meshes"


@pytest.mark.taichi
def test_slots_list_the_accepted_contacts_in_triangle_order(ti_arch):

    import taichi as ti
    from breakdem.kernels.mesh_contacts import MeshWalls

    ball = load_mesh(REPO / MESHES / "ball_striker_r25mm.stl")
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
    rtol = tolerance_for_precision()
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


@pytest.mark.taichi
def test_read_out_of_mesh_and_sphere_walls(ti_arch):
    """mesh_slot_geometry (what contacts() reads) on stand-ins of the engine's particle and wall tables."""
    import taichi as ti
    from breakdem.kernels.mesh_contacts import MESH, SPHERE, MeshWalls, mesh_slot_geometry

    from breakdem.kernels.field_group import FieldGroup, real_type

    class Particles:  # the fields (and capacity) of the engine's ParticleState that slot_geometry reads
        def __init__(self, x, r):
            self.capacity = len(r)
            g = self.group = FieldGroup()
            g.vector(self, "x", real_type(), (2, len(r)))
            g.scalar(self, "radius", real_type(), len(r))
            g.finalize()
            self.x.from_numpy(np.stack([x, x]))
            self.radius.from_numpy(r)

    class Walls:  # the fields (and capacity) of the engine's WallSet that slot_geometry reads
        def __init__(self, kinds, bodies, displacement):
            n = len(kinds)
            self.max_walls = n
            g = self.group = FieldGroup()
            g.scalar(self, "n_walls", ti.i32, ())
            g.scalar(self, "wall_kind", ti.i32, n)
            g.scalar(self, "wall_body", ti.i32, n)
            g.vector(self, "displacement", real_type(), len(displacement))
            g.finalize()
            self.n_walls[None] = n
            self.wall_kind.from_numpy(np.array(kinds, dtype=np.int32))
            self.wall_body.from_numpy(np.array(bodies, dtype=np.int32))
            self.displacement.from_numpy(np.array(displacement, dtype=float))

    # wall 0 a plane (not read here), walls 1-2 the cube's slots (body 0, moved by +1 in x),
    # wall 3 a sphere of radius 0.5 at (0, 3, 0) in body 1's frame (body moved by +1 in z)
    shift = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    walls = MeshWalls([cube()], [1], [2], reach=0.2, spheres=[(3, (0.0, 3.0, 0.0), 0.5)])
    S = Walls([0, MESH, MESH, SPHERE], [0, 0, 0, 1], shift)
    x = np.array([[1.5, 0.5, 1.1], [0.0, 3.0, 1.6], [5.0, 5.0, 5.0]])
    r = np.array([0.2, 0.15, 0.1])
    P = Particles(x, r)
    overlap = np.zeros((4, 3))
    normal = np.zeros((4, 3, 3))
    mesh_slot_geometry(walls, P, S, 1, 3, overlap, normal)
    rtol = tolerance_for_precision()
    # particle 0 sits 0.1 above the top face of the moved cube: one contact, slot 0
    assert overlap[1, 0] == pytest.approx(0.1, rel=rtol * 1e3)
    np.testing.assert_allclose(normal[1, 0], [0, 0, 1], atol=rtol * 10)
    # particle 1 is 0.6 above the sphere's centre: δ = 0.15 + 0.5 − 0.6
    assert overlap[3, 1] == pytest.approx(0.05, rel=rtol * 1e3)
    np.testing.assert_allclose(normal[3, 1], [0, 0, 1], atol=rtol * 10)
    # nothing else touches: no second cube slot, no plane read-out, particle 2 far away
    mask = np.ones_like(overlap, dtype=bool)
    mask[1, 0] = mask[3, 1] = False
    assert np.all(overlap[mask] <= 0.0)


@pytest.mark.taichi
def test_surface_tables_read_back_as_written(ti_arch):
    """Every table of MeshWalls and TriangleMeshFields holds what the host wrote.

    Guards a Taichi 1.7.4 Vulkan fault (kernels/triangle_contacts.even): in
    trees with i32 fields of odd lengths, fields were corrupted (a ball
    striker's wall index read back the bits of its radius, which made the
    sphere surface invisible in a drop-weight run on lavapipe).
    """
    from breakdem.kernels.mesh_contacts import MeshWalls


    # two anvils and a ball: the set in which the fault showed
    anvil = load_mesh(REPO / MESHES / "anvil_plate_80mm.stl")
    walls = MeshWalls([anvil, anvil], [0, 1], [1, 1], reach=0.015, spheres=[(2, (0.6, 0.0, 0.0539), 0.025)])
    for owner in (walls, walls.triangles):
        host = owner._host_tables() if owner is walls else owner.host
        for name, values in host.items():
            np.testing.assert_array_equal(getattr(owner, name).to_numpy(), values, err_msg=name)
    assert walls.sphere_wall.to_numpy()[0] == 2 and walls.sphere_radius.to_numpy()[0] == 0.025
    # the placeholder of a simulation without meshes or spheres
    empty = MeshWalls()
    for name, values in empty._host_tables().items():
        np.testing.assert_array_equal(getattr(empty, name).to_numpy(), values, err_msg=name)
    assert empty.n_meshes[None] == 0 and empty.n_spheres[None] == 0
