"""Parallel prefix sums that every backend runs correctly (CPU, CUDA, Vulkan over lavapipe).

Mesa's software Vulkan driver (lavapipe/llvmpipe) ends every shader
invocation after 65 535 loop iterations in total, silently
(``LP_MAX_TGSI_LOOP_ITERATIONS``, shared by all loops of the shader).  A
serial loop over a buffer of the particle capacity therefore stops short
there (a capacity ≥ 16 385 would lose every particle at the set-up;
``tests/engine/test_engine_capacity.py``).
On a real GPU a serial loop is also the slowest part of a rebuild.  So no
kernel here loops serially over O(N) items: a scan is done in blocks, each
invocation's trip count bounded by :data:`SCAN_BLOCK` or by the number of
blocks (≤ 65 535 blocks: ≤ 6.7e7 items on lavapipe, unlimited elsewhere).

The result is the same integers as a serial scan (integer sums are exact),
so determinism does not depend on the backend's thread count.
"""

import taichi as ti

from .schedule import loop_end

SCAN_BLOCK = 1024


def block_count(length: int) -> int:
    """Size of the per-block scratch a scan over ``length`` items needs."""
    return (int(length) + SCAN_BLOCK - 1) // SCAN_BLOCK + 1


@ti.func
def inclusive_scan(values: ti.template(), first, count, block_sum: ti.template()):
    """values[first + k] ← Σ_{m ≤ k} values[first + m] for 0 ≤ k < count, in place (i32).

    Three passes: each block scans its own items (parallel over blocks), the
    block totals are scanned serially (one item per block), and every item
    after the first block adds the total of the blocks before it (parallel).
    Must be called at the top level of a kernel (its loops are kernel tasks).
    ``block_sum`` needs :func:`block_count` (count) entries.
    """
    n_blocks = (count + SCAN_BLOCK - 1) // SCAN_BLOCK
    for b in range(loop_end(n_blocks, block_sum.shape[0])):
        if b < n_blocks:
            total = 0
            for k in range(b * SCAN_BLOCK, ti.min(count, (b + 1) * SCAN_BLOCK)):
                total += values[first + k]
                values[first + k] = total
            block_sum[b] = total
    ti.loop_config(serialize=True)
    for b in range(1, n_blocks):
        block_sum[b] += block_sum[b - 1]
    for k in range(SCAN_BLOCK, loop_end(count, ti.static(max(values.shape[0], SCAN_BLOCK + 1)))):
        if k < count:
            values[first + k] += block_sum[k // SCAN_BLOCK - 1]
