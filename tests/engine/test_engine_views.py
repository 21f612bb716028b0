"""``Simulation.contacts()`` (picked out of the list on the device) against a brute-force numpy reference."""

import numpy as np
import pytest


BOX = np.array([0.014, 0.014, 0.03])


def _jostled_lattice(ti_arch):
    """294 spheres, r 0.85–1 mm, on a 2 mm lattice in a box, jostled and falling: many contacts."""
    from breakdem.engine.simulation import Simulation

    rng = np.random.default_rng(11)
    grid = np.stack(np.meshgrid(np.arange(7), np.arange(7), np.arange(6), indexing="ij"), -1).reshape(-1, 3)
    x = 1.0e-3 + 2.0e-3 * grid
    r = rng.uniform(0.85e-3, 1.0e-3, len(x))
    sim = Simulation(arch=ti_arch, capacity=512, gravity=(0, 0, -9.81), skin=2.0e-4)
    mat = sim.add_material("soft", 2500.0, 1.0e7, 0.3)
    sim.set_contact(mat, mat, restitution=0.5, friction=0.4)
    sim.add_particles(x, r, mat, velocity=rng.normal(0.0, 0.05, (len(r), 3)))
    sim.add_box((0, 0, 0), tuple(BOX), mat)
    sim.step(1500 if ti_arch == "cpu" else 600)
    return sim


def _slot_of(sim, i, j):
    """List slot of partner j in row i (the engine's own storage, read back whole)."""
    start = sim.G.row_start.to_numpy()
    partner = sim.L.partner.to_numpy()
    row = partner[start[i]:start[i + 1]]
    (k,) = np.nonzero(row == j)
    assert len(k) == 1
    return start[i] + k[0]


@pytest.mark.taichi
def test_contacts_are_every_overlapping_pair_and_plane_with_the_stored_history(ti_arch):
    sim = _jostled_lattice(ti_arch)
    p, c = sim.particles(), sim.contacts()
    x, r = p["position"], p["radius"]
    # reference pairs: every i < j with r_i + r_j − |x_i − x_j| > 0, by brute force
    d = x[:, None, :] - x[None, :, :]
    overlap = r[:, None] + r[None, :] - np.linalg.norm(d, axis=2)
    ref_i, ref_j = np.nonzero(np.triu(overlap > 0.0, k=1))
    is_pair = c["j"] >= 0
    assert len(ref_i) > 40, "the bed is not in contact: the test would check little"
    got = sorted(zip(c["i"][is_pair].tolist(), c["j"][is_pair].tolist()))
    assert got == sorted(zip(ref_i.tolist(), ref_j.tolist()))
    order = np.lexsort((c["j"][is_pair], c["i"][is_pair]))
    ci, cj = c["i"][is_pair][order], c["j"][is_pair][order]
    # overlap and normal: the same expression in Taichi and numpy, up to the rounding of |d|
    # (a few ulps of the radii, 1e-12 r here)
    tol = 1e-12 * r.max()
    np.testing.assert_allclose(c["overlap"][is_pair][order], overlap[ci, cj], rtol=0, atol=tol)
    unit = d[ci, cj] / np.linalg.norm(d[ci, cj], axis=1)[:, None]
    np.testing.assert_allclose(c["normal"][is_pair][order], unit, rtol=0, atol=1e-12)
    # the history is a copy of the list slot's: bit for bit
    L = sim.L
    fields = {"normal_force": L.normal_force_prev.to_numpy(), "work": L.work.to_numpy(),
              "tangential_force": L.tangential_force.to_numpy(), "tangential_history": L.xi.to_numpy()}
    assert np.count_nonzero(np.linalg.norm(fields["tangential_history"], axis=1)) > 20   # friction is in play
    for k in range(len(ci)):
        s = _slot_of(sim, ci[k], cj[k])
        for key, stored in fields.items():
            np.testing.assert_array_equal(c[key][is_pair][order][k], stored[s])
    # planes: the six faces of the box, normals pointing inwards
    box_min, box_max = np.zeros(3), BOX
    ref = []   # one entry per (plane, particle) contact: a particle in a corner touches two
    for w in range(6):
        axis, upper = w // 2, w % 2
        distance = box_max[axis] - x[:, axis] if upper else x[:, axis] - box_min[axis]
        for i in np.nonzero((distance > 0.0) & (r - distance > 0.0))[0]:
            ref.append(int(i))
    walls = ~is_pair
    assert len(ref) > 10
    assert sorted(c["i"][walls].tolist()) == sorted(ref)
    H = sim.H
    wall_fields = {"normal_force": H.normal_force_prev.to_numpy(), "work": H.work.to_numpy(),
                   "tangential_force": H.tangential_force.to_numpy(), "tangential_history": H.xi.to_numpy()}
    normals = sim.S.plane_normal.to_numpy()
    for k in np.nonzero(walls)[0]:
        w, i = -1 - c["j"][k], c["i"][k]
        np.testing.assert_array_equal(c["normal"][k], normals[w])
        assert abs(c["overlap"][k] - (r[i] - (x[i] - sim.S.plane_point.to_numpy()[w]) @ normals[w])) < tol
        for key, stored in wall_fields.items():
            np.testing.assert_array_equal(c[key][k], stored[w, i])


def test_the_first_contacts_compile_nothing_the_contact_free_read_out_did_not(ti_arch):
    """contacts() (and the energies built on it) launches every one of its kernels even with nothing
    to copy: a read-out before any contact compiles what a later one, with pair and wall contacts,
    needs (a run's first contact, mid-run, is then not a compilation; the settle benchmark's timed
    window read 30 ms of it)."""
    from taichi.lang import kernel_impl

    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=8, gravity=(0, 0, -9.81))
    mat = sim.add_material("soft", 2500.0, 1.0e7, 0.3)
    sim.set_contact(mat, mat, restitution=0.5, friction=0.4)
    sim.add_particles([(0.0, 0.0, 1.5e-3), (0.0, 0.0, 3.6e-3)], [1e-3, 1e-3], mat)
    sim.add_plane((0, 0, 0), (0, 0, 1), mat)
    sim.step(1)
    assert len(sim.contacts()["i"]) == 0
    sim.energy()
    instantiated = []
    materialize = kernel_impl.Kernel.materialize

    def counting(self, key=None, args=None, arg_features=None):
        before = len(self.compiled_kernels)
        materialize(self, key, args, arg_features)
        if len(self.compiled_kernels) > before:
            instantiated.append(self.func.__name__)

    kernel_impl.Kernel.materialize = counting
    try:
        while len(sim.contacts()["i"]) < 2:      # the lower sphere lands, the upper lands on it
            sim.step(200)
            assert sim.time < 0.1, "the spheres never met"
        contacts = sim.contacts()
        sim.energy()
    finally:
        kernel_impl.Kernel.materialize = materialize
    assert set(contacts["j"] >= 0) == {True, False}, "a pair and a wall contact"
    assert [k for k in instantiated if k not in ("compute_forces_and_advance", "advance_serially")] == []
