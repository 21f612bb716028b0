"""Simulation.save_state / load_state: a restored simulation continues bit-for-bit (cpu).

The reference run goes on after its save; the restored one is built the same
way (but with fewer particles and a smaller capacity: the state brings its
own), loaded, and stepped as many steps.  Every array of the final states
must be equal, the host scalars too.  The runs follow each other (the first
is deleted before the second is built) so that the second reuses the pooled
containers and the kernels compiled for them.
"""

import gc
import json

import numpy as np
import pytest
from support.materials import STEEL

pytestmark = pytest.mark.taichi

R = 1.0e-3


def _build(ti_arch, particles=True, capacity=16, max_walls=8):
    from breakdem.engine.simulation import Simulation

    gc.collect()
    sim = Simulation(arch=ti_arch, capacity=capacity, max_walls=max_walls, check_interval=50)
    rock = sim.add_material("rock", 2700.0, 5.0e9, 0.25)
    steel = sim.add_material(*STEEL)
    sim.set_contact(rock, rock, restitution=0.5, friction=0.4, rolling_friction=0.05)
    sim.set_contact(rock, steel, restitution=0.6, friction=0.3)
    sim.add_box((-6 * R, -6 * R, 0.0), (6 * R, 6 * R, 20 * R), steel)
    # a drop weight: a rigid plane guided along z, falling onto the bed
    weight = sim.add_plane((0, 0, 6.3 * R), (0, 0, -1), steel, kinematics="rigid", mass=2e-3,
                           velocity=(0, 0, -0.5), free_axes=(0, 0, 1))
    if particles:
        # a bed with gaps of ~1-3 % of r, stirred: contacts (normal and tangential history) within
        # ~100 steps, the weight arrives after ~150
        rng = np.random.default_rng(3)
        g = np.stack(np.meshgrid(np.arange(-2, 3), np.arange(-2, 3), np.arange(3), indexing="ij"), -1).reshape(-1, 3)
        x = g * 2.02 * R + np.array([0, 0, 1.02 * R])
        r = rng.uniform(0.99, 1.0, len(g)) * R
        sim.add_particles(x, r, rock, velocity=rng.normal(0, 0.3, (len(g), 3)),
                          angular_velocity=rng.normal(0, 300.0, (len(g), 3)))
    return sim, rock, weight


def _add_siblings(sim, rock):
    """Two fragments created overlapping by 0.3 r, registered (pending until the next set-up)."""
    x_b = 2 * R - 0.3 * R
    ids = sim.add_particles([[0, 0, 12 * R], [x_b, 0, 12 * R]], R, rock, velocity=[[0.1, 0, 0], [0.1, 0, 0]])
    sim.add_sibling_overlaps(ids[:1], ids[1:], [2 * R - x_b])
    return ids


def _host(state):
    return json.loads(state["host"].tobytes().decode())


def _assert_states_equal(a, b):
    assert sorted(a) == sorted(b)
    for key in a:
        if key == "host":
            assert _host(a) == _host(b)
        else:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.mark.skipif(__import__("os").environ.get("BREAKDEM_TEST_ARCH", "cpu") != "cpu",
                    reason="bit-for-bit continuation is a cpu property (GPU reductions may differ)")
@pytest.mark.parametrize("pending_siblings", [False, True])
def test_restored_simulation_continues_bit_for_bit(ti_arch, pending_siblings):
    sim, rock, weight = _build(ti_arch)
    sim.step(120)
    contacts = sim.contacts()
    assert np.sum(contacts["j"] >= 0) > 5 and np.any(contacts["tangential_history"] != 0.0)
    if pending_siblings:
        _add_siblings(sim, rock)   # saved with the set-up and the sibling records still pending
        assert sim.save_state()["siblings.pairs"].shape == (1, 2)
    saved = sim.save_state()
    sim.step(180)
    reference = sim.save_state()
    ref_body = sim.body(weight)
    free_fall = -0.5 + sim.gravity[2] * sim.time
    assert abs(ref_body["velocity"][2] - free_fall) > 1e-3   # the weight hit the bed after the save
    assert sim.capacity > 16                          # buffers grew: the state brings its sizes
    del sim
    restored, _, weight2 = _build(ti_arch, particles=False)
    restored.load_state(saved)
    assert restored.step_count == 120 and restored.capacity == _host(saved)["capacity"]
    restored.step(180)
    _assert_states_equal(reference, restored.save_state())
    body = restored.body(weight2)
    for key in ("position", "velocity", "force"):
        np.testing.assert_array_equal(body[key], ref_body[key])
    if pending_siblings:
        assert restored.sibling_overlaps_applied == 1   # the pending record came with the state


def test_load_state_names_the_field_that_does_not_fit(ti_arch):
    sim, rock, _ = _build(ti_arch)
    sim.step(5)
    saved = sim.save_state()
    bad = dict(saved)
    bad["P.radius"] = saved["P.radius"][:-2]
    with pytest.raises(ValueError, match=r"P\.radius has shape"):
        sim.load_state(bad)
    bad = dict(saved)
    del bad["L.initial_overlap"]
    with pytest.raises(ValueError, match=r"L\.initial_overlap missing"):
        sim.load_state(bad)
    other, rock2, _ = _build(ti_arch, particles=False)
    other.add_material("glass", 2500.0, 6.0e10, 0.22)
    with pytest.raises(ValueError, match="built differently .materials"):
        other.load_state(saved)
    sim.load_state(saved)   # its own state: fine


def test_set_body_state_moves_a_body_and_sets_its_velocity(ti_arch):
    sim, rock, weight = _build(ti_arch)
    sim.step(3)
    sim.set_body_state(weight, position=(0.0, 0.0, 9 * R), velocity=(0, 0, -0.25))
    body = sim.body(weight)
    np.testing.assert_allclose(body["position"][2], 9 * R, rtol=1e-15)
    np.testing.assert_array_equal(body["velocity"], [0, 0, -0.25])
    sim.step(1)                 # the set-up recomputes the half-step velocity from it
    assert sim.body(weight)["position"][2] < 9 * R
    with pytest.raises(ValueError, match="fixed body"):
        sim.set_body_state(sim.add_body("fixed"), velocity=(1, 0, 0))


def test_a_state_saved_before_the_brick_cell_order_loads_in_row_order(ti_arch):
    from breakdem.engine.cell_order import brick_ranks

    sim, _, _ = _build(ti_arch, capacity=1024)  # (a bucket table big enough for a dense level)
    sim.step(5)
    assert sim.G.linear[0] == 1
    saved = sim.save_state()
    assert "G.cell_rank" not in saved and "G.brick_width" in saved  # the table is derived, not saved
    older = dict(saved)
    del older["G.brick_width"]  # (format 3 states saved before the brick order have none)
    sim.load_state(older)
    G = sim.G
    assert G.brick_width[0] >= max(G.dims[0][1], G.dims[0][2])  # row order, as those states were sorted
    cells = int(np.prod(G.dims[0].to_numpy()))
    np.testing.assert_array_equal(G.cell_rank.to_numpy()[G.base[0]:G.base[0] + cells], G.base[0] + np.arange(cells))
    sim.step(5)
    sim.load_state(saved)  # and a current state brings its width and the table made from it
    width = G.brick_width[0]
    np.testing.assert_array_equal(G.cell_rank.to_numpy()[G.base[0]:G.base[0] + cells],
                                  G.base[0] + brick_ranks(G.dims[0].to_numpy(), width))
