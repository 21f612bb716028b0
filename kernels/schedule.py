"""The order in which a parallel loop visits the particle slots (load balance on the CPU).

Taichi 1.7.4's CPU backend hands each thread a contiguous share of a
range-for (measured: a loop whose first quarter carries 87 % of the work
ran no faster on 2 threads than on 1; with the order below, 1.83× faster).
Slots are sorted by grid cell, so in a settling bed the expensive
particles (many contacts, near the floor) are contiguous, and one thread
got most of them (at step 3500 of the settle scene, the first half of the
slots cost 2.5× the second half).

:func:`slot_of_iteration` cuts the slots into STRIPS × BLOCKS_PER_STRIP
blocks of consecutive slots (memory locality within a block) and visits the
blocks strip by strip in turn (block 0 of every strip, then block 1, ...),
so any contiguous share of the iterations covers every strip alike.  It is a
permutation of the slots, and each particle's update is independent of the
others', so the results do not depend on it (bit for bit).  Measured at step
3500 of the settle scene, N = 64 000, 2 threads: 13.1–13.6 M particle-steps/s
with blocks of 4096 slots in 4 strips against 10.1–11.2 in slot order;
blocks of 64 in 16 strips lost the cache locality (1 thread 30 % slower).
"""

import taichi as ti

STRIPS = 4
BLOCKS_PER_STRIP = 8


@ti.func
def block_size(n):
    return ti.max(1, (n + STRIPS * BLOCKS_PER_STRIP - 1) // (STRIPS * BLOCKS_PER_STRIP))


@ti.func
def iteration_count(n):
    """Number of iterations that cover ``n`` slots (at most 32 more than n: the padding is skipped)."""
    return STRIPS * BLOCKS_PER_STRIP * block_size(n)


@ti.func
def slot_of_iteration(k, n):
    """Slot visited at iteration ``k`` (0 ≤ k < iteration_count(n)); ≥ n for padding iterations."""
    size = block_size(n)
    q = k // size
    block = (q % STRIPS) * BLOCKS_PER_STRIP + q // STRIPS
    return block * size + k % size
