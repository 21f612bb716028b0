"""The order in which a dense grid level numbers its cells: bricks of whole x rows.

The neighbour search files particles by bucket and sorts the particle slots
by bucket at every rebuild (:mod:`breakdem.kernels.neighbors`), so the bucket
numbering of a dense level *is* the slot order, and two things depend on it:

- the pair blocks of :mod:`breakdem.kernels.pair_blocks`, runs of n/K
  consecutive slots: a pair inside one block is evaluated once, a pair
  across two blocks twice, so a block should be compact;
- the memory traffic of the step: a particle's partners lie in the 3 × 3
  rows of cells along x around it, and where those rows are runs of
  consecutive slots they are read as a few sequential streams, which the
  hardware prefetches.

Row-by-row numbering (x fastest, then y, then z) keeps the streams, but a
block is then a slab a few cells thick, most of whose pairs cross into the
next block.  A Z-order (Morton) curve makes blocks compact but breaks the
rows.  Here the y–z plane is cut into squares of w × w cells and each square,
taken over the whole x range, is a *brick*: bricks are numbered y-square
fastest, then z-square; inside a brick z, then y, then x (fastest).  A
brick of w² rows is about as many cells as a block holds when w is chosen
from the block size (:func:`brick_width`).

Why bricks and not a space-filling curve: bricks cut the pair evaluations
per neighbour-list entry against plain rows while keeping long streams of
consecutive cells inside a block; a Z-order curve evaluates slightly fewer
pairs, but the streams it breaks cost what the saved evaluations gain.  The
measurements at the settle benchmark's dense state are in
benchmarks/results_settle.md.
"""

import math

import numpy as np


def brick_ranks(dims, width) -> np.ndarray:
    """Rank of every cell of a grid of ``dims`` = (n_x, n_y, n_z) cells in brick order (module docstring).

    ``width`` w ≥ 1: the bricks' extent in y and z [cells] (w ≥ max(n_y, n_z)
    is row-by-row order).  Returned as int32 indexed by the row-major cell
    index x + n_x (y + n_y z), a permutation of 0 … n_x n_y n_z − 1.
    """
    dims = [int(d) for d in dims]
    if min(dims) < 1 or int(width) < 1:
        raise ValueError(f"grid dims and brick width must be >= 1, got dims {dims}, width {width}")
    width = min(int(width), max(dims[1], dims[2]))
    n_x, n_y, n_z = dims
    index = np.arange(n_x * n_y * n_z, dtype=np.int64)
    x, y, z = index % n_x, (index // n_x) % n_y, index // (n_x * n_y)
    # counted directly (no sort): the z-squares before this one hold w whole y–x planes each; the
    # bricks before this one in its z-square are w wide in y and as deep in z as the square
    # (e_z: w, less in the last square); inside the brick, rows of n_x cells in (z, y) order
    # across its own width e_y (w, less in the last y-square)
    depth = np.minimum(width, n_z - (z // width) * width)
    span = np.minimum(width, n_y - (y // width) * width)
    before = (z // width) * width * n_y + (y // width) * width * depth
    rank = (before + (z % width) * span + y % width) * n_x + x
    return rank.astype(np.int32)


def brick_width(particles, blocks, dims, particles_per_cell) -> int:
    """Brick width w [cells] for ``particles`` slots in ``blocks`` blocks (K of pair_blocks; 0: none).

    A block holds n/K particles, n/(K ρ) cells for ρ particles per occupied
    cell; a brick of n_x w² cells holds that many for
    w = √(n / (K ρ n_x)), rounded, at least 1.  With no blocks (K = 0, the
    GPU scheme) the order is row-by-row (w = max(n_y, n_z)).
    """
    dims = [int(d) for d in dims]
    rows = max(dims[1], dims[2])
    if blocks <= 0 or particles <= 0:
        return rows
    cells_per_block = particles / (blocks * max(float(particles_per_cell), 1e-12))
    return int(min(rows, max(1, round(math.sqrt(cells_per_block / dims[0])))))


def bucket_table(table_size, levels) -> np.ndarray:
    """``G.cell_rank``: for every dense level (``base``, ``dims``, ``width``) its cells' buckets base + rank.

    The levels' ranges base … base + cells − 1 of the table do not overlap;
    entries outside them are never read and hold their own index.
    """
    table = np.arange(int(table_size), dtype=np.int32)
    for base, dims, width in levels:
        rank = brick_ranks(dims, width)
        if base + rank.size > table.size:
            raise ValueError(f"a dense level of {rank.size} cells at bucket {base} overflows the table of {table.size}")
        table[base:base + rank.size] = base + rank
    return table
