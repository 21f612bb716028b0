"""Triangle-mesh walls through the engine: a mesh of a plane acts like the plane.

One simulation (one kernel compilation) holds every case side by side, far
enough apart not to interact: normal impacts on an infinite plane and on
the bundled anvil mesh (on a face, on a shared diagonal edge, on a shared
grid edge and on a vertex shared by six triangles), and an oblique impact
with friction on the plane and on the mesh, placed so that the contact
point crosses a triangle edge during the contact (the tangential history
must carry over from one triangle to the next).  Also an elastic
(e = 1) head-on impact on a fixed exact sphere surface (ball striker
primitive, ``add_sphere``) against Hertz's sphere–sphere solution.
"""


import numpy as np
import pytest

from breakdem.contact import laws
from breakdem.contact import theory
from support.paths import REPO

ANVIL = REPO / "scenes" / "meshes" / "anvil_plate_80mm.stl"

# Chung & Ooi (2011) test 3 materials: aluminium oxide sphere on a rigid wall
RADIUS = 0.005
SPEED = 1.0


def _sample(sim, ids):
    """Per id (in the order of ``ids``): position, velocity, angular velocity, force; and contact counts."""
    p = sim.particles()
    order = np.argsort(p["id"])
    slot = order[np.searchsorted(p["id"][order], ids)]
    c = sim.contacts()
    counts = np.bincount(c["i"], minlength=len(p["id"]))[slot]
    return p["position"][slot], p["velocity"][slot], p["angular_velocity"][slot], p["force"][slot], counts


@pytest.fixture(scope="module")
def impacts(ti_arch):
    from breakdem.engine.simulation import Simulation


    sim = Simulation(arch=ti_arch, precision="f64", gravity=(0.0, 0.0, 0.0), capacity=16)
    oxide = sim.add_material("aluminium oxide", density=4000.0, young_modulus=3.8e11, poisson_ratio=0.23)
    rigid = sim.add_material("rigid", density=7850.0, young_modulus=float("inf"), poisson_ratio=0.3)
    elastic = sim.add_material("rigid, elastic contact", density=7850.0, young_modulus=float("inf"),
                               poisson_ratio=0.3)
    sim.set_contact(oxide, rigid, restitution=0.5, friction=0.3)
    sim.set_contact(oxide, oxide, restitution=0.5, friction=0.3)
    sim.set_contact(oxide, elastic, restitution=1.0, friction=0.0)
    floor = -0.5
    sim.add_plane((0.0, 0.0, floor), (0.0, 0.0, 1.0), rigid)
    anvil = sim.add_mesh(ANVIL, rigid, contacts_per_particle=1)
    mesh = anvil.mesh
    assert len(mesh.triangles_of_vertex(int(np.argmin(np.linalg.norm(mesh.vertices, axis=1))))) == 6
    # contact points (x, y) on the anvil (grid of 10 mm squares split on the (x+1, y)-(x, y+1) diagonal)
    cases = {
        "face": (-0.08 / 3, -0.08 / 3),            # centroid of the triangle (-0.03,-0.03),(-0.02,-0.03),(-0.03,-0.02)
        "diagonal edge": (0.015, 0.015),           # midpoint of the diagonal (0.02, 0.01)-(0.01, 0.02)
        "grid edge": (-0.02, 0.025),               # midpoint of the grid edge (-0.02, 0.02)-(-0.02, 0.03)
        "vertex": (0.0, 0.0),                      # shared by six triangles
    }
    positions, velocities, names = [], [], []
    for name, (x, y) in cases.items():
        positions.append((x, y, RADIUS))
        velocities.append((0.0, 0.0, -SPEED))
        names.append(name)
    positions.append((0.5, 0.0, floor + RADIUS))     # the same normal impact on the plane
    velocities.append((0.0, 0.0, -SPEED))
    names.append("plane")
    # oblique impact, 1 m/s along x: the contact point travels ~15 µm during the
    # contact; starting 8 µm before the grid edge x = 0.02 it crosses the edge
    positions.append((0.02 - 8e-6, -0.025, RADIUS))
    velocities.append((SPEED, 0.0, -SPEED))
    names.append("oblique mesh")
    positions.append((0.5, 0.1, floor + RADIUS))
    velocities.append((SPEED, 0.0, -SPEED))
    names.append("oblique plane")
    # head-on impact on a fixed sphere surface of radius 25 mm centred at (0.5, 0.3, 0)
    ball_radius = 0.025
    sim.add_sphere((0.5, 0.3, 0.0), ball_radius, elastic)
    positions.append((0.5, 0.3, ball_radius + RADIUS))
    velocities.append((0.0, 0.0, -SPEED))
    names.append("sphere surface")
    ids = sim.add_particles(np.array(positions), RADIUS, oxide, velocity=np.array(velocities))
    series = {k: [] for k in ("position", "velocity", "angular_velocity", "force", "contacts")}
    for _ in range(70):
        sim.step(1)
        for key, value in zip(series, _sample(sim, ids)):
            series[key].append(value)
    out = {k: np.array(v) for k, v in series.items()}  # (steps, particles, ...)
    out["names"] = names
    out["dt"] = sim.dt
    out["ball_radius"] = ball_radius
    return out


def _column(impacts, name):
    return impacts["names"].index(name)


def _summary(impacts, k):
    fz = impacts["force"][:, k, 2]
    return fz.max(), np.count_nonzero(fz > 0.0) * impacts["dt"], impacts["velocity"][-1, k, 2]


@pytest.mark.taichi
@pytest.mark.parametrize("case", ["face", "diagonal edge", "grid edge", "vertex"])
def test_normal_impact_on_mesh_equals_impact_on_plane(impacts, case):
    plane = _summary(impacts, _column(impacts, "plane"))
    mesh = _summary(impacts, _column(impacts, case))
    assert plane[0] > 0 and plane[2] > 0.3 * SPEED  # there was an impact and a rebound
    # The issue asks for 1 %.  The mesh is the plane z = 0 and the local-minimum
    # rule gives it one contact with the plane's overlap and normal, so the two
    # runs agree to round-off; 1e-9 leaves room for the normal of a face
    # computed from float32 STL corners.  A double contact on an edge would
    # double the force (a 100 % error), a missed one remove it.
    for got, expected in zip(mesh, plane):
        assert got == pytest.approx(expected, rel=1e-9)
    assert impacts["contacts"][:, _column(impacts, case)].max() == 1


@pytest.mark.taichi
def test_oblique_impact_across_a_triangle_edge_keeps_the_tangential_history(impacts):
    k_mesh, k_plane = _column(impacts, "oblique mesh"), _column(impacts, "oblique plane")
    start_x = impacts["position"][0, k_mesh, 0] - impacts["position"][0, k_plane, 0]
    x_mesh = impacts["position"][:, k_mesh, 0] - start_x
    in_contact = impacts["contacts"][:, k_mesh] == 1
    # the contact point (below the centre) crossed the grid edge x = 0.02 while in contact
    crossing = x_mesh[in_contact] + start_x
    assert crossing.min() < 0.02 < crossing.max()
    # friction acted (the sphere spins after the impact) ...
    assert abs(impacts["angular_velocity"][-1, k_plane, 1]) > 1.0
    # ... and the mesh run follows the plane run: same forces, rebound and spin
    # (round-off as above: the two spheres sit at different x, so positions round
    # differently; compared against the peak force); a history reset at the edge
    # would change the tangential force by the full spring force
    scale = np.abs(impacts["force"][:, k_plane]).max()
    np.testing.assert_allclose(impacts["force"][:, k_mesh], impacts["force"][:, k_plane], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(impacts["velocity"][-1, k_mesh], impacts["velocity"][-1, k_plane], rtol=1e-9)
    np.testing.assert_allclose(impacts["angular_velocity"][-1, k_mesh], impacts["angular_velocity"][-1, k_plane],
                               rtol=1e-9)


@pytest.mark.taichi
def test_impact_on_a_sphere_surface_follows_hertz_sphere_sphere(impacts):
    k = _column(impacts, "sphere surface")
    Y = laws.effective_youngs_modulus(3.8e11, 0.23, float("inf"), 0.3)
    R_eff = RADIUS * impacts["ball_radius"] / (RADIUS + impacts["ball_radius"])  # not RADIUS: not a flat wall
    mass = 4.0 / 3.0 * np.pi * RADIUS ** 3 * 4000.0
    peak, duration, rebound = _summary(impacts, k)
    assert impacts["contacts"][:, k].max() == 1
    # Verlet with ~30 steps per contact: the peak force sampled once per step
    # lies within (π/30)²/2 ≈ 0.5 % of the true one (measured +0.09 %); the
    # duration is counted in whole steps, ±1 step = 3.3 % (measured −0.2 %);
    # the rebound speed of an elastic contact is exact to O(dt²) (measured
    # 2e-5).  With R* = r (a flat facet, what a triangulated ball gives) the
    # peak would be 3.7 % higher, outside the 0.5 % bound.
    assert peak == pytest.approx(theory.hertz_max_force(Y, R_eff, mass, SPEED), rel=0.005)
    assert duration == pytest.approx(theory.hertz_contact_time(Y, R_eff, mass, SPEED), abs=impacts["dt"])
    assert rebound == pytest.approx(SPEED, rel=1e-3)
