"""The visiting order of the step's particle loop (kernels/schedule.py) is a permutation: balanced on
the CPU, slot order up to a constant end (the container's capacity) on GPU backends."""

import numpy as np
import pytest

pytestmark = pytest.mark.taichi


@pytest.mark.parametrize("n", [0, 1, 5, 31, 32, 33, 1000, 64000, 99999])
def test_slot_order_visits_every_slot_once(ti_arch, n):
    import taichi as ti
    from breakdem.kernels.schedule import (
        constant_end,
        iteration_count,
        slot_of_iteration,
    )

    capacity = 100032
    visited = ti.field(ti.i32, capacity)

    @ti.kernel
    def fill(n: ti.i32) -> ti.i32:
        for k in range(iteration_count(n, capacity)):
            visited[k] = slot_of_iteration(k, n, capacity)
        return iteration_count(n, capacity)

    count = fill(n)
    balanced = not constant_end(capacity)
    assert balanced == (ti_arch == "cpu")
    assert n <= count <= (n + 32 if balanced else capacity)
    slots = visited.to_numpy()[:count]
    assert len(np.unique(slots)) == count               # no slot twice
    np.testing.assert_array_equal(np.sort(slots[slots < n]), np.arange(n))   # every slot once
    if balanced and n >= 64:
        # a contiguous half of the iterations covers all four quarters of the slots alike
        first_half = slots[: count // 2]
        quarters = np.bincount(np.minimum(first_half[first_half < n] * 4 // n, 3), minlength=4)
        assert quarters.min() >= 0.8 * quarters.max()
