"""Sphere–triangle geometry: analytical cases, kernel vs numpy twin, one contact per shared feature.

References: Ericson, Real-Time Collision Detection (2005) §5.1.5 for the
closest point; the local-minimum contact rule is described in
:mod:`breakdem.geometry.mesh`.
"""

import math

import numpy as np
import pytest

from breakdem.geometry import triangles as tg
from support.meshes import (
    RTOL_F64, at_kernel_precision, cube, flat_fan, flat_square, inside_corner, tolerance_for_precision)

from breakdem.geometry.mesh import mesh_sphere_contacts



def unit_triangle():
    return np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


# --------------------------------------------------------------------------
# analytical cases (numpy twin)
# --------------------------------------------------------------------------

def test_closest_point_regions_of_the_unit_triangle():
    a, b, c = unit_triangle()
    cases = [  # point, expected closest point, region
        ((0.25, 0.25, 2.0), (0.25, 0.25, 0.0), tg.FACE),
        ((-1.0, -1.0, 0.5), (0.0, 0.0, 0.0), tg.VERTEX_A),
        ((2.0, -0.5, 0.0), (1.0, 0.0, 0.0), tg.VERTEX_B),
        ((-0.5, 3.0, 1.0), (0.0, 1.0, 0.0), tg.VERTEX_C),
        ((0.5, -1.0, 1.0), (0.5, 0.0, 0.0), tg.EDGE_AB),
        ((1.0, 1.0, -1.0), (0.5, 0.5, 0.0), tg.EDGE_BC),
        ((-2.0, 0.3, 0.0), (0.0, 0.3, 0.0), tg.EDGE_CA),
    ]
    for p, expected, region in cases:
        q, got = tg.closest_point_on_triangle(np.array(p), a, b, c)
        np.testing.assert_allclose(q, expected, atol=1e-15)
        assert got == region, p


def test_sphere_above_face_centre():
    a, b, c = unit_triangle()
    centroid = (a + b + c) / 3
    radius, height = 0.1, 0.09
    overlap, normal, point, feature = tg.sphere_triangle_contact(
        centroid + [0, 0, height], radius, a, b, c, np.array([0.0, 0.0, 1.0]), 1e-9)
    assert overlap == pytest.approx(radius - height, rel=1e-12)
    np.testing.assert_allclose(normal, [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(point, centroid, atol=1e-15)
    assert feature == tg.FACE
    # two-sided: the same sphere below the triangle is pushed down
    overlap, normal, _, _ = tg.sphere_triangle_contact(
        centroid - [0, 0, height], radius, a, b, c, np.array([0.0, 0.0, 1.0]), 1e-9)
    assert overlap == pytest.approx(radius - height, rel=1e-12)
    np.testing.assert_allclose(normal, [0, 0, -1], atol=1e-15)


def test_sphere_over_an_edge_and_over_a_vertex():
    a, b, c = unit_triangle()
    n = np.array([0.0, 0.0, 1.0])
    radius = 0.1
    # centre 0.06 outside edge ab and 0.05 above the plane: distance √(0.06² + 0.05²)
    overlap, normal, point, feature = tg.sphere_triangle_contact(
        np.array([0.5, -0.06, 0.05]), radius, a, b, c, n, 1e-9)
    distance = math.hypot(0.06, 0.05)
    assert overlap == pytest.approx(radius - distance, rel=1e-12)
    np.testing.assert_allclose(normal, np.array([0.0, -0.06, 0.05]) / distance, rtol=1e-12)
    np.testing.assert_allclose(point, [0.5, 0.0, 0.0], atol=1e-15)
    assert feature == tg.EDGE_AB
    # centre beyond vertex b along the bisector of its exterior angle
    offset = np.array([0.03, -0.04, 0.05])
    overlap, normal, point, feature = tg.sphere_triangle_contact(b + offset, radius, a, b, c, n, 1e-9)
    assert overlap == pytest.approx(radius - np.linalg.norm(offset), rel=1e-12)
    np.testing.assert_allclose(normal, offset / np.linalg.norm(offset), rtol=1e-12)
    assert feature == tg.VERTEX_B


def test_sphere_in_the_plane_of_the_triangle():
    a, b, c = unit_triangle()
    n = np.array([0.0, 0.0, 1.0])
    # outside edge bc, in the plane: in-plane normal, overlap R - distance
    p = np.array([0.5, 0.5, 0.0]) + 0.05 * np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    overlap, normal, point, feature = tg.sphere_triangle_contact(p, 0.1, a, b, c, n, 1e-9)
    assert overlap == pytest.approx(0.05, rel=1e-12)
    np.testing.assert_allclose(normal, [1 / math.sqrt(2), 1 / math.sqrt(2), 0.0], rtol=1e-12)
    assert feature == tg.EDGE_BC
    # centre on the face itself: the direction is undefined, the face normal is used
    overlap, normal, point, feature = tg.sphere_triangle_contact(
        np.array([0.2, 0.2, 0.0]), 0.1, a, b, c, n, 1e-9)
    assert overlap == pytest.approx(0.1, rel=1e-15)
    np.testing.assert_array_equal(normal, n)
    assert feature == tg.FACE


def test_feature_snapping_uses_an_absolute_tolerance():
    a, b, c = unit_triangle()
    assert tg.triangle_feature(np.array([0.5, 1e-10, 0.0]), a, b, c, 1e-9) == tg.EDGE_AB
    assert tg.triangle_feature(np.array([0.5, 1e-8, 0.0]), a, b, c, 1e-9) == tg.FACE
    assert tg.triangle_feature(np.array([1 - 1e-10, 1e-10, 0.0]), a, b, c, 1e-9) == tg.VERTEX_B


# --------------------------------------------------------------------------
# one contact per shared feature (numpy rule)
# --------------------------------------------------------------------------

def single_contact(mesh, center, radius):
    contacts = mesh_sphere_contacts(mesh, np.asarray(center, dtype=float), radius)
    assert len(contacts) == 1, [(c["triangle"], c["kind"], c["feature_id"]) for c in contacts]
    return contacts[0]


@pytest.mark.parametrize("xy, kind", [((0.5, 0.5), tg.KIND_EDGE),      # on the shared diagonal
                                      ((0.0, 0.0), tg.KIND_VERTEX),    # on a vertex of both
                                      ((0.3, 0.3 + 1e-13), tg.KIND_EDGE),  # round-off off the diagonal
                                      ((0.7, 0.2), tg.KIND_FACE)])
def test_flat_square_gives_one_contact_with_the_plane_overlap(xy, kind):
    radius, height = 0.1, 0.08
    contact = single_contact(flat_square(), (*xy, height), radius)
    assert contact["kind"] == kind
    assert contact["overlap"] == pytest.approx(radius - height, rel=1e-12)
    np.testing.assert_allclose(contact["normal"], [0, 0, 1], atol=1e-12)


@pytest.mark.parametrize("angle_deg, offset", [(0.0, 0.0), (45.0, 0.01), (30.0, 0.02), (100.0, 1e-12)])
def test_fan_of_six_triangles_gives_one_contact_near_the_shared_vertex(angle_deg, offset):
    # Over the centre of a fan of six triangles, and off it by less than the
    # contact radius √(2Rδ) = 0.04: the triangle two steps away reports an edge
    # whose own neighbours have no face contact; the local-minimum rule still
    # gives one contact with the plane overlap.
    radius, height = 0.1, 0.092
    phi = math.radians(angle_deg)
    contact = single_contact(flat_fan(), (offset * math.cos(phi), offset * math.sin(phi), height), radius)
    assert contact["overlap"] == pytest.approx(radius - height, rel=1e-12)
    # 1e-12 off the vertex snaps to it (feature tolerance 2e-9 m): the normal then
    # points from the vertex and tilts by offset/height, the documented O(tolerance) error
    np.testing.assert_allclose(contact["normal"], [0, 0, 1], atol=max(1e-12, 2 * offset / height))


def test_cube_diagonal_corner_and_edge_give_one_contact():
    mesh = cube()
    assert mesh.closed and len(mesh.triangles_of_vertex(0)) == 6
    radius = 0.1
    # over the shared diagonal of the top face (z = 1 face split through corner 7)
    contact = single_contact(mesh, (0.5, 0.5, 1.05), radius)
    assert contact["kind"] == tg.KIND_EDGE and contact["overlap"] == pytest.approx(0.05, rel=1e-12)
    # over corner (0,0,0), shared by 6 triangles, on the outward diagonal
    d = 0.06
    contact = single_contact(mesh, -d / math.sqrt(3) * np.ones(3), radius)
    assert (contact["kind"], contact["feature_id"]) == (tg.KIND_VERTEX, 0)
    assert contact["overlap"] == pytest.approx(radius - d, rel=1e-12)
    np.testing.assert_allclose(contact["normal"], -np.ones(3) / math.sqrt(3), rtol=1e-12)
    # over the cube edge y = 0, z = 0 (a convex edge between two faces)
    contact = single_contact(mesh, (0.5, -0.04, -0.03), radius)
    assert contact["kind"] == tg.KIND_EDGE and contact["overlap"] == pytest.approx(0.05, rel=1e-12)
    np.testing.assert_allclose(contact["normal"], [0, -0.8, -0.6], rtol=1e-12)


def test_cube_normals_point_outward():
    mesh = cube()
    centres = mesh.triangle_vertices.mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", mesh.normals, centres - 0.5) > 0)


def test_concave_corner_gives_one_contact_per_wall():
    radius = 0.1
    contacts = mesh_sphere_contacts(inside_corner(), np.array([0.08, 0.5, 0.07]), radius)
    assert sorted(round(c["overlap"], 12) for c in contacts) == [0.02, 0.03]
    # near the crease but touching only the floor: the wall's edge contact is not a local minimum
    contacts = mesh_sphere_contacts(inside_corner(), np.array([0.15, 0.5, 0.07]), radius)
    assert len(contacts) == 1 and contacts[0]["kind"] == tg.KIND_FACE


def random_points_outside(rng, n, lower, upper, margin):
    points = rng.uniform(lower - margin, upper + margin, size=(n, 3))
    return points


def brute_force_distance(mesh, p):
    return min(np.linalg.norm(p - tg.closest_point_on_triangle(p, *mesh.triangle_vertices[t])[0])
               for t in range(mesh.num_triangles))


def test_convex_mesh_gives_exactly_one_contact_with_the_true_distance():
    # Over a closed convex mesh, a sphere outside it with its centre within
    # R of the surface has exactly one local minimum of distance.
    mesh = cube()
    rng = np.random.default_rng(3)
    radius = 0.2
    tested = 0
    for p in rng.uniform(-0.2, 1.2, size=(400, 3)):
        if np.all((p > 0) & (p < 1)):
            continue  # inside
        distance = brute_force_distance(mesh, p)
        if distance >= radius:
            continue
        contact = single_contact(mesh, p, radius)
        assert contact["overlap"] == pytest.approx(radius - distance, rel=1e-12)
        tested += 1
    assert tested > 100


# --------------------------------------------------------------------------
# kernel vs numpy twin
# --------------------------------------------------------------------------

@pytest.mark.taichi
def test_kernel_matches_numpy_twin_on_random_input(ti_arch):
    import taichi as ti
    from breakdem.kernels import triangle_contacts as kt

    rng = np.random.default_rng(11)
    n = 2000
    a, b, c = (rng.normal(size=(n, 3)) for _ in range(3))
    p = rng.normal(scale=1.5, size=(n, 3))
    radius = rng.uniform(0.1, 2.0, size=n)
    face_normal = np.cross(b - a, c - a)
    face_normal /= np.linalg.norm(face_normal, axis=1)[:, None]
    # feature tolerance far above the round-off of a closest point (see
    # kernels/triangle_contacts._f32_floor): 1e-9 m in f64, 1e-5 m in f32
    tolerance = 1e-9 if tolerance_for_precision() == RTOL_F64 else 1e-5
    # points that snap, to exercise triangle_feature's vertex and edge branches
    p[:50] = a[:50] + 1e-11 * rng.normal(size=(50, 3))
    p[50:100] = 0.5 * (a[50:100] + b[50:100])

    fields = {name: ti.Vector.field(3, float, shape=n) for name in ("p", "a", "b", "c", "n", "q", "normal", "point")}
    for name, value in dict(p=p, a=a, b=b, c=c, n=face_normal).items():
        fields[name].from_numpy(value)
    radius_field = ti.field(float, shape=n)
    radius_field.from_numpy(radius)
    overlap = ti.field(float, shape=n)
    region = ti.field(ti.i32, shape=n)
    feature = ti.field(ti.i32, shape=n)

    @ti.kernel
    def evaluate():
        for i in range(n):
            q, r = kt.closest_point_on_triangle(fields["p"][i], fields["a"][i], fields["b"][i], fields["c"][i])
            fields["q"][i] = q
            region[i] = r
            o, nrm, pt, f = kt.sphere_triangle_contact(fields["p"][i], radius_field[i], fields["a"][i],
                                                       fields["b"][i], fields["c"][i], fields["n"][i], tolerance)
            overlap[i] = o
            fields["normal"][i] = nrm
            fields["point"][i] = pt
            feature[i] = f

    evaluate()
    rtol = tolerance_for_precision()
    expected = [tg.sphere_triangle_contact(p[i], radius[i], a[i], b[i], c[i], face_normal[i], tolerance)
                for i in range(n)]
    regions = [tg.closest_point_on_triangle(p[i], a[i], b[i], c[i])[1] for i in range(n)]
    scale = 1.0  # inputs are O(1): absolute differences compared against rtol x scale
    np.testing.assert_allclose(fields["q"].to_numpy(), np.array([e[2] for e in expected]), rtol=rtol, atol=rtol * scale)
    # Ericson's region of a point exactly on an edge (rows 50-99) is edge or
    # face by round-off, differently in numpy and the kernel; that is why the
    # contact rule uses the snapped feature, which must agree everywhere.
    np.testing.assert_array_equal(region.to_numpy()[100:], regions[100:])
    np.testing.assert_allclose(overlap.to_numpy(), [e[0] for e in expected], rtol=rtol, atol=rtol * scale)
    # rows 50-99 put the centre on an edge: its direction is the face normal in
    # f64 (distance 0, below the tolerance) but round-off noise in f32 (the
    # distance is ~1e-7 m in the kernel, 0 in numpy); in f32 they are left out
    first = 0 if rtol == RTOL_F64 else 100
    np.testing.assert_allclose(fields["normal"].to_numpy()[first:], np.array([e[1] for e in expected])[first:],
                               rtol=rtol, atol=rtol)
    np.testing.assert_array_equal(feature.to_numpy(), [e[3] for e in expected])
    # every region and snapped feature kind occurred
    assert set(regions) == set(range(7))
    assert {tg.FEATURE_KIND[e[3]] for e in expected} == {0, 1, 2}


@pytest.mark.taichi
def test_kernel_contact_rule_matches_numpy_rule(ti_arch):
    import taichi as ti
    from breakdem.kernels.triangle_contacts import TriangleMeshFields

    meshes = [at_kernel_precision(m) for m in (flat_square(), flat_fan(), cube(), inside_corner())]
    mesh_fields = TriangleMeshFields(meshes)
    rng = np.random.default_rng(5)
    radius = 0.1
    # centres near each mesh, including exactly over shared features
    centres, owners, special_index = [], [], []
    special = {0: [(0.5, 0.5, 0.08), (0.0, 0.0, 0.05), (1.0, 1.0, 0.02)],
               1: [(0.0, 0.0, 0.092), (0.01 / math.sqrt(2), 0.01 / math.sqrt(2), 0.092)],
               2: [(0.5, 0.5, 1.05), (-0.03, -0.03, -0.03), (0.5, -0.04, -0.03)],
               3: [(0.08, 0.5, 0.07), (0.15, 0.5, 0.07)]}
    for m, mesh in enumerate(meshes):
        lower, upper = mesh.bounds
        if m != 3:  # flat and convex meshes: one contact expected over each shared feature
            special_index += list(range(len(centres), len(centres) + len(special[m])))
        centres += list(special[m]) + list(rng.uniform(lower - 0.1, upper + 0.1, size=(150, 3)))
        owners += [m] * (len(special[m]) + 150)
    centres = np.array(centres)
    owners = np.array(owners, dtype=np.int32)
    n = len(centres)
    centre_field = ti.Vector.field(3, float, shape=n)
    owner_field = ti.field(ti.i32, shape=n)
    count = ti.field(ti.i32, shape=n)
    overlap_sum = ti.field(float, shape=n)
    centre_field.from_numpy(centres)
    owner_field.from_numpy(owners)

    @ti.kernel
    def count_contacts():
        for i in range(n):
            count[i] = 0
            overlap_sum[i] = 0.0
            for t in range(mesh_fields.num_triangles):
                if mesh_fields.body[t] == owner_field[i]:
                    o, nrm, pt, f = mesh_fields.contact(centre_field[i], radius, t)
                    if o > 0.0 and mesh_fields.accepts_contact(centre_field[i], t, f):
                        count[i] += 1
                        overlap_sum[i] += o

    count_contacts()
    expected = [mesh_sphere_contacts(meshes[owners[i]], centres[i], radius) for i in range(n)]
    np.testing.assert_array_equal(count.to_numpy(), [len(e) for e in expected])
    np.testing.assert_allclose(overlap_sum.to_numpy(), [sum(c["overlap"] for c in e) for e in expected],
                               rtol=tolerance_for_precision(), atol=1e-12)
    counts = count.to_numpy()
    assert counts.max() >= 2 and (counts == 1).sum() > 50  # the concave corner and many single contacts
    # the special cases over shared features of flat and convex meshes give one contact each
    assert np.all(counts[special_index] == 1)
