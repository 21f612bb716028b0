"""Brick order of a dense grid level's cells (breakdem/engine/cell_order.py) and the slot order it gives.

The numbering must be a permutation (the level keeps its own range of
buckets: no two cells share one, none is lost), be the brick order the
module describes (bricks of w × w rows along x, rows whole and in order
inside a brick), give row-by-row order for w at least the grid, and, in the
engine, sort the particle slots along it, which is what makes the pair
blocks of kernels/pair_blocks.py evaluate fewer pairs twice than row order.
"""

import math

import numpy as np
import pytest

from breakdem.engine.cell_order import brick_ranks, brick_width, bucket_table


def _row_major(dims):
    index = np.arange(int(np.prod(dims)))
    return index % dims[0], (index // dims[0]) % dims[1], index // (dims[0] * dims[1])


@pytest.mark.parametrize("dims, width", [((1, 1, 1), 1), ((5, 1, 1), 2), ((1, 7, 3), 2), ((4, 4, 4), 3),
                                         ((6, 5, 9), 4), ((42, 42, 42), 9), ((200, 3, 17), 5)])
def test_ranks_are_a_permutation_of_the_cells(dims, width):
    rank = brick_ranks(dims, width)
    assert rank.dtype == np.int32 and rank.shape == (int(np.prod(dims)),)
    np.testing.assert_array_equal(np.sort(rank), np.arange(rank.size))


def test_a_width_of_the_whole_grid_is_row_order():
    for width in (8, 9, 2 ** 30):
        np.testing.assert_array_equal(brick_ranks((5, 8, 6), width), np.arange(5 * 8 * 6))


def test_bricks_are_runs_of_whole_rows_in_brick_order():
    dims, w = (5, 10, 7), 4  # partial bricks at the y and z ends
    rank = brick_ranks(dims, w)
    x, y, z = _row_major(dims)
    brick = (z // w) * math.ceil(dims[1] / w) + y // w
    start = 0
    for b in range(brick.max() + 1):
        cells = brick == b
        inside = rank[cells]
        # one brick: one run of consecutive ranks, after the bricks numbered before it
        assert inside.min() == start and inside.max() == start + cells.sum() - 1
        # inside it z, then y, then x fastest: each x row is a run, rows in (z, y) order
        order = np.lexsort((x[cells], y[cells], z[cells]))
        np.testing.assert_array_equal(inside[order], np.arange(start, start + cells.sum()))
        start += cells.sum()


def test_brick_width_makes_a_brick_about_one_block():
    # settle benchmark, N = 64 000, 16 blocks, 42^3 cells: one particle per cell -> 4000 cells per block
    assert brick_width(64000, 16, (42, 42, 42), 1.0) == round(math.sqrt(4000 / 42)) == 10
    assert brick_width(64000, 16, (42, 42, 42), 1.5) == 8
    assert brick_width(64000, 0, (42, 42, 42), 1.0) == 42  # no blocks (GPU scheme): row order
    assert brick_width(10, 16, (42, 42, 42), 1.0) == 1
    assert brick_width(10 ** 8, 2, (42, 30, 20), 1.0) == 30  # (never more than the grid)


def test_bucket_table_offsets_each_dense_level_by_its_base():
    table = bucket_table(64, [(0, (2, 2, 2), 1), (8, (3, 2, 1), 5)])
    np.testing.assert_array_equal(table[:8], brick_ranks((2, 2, 2), 1))
    np.testing.assert_array_equal(table[8:14], 8 + np.arange(6))
    np.testing.assert_array_equal(table[14:], np.arange(14, 64))  # (never read)
    with pytest.raises(ValueError, match="overflows the table"):
        bucket_table(16, [(10, (2, 2, 2), 1)])


def _lattice(nside, radius, seed):
    rng = np.random.default_rng(seed)
    spacing = 2.05 * radius  # nearest neighbours inside the reach 2 r + skin, diagonals outside
    i, j, k = np.meshgrid(*(np.arange(nside),) * 3, indexing="ij")
    x = (np.stack([i, j, k], axis=-1).reshape(-1, 3) + 0.5) * spacing
    return x + rng.uniform(-0.01, 0.01, x.shape) * radius, nside * spacing


def _evaluations(slot_of_pair, size):
    """Contact evaluations of a pair list under the blocks of kernels/pair_blocks.py (1 inside, 2 across)."""
    same = slot_of_pair[:, 0] // size == slot_of_pair[:, 1] // size
    return int(np.sum(np.where(same, 1, 2)))


@pytest.mark.taichi
def test_slots_follow_the_brick_order_and_blocks_evaluate_fewer_pairs_twice(ti_arch):
    from scipy.spatial import cKDTree

    from breakdem.engine.simulation import Simulation

    radius, blocks = 1.0e-3, 16
    x, edge = _lattice(16, radius, seed=3)
    sim = Simulation(arch=ti_arch, capacity=len(x), gravity=(0.0, 0.0, 0.0), pair_blocks=blocks)
    m = sim.add_material("glass", 2500.0, 5.0e7, 0.25)
    sim.set_contact(m, m, restitution=0.5, friction=0.5)
    rng = np.random.default_rng(4)
    sim.add_particles(rng.permutation(x), radius, m)  # (slots start in no spatial order)
    sim.add_box((0, 0, 0), (edge, edge, edge), m)
    sim.step(1)
    n = sim.P.n_live[None]
    G = sim.G
    # (a) the slots are sorted by the brick-order rank of their cell at the build (one dense level)
    assert sim.state.n_levels == 1 and G.linear[0] == 1
    width = G.brick_width[0]
    assert 1 < width < max(G.dims[0][1], G.dims[0][2])  # (bricks, not rows)
    built = sim.P.x_build.to_numpy()[:n]
    cell = np.floor((built - G.origin[0].to_numpy()) / G.cell_size[0]).astype(np.int64)
    dims = G.dims[0].to_numpy()
    rank = brick_ranks(dims, width)[cell[:, 0] + dims[0] * (cell[:, 1] + dims[1] * cell[:, 2])]
    assert np.all(np.diff(rank) >= 0)
    # (b) the engine's evaluated slots are those of the brick slot order ...
    start = G.row_start.to_numpy()[: n + 1]
    evaluated = int(np.sum(G.evaluated_end.to_numpy()[:n] - start[:-1]))
    pairs = cKDTree(built).query_pairs(2 * radius + sim.skin_in_use, output_type="ndarray")
    assert start[-1] == 2 * len(pairs)  # (the list is the brute-force one: 6 neighbours inside)
    size = math.ceil(n / blocks)
    assert evaluated == _evaluations(pairs, size)
    # ... and clearly fewer than row-by-row cell order would give: here a block of 256 slots is a
    # slab about one lattice layer thick, whose vertical pairs all cross into the next block, and
    # a brick is 18 x 3 x 3 cells; 13 652 against 15 136 evaluations (0.59 and 0.66 per list
    # entry; 0.5 is the least possible) when this test was written
    row_major = cell[:, 0] + dims[0] * (cell[:, 1] + dims[1] * cell[:, 2])
    slot_in_row_order = np.empty(n, dtype=np.int64)
    slot_in_row_order[np.argsort(row_major, kind="stable")] = np.arange(n)
    row_order = _evaluations(slot_in_row_order[pairs], size)
    assert evaluated < 0.95 * row_order, (evaluated, row_order)
    assert evaluated / start[-1] < 0.62
