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

**GPU backends** visit the slots in slot order, and every parallel loop over
the first n slots of a container runs to a *constant* end, the container's
capacity (:func:`loop_end`; the body skips i ≥ n).  Taichi 1.7.4 launches
a range-for whose end is known only at run time as a grid-stride loop of
65 536 threads whatever n is; with a constant end it launches one thread
per slot.  A container's capacity is a Python int, and kernels are compiled
per container anyway (``ti.template()``), so the constant costs no extra
compilation.  Measured on Vulkan over Mesa's lavapipe (2 cores), two
particles: the fused step kernel ran 48 ms with the run-time end and 0.33 ms
with the constant one (``benchmarks/results_small_scenes.md``).
"""

import taichi as ti

STRIPS = 4
BLOCKS_PER_STRIP = 8

# Largest constant loop end (slots): 65 535 work groups of 32 threads, the least any Vulkan device
# allows for a dispatch; a bigger container keeps the run-time end (a grid-stride loop).
MAX_CONSTANT_END = 65535 * 32
_CPU_ARCHS = ("x64", "arm64")


def constant_end(capacity):
    """Whether a loop over a container of ``capacity`` slots runs to the constant end ``capacity``
    (read while a kernel is compiled: True on GPU backends, for capacities up to MAX_CONSTANT_END)."""
    arch = ti.lang.impl.current_cfg().arch
    return arch.name not in _CPU_ARCHS and int(capacity) <= MAX_CONSTANT_END


@ti.func
def loop_end(n, capacity: ti.template()):
    """End of a parallel range-for over the first ``n`` of ``capacity`` slots: ``n`` on the CPU,
    the constant ``capacity`` on GPU backends (:func:`constant_end`): the body must skip i ≥ n."""
    if ti.static(constant_end(capacity)):
        return ti.static(max(int(capacity), 1))  # (a dispatch of no work groups is an error)
    else:
        return n


@ti.func
def block_size(n):
    return ti.max(1, (n + STRIPS * BLOCKS_PER_STRIP - 1) // (STRIPS * BLOCKS_PER_STRIP))


@ti.func
def iteration_count(n, capacity: ti.template()):
    """Number of iterations that cover ``n`` of ``capacity`` slots: on the CPU at most 32 more than n,
    on GPU backends :func:`loop_end` (the padding is skipped)."""
    if ti.static(constant_end(capacity)):
        return capacity
    else:
        return STRIPS * BLOCKS_PER_STRIP * block_size(n)


@ti.func
def slot_of_iteration(k, n, capacity: ti.template()):
    """Slot visited at iteration ``k`` (0 ≤ k < iteration_count(n, capacity)); ≥ n for padding
    iterations.  On GPU backends slot k (no thread gets a contiguous share there)."""
    if ti.static(constant_end(capacity)):
        return k
    else:
        size = block_size(n)
        q = k // size
        block = (q % STRIPS) * BLOCKS_PER_STRIP + q // STRIPS
        return block * size + k % size
