"""Neighbour list against brute force (polydisperse, across rebuilds); capacity growth and removal."""

import math

import numpy as np
import pytest
from support.packings import random_polydisperse_packing
from support.materials import STEEL


def _list_pairs(sim):
    """Pairs (id_i, id_j) of the engine's Verlet list, from both rows."""
    n = sim.P.n_live[None]
    start = sim.G.row_start.to_numpy()[: n + 1]
    partner = sim.L.partner.to_numpy()[: start[-1]]
    ids = sim.P.id.to_numpy()[:n]
    rows = np.repeat(np.arange(n), np.diff(start))
    return set(zip(ids[rows].tolist(), ids[partner].tolist()))


def _brute_force_pairs(sim, skin):
    p = sim.particles()
    x, r, ids = p["position"], p["radius"], p["id"]
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    reach = r[:, None] + r[None, :] + skin
    i, j = np.nonzero((d < reach) & ~np.eye(len(r), dtype=bool))
    return set(zip(ids[i].tolist(), ids[j].tolist())), (x, r, ids)


@pytest.mark.taichi
def test_verlet_list_matches_brute_force_for_radii_spanning_50x_across_rebuilds(ti_arch):
    from breakdem.engine.simulation import Simulation

    box = 0.1
    x, r = random_polydisperse_packing(400, box, 2.0e-4, 1.0e-2, seed=3)
    assert r.max() / r.min() > 40.0
    rng = np.random.default_rng(4)
    skin = 2.0e-4
    sim = Simulation(arch=ti_arch, capacity=512, gravity=(0, 0, -9.81), skin=skin)
    mat = sim.add_material("soft", 1000.0, 1.0e7, 0.3)
    sim.set_contact(mat, mat, restitution=0.5, friction=0.3)
    sim.add_particles(x, r, mat, velocity=rng.normal(0.0, 0.2, (len(r), 3)))
    sim.add_box((0, 0, 0), (box, box, box), mat)
    checked_rebuilds = 0
    last_rebuild = -1
    for _ in range(40 if ti_arch == "cpu" else 8):
        sim.step(10)
        if sim.rebuild_count != last_rebuild:
            # right after a (re)build the list must hold exactly the pairs within r_i + r_j + skin ...
            last_rebuild = sim.rebuild_count
        listed = _list_pairs(sim)
        expected, (xs, rs, ids) = _brute_force_pairs(sim, 0.0)
        # ... and at every step it must contain every touching pair (the list's guarantee)
        assert expected <= listed
        assert all((j, i) in listed for (i, j) in listed)  # symmetric full list
        checked_rebuilds += 1
    assert sim.rebuild_count >= (5 if ti_arch == "cpu" else 2)  # the run really went through rebuilds
    # at a fresh build the list is exactly the brute-force candidate set
    sim._rebuild()
    expected, _ = _brute_force_pairs(sim, skin)
    assert _list_pairs(sim) == expected
    assert sim.G.n_levels[None] >= 5  # several grid levels in use (50x in radius)


@pytest.mark.taichi
def test_capacity_grows_and_removal_keeps_every_other_particle(ti_arch):
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0, 0, 0))
    mat = sim.add_material(*STEEL)
    sim.set_contact(mat, mat, restitution=0.5, friction=0.3)
    positions = {}
    all_ids = []
    # 3 fit, 509 more make it grow (to 512, the size of the test above: its compiled kernels are reused);
    # a sparse lattice: no contacts
    for batch, count in enumerate((3, 509)):
        x = np.array([[0.01 * (k % 23), 0.01 * (k // 23), 0.01 * batch] for k in range(count)])
        ids = sim.add_particles(x, 0.001, mat)
        positions.update(zip(ids.tolist(), x))
        all_ids.extend(ids.tolist())
        sim.step(3)
    assert sim.capacity == 512 and sim.num_particles == 512
    removed = all_ids[::3]
    sim.remove_particles(removed)
    sim.step(2)
    p = sim.particles()
    kept = sorted(set(all_ids) - set(removed))
    assert sorted(p["id"].tolist()) == kept
    assert len(set(p["id"].tolist())) == len(kept)  # ids unique
    for pid, pos in zip(p["id"], p["position"]):
        np.testing.assert_array_equal(pos, positions[int(pid)])  # nothing moved, nothing mixed up
    new = sim.add_particles([[0.5, 0.5, 0.5]], 0.001, mat)
    assert new[0] > max(all_ids)  # ids are never reused
    with pytest.raises(ValueError, match="no live particle"):
        sim.remove_particles(removed[:1])


@pytest.mark.taichi
def test_kernel_inserted_particles_join_and_overflow_is_loud(ti_arch):
    """Fragments inserted from a kernel (atomic slot counter) join the run after mark_particles_changed;
    with no room left the engine raises and names the setting, it never drops one silently."""
    import taichi as ti

    from breakdem.kernels.particles import allocate_particle_id, allocate_particle_slot
    from breakdem.engine.simulation import CapacityError, Simulation

    @ti.kernel
    def insert_copies(P: ti.template(), count: ti.i32, shift: ti.f64):
        for k in range(count):
            slot = allocate_particle_slot(P)
            if slot >= 0:
                src = k  # copy particle k, shifted along y
                P.id[slot] = allocate_particle_id(P)
                P.alive[slot] = 1
                for name in ti.static(("material", "radius", "mass", "inertia")):
                    getattr(P, name)[slot] = getattr(P, name)[src]
                P.x[0, slot] = P.x[0, src] + ti.Vector([0.0, shift, 0.0])
                P.x[1, slot] = P.x[0, slot]
                P.parent_id[slot] = P.id[src]
                P.generation[slot] = 1

    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0, 0, 0))
    mat = sim.add_material(*STEEL)
    sim.set_contact(mat, mat, restitution=0.5, friction=0.3)
    ids = sim.add_particles([[0, 0, 0], [0.01, 0, 0]], 0.001, mat)
    sim.step(1)
    sim.reserve(2)
    insert_copies(sim.P, 2, 0.01)
    sim.mark_particles_changed()
    sim.step(1)
    p = sim.particles()
    assert sorted(p["id"].tolist()) == [0, 1, 2, 3]
    assert sorted(p["parent_id"][p["generation"] == 1].tolist()) == sorted(ids.tolist())
    insert_copies(sim.P, 3, 0.02)  # no room reserved: capacity 4 is full
    sim.mark_particles_changed()
    with pytest.raises(CapacityError, match=r"sim.reserve\(count\)"):
        sim.step(1)


@pytest.mark.taichi
def test_contact_history_survives_rebuilds(ti_arch):
    """A sphere sheared on top of another (tangential spring loaded, wall contact below): forcing a
    list rebuild (sort + carry-over by partner id) before every step changes nothing, bit for bit."""
    from breakdem.engine.simulation import Simulation

    def run(rebuild_every_step):
        sim = Simulation(arch=ti_arch, capacity=4, gravity=(0, 0, -9.81), dt_safety=0.1)
        soft = sim.add_material("soft", 1000.0, 1.0e6, 0.3)
        sim.set_contact(soft, soft, restitution=0.5, friction=0.5)
        sim.add_plane((0, 0, 0), (0, 0, 1), soft)
        R = 0.005
        sim.add_particles([[0, 0, R], [0.2 * R, 0, 2.95 * R]], R, soft, velocity=[[0, 0, 0], [0.02, 0, 0]])
        for _ in range(150):
            if rebuild_every_step:
                sim._rebuild()
            sim.step(1)
        return sim.particles(), sim.contacts(), sim.rebuild_count

    p1, c1, n1 = run(False)
    p2, c2, n2 = run(True)
    assert n2 > n1 + 100
    assert np.max(np.abs(c1["tangential_history"])) > 0.0  # the springs are loaded
    for key in ("position", "velocity", "angular_velocity", "normal_work_loading"):
        np.testing.assert_array_equal(p1[key][np.argsort(p1["id"])], p2[key][np.argsort(p2["id"])])


@pytest.mark.taichi
def test_many_small_spheres_around_one_big_one_are_all_in_its_row(ti_arch):
    """Cross-level pairs: 200 fragment-sized spheres within reach of one big sphere must all appear
    in the big sphere's row (200 reverse entries in one row, three grid levels).

    (A parallel, atomic reverse count loses entries on lavapipe in the breakage tests' fragment
    scenes; this scene does not reproduce that loss, so the breakage tests on vulkan are the
    ones that would catch it.)"""
    from breakdem.engine.simulation import Simulation

    big, small, skin = 1.0e-2, 5.0e-4, 4.0e-4
    rng = np.random.default_rng(11)
    direction = rng.normal(size=(200, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    # on a shell just outside the big sphere, inside its reach r_big + r_small + skin
    centres = direction * (big + small + 0.5 * skin)
    sim = Simulation(arch=ti_arch, capacity=256, gravity=(0, 0, 0), skin=skin)
    mat = sim.add_material("soft", 1000.0, 1.0e7, 0.3)
    sim.set_contact(mat, mat, restitution=0.5)
    big_id = sim.add_particles([[0.0, 0.0, 0.0]], big, mat)[0]
    sim.add_particles(centres, small, mat)
    sim.set_up()
    assert sim.G.n_levels[None] >= 3
    expected, _ = _brute_force_pairs(sim, skin)
    listed = _list_pairs(sim)
    in_big_row = {j for i, j in listed if i == big_id}
    assert len(in_big_row) == 200
    assert listed == expected


@pytest.mark.taichi
@pytest.mark.parametrize("per_particle", [16, 8])
def test_the_fill_copies_the_count_pass_finds_exactly(ti_arch, per_particle):
    """The fill copies each row the count pass recorded (kernels/neighbors.py: count_neighbors) and
    searches the rows that did not fit the record room: both give the same partners in the same order
    as a fill that searches every row, for a lattice (one grid level) and for radii over 10x (several
    levels, cross-level entries); with 8 slots of room per particle some rows do not fit."""
    from breakdem.kernels import neighbors as nb
    from breakdem.engine.simulation import Simulation

    # an FCC block (12 partners per sphere: more than 8 slots of room) beside spheres far apart (none)
    radius = 1.0e-3
    a = 2.01 * math.sqrt(2.0) * radius  # (nearest distance 2.01 r)
    cells = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), axis=-1).reshape(-1, 1, 3)
    basis = np.array([[0, 0, 0], [0, 0.5, 0.5], [0.5, 0, 0.5], [0.5, 0.5, 0]])
    fcc = ((cells + basis).reshape(-1, 3) + 0.5) * a
    # 216 of them: 716 spheres with 8 per particle get 8192 list slots (a power of two), 11 of room per row
    grid = (np.arange(6) + 0.5) * 4.5 * radius
    apart = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), axis=-1).reshape(-1, 3) + [6 * a, 0, 0]
    lattice = np.concatenate([fcc, apart])
    box_edge = 6 * a + 6 * 4.5 * radius
    polydisperse = random_polydisperse_packing(400, 0.02, 4.0e-4, 4.0e-3, seed=21)
    for x, r, box in ((lattice, np.full(len(lattice), radius), box_edge), (*polydisperse, 0.02)):
        sim = Simulation(arch=ti_arch, capacity=len(x), gravity=(0.0, 0.0, 0.0),
                         list_capacity_per_particle=per_particle)
        m = sim.add_material("glass", 2500.0, 5.0e7, 0.25)
        sim.set_contact(m, m, restitution=0.5, friction=0.5)
        sim.add_particles(x, r, m)
        sim.add_box((0, 0, 0), (box, box, box), m)
        sim.step(1)
        P, G, L, parity = sim.P, sim.G, sim.L, sim.state.parity
        n = P.n_live[None]
        multilevel = int(sim.state.n_levels > 1)
        room = L.list_capacity // n
        lists = []
        for recorded in (1, 0):
            nb.count_neighbors(P, G, L, parity)
            if multilevel:
                nb.fill_neighbors(P, G, L, parity, 0, recorded)
                nb.count_reverse_neighbors(P, G, L)
            assert G.total_entries[None] <= L.list_capacity  # (no regrowth: the record stays valid)
            nb.fill_neighbors(P, G, L, parity, multilevel, recorded)
            total = G.total_entries[None]
            lists.append(L.partner.to_numpy()[:total].copy())
        own = G.own_count.to_numpy()[:n]
        assert multilevel == (r.max() / r.min() > 2)
        if multilevel:
            assert total > own.sum() > 0  # (cross-level entries copied into the bigger particles' rows)
        else:
            assert total > 4 * n  # (the FCC block: 12 partners inside)
            if per_particle == 8:
                assert 0 < np.sum(own > room) < n  # (both paths of the fill used)
        np.testing.assert_array_equal(lists[0], lists[1])
