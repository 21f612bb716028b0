"""Large buffers must not change what the engine holds.

Why: on Vulkan over Mesa lavapipe, llvmpipe ends a shader invocation after
65 535 loop iterations in total (``LP_MAX_TGSI_LOOP_ITERATIONS``), so a
serial prefix sum over the bucket table (2 × capacity entries) would lose
every particle of a Simulation with capacity ≥ 16 385 in its set-up
(``P.n_live`` → 0, silently).  The rebuild uses blocked scans
(:mod:`kernels.scan`) and parallel, ranked scatters, and the host checks
that every slot was filed; these tests hold it to that.
"""

import numpy as np
import pytest

pytestmark = pytest.mark.taichi


def test_set_up_keeps_every_particle_at_a_large_capacity(ti_arch):
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=20000, gravity=(0.0, 0.0, -9.81))
    m = sim.add_material("g", 2700.0, 7.0e10, 0.25)
    sim.set_contact(m, m, restitution=0.5)
    sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), m)
    position = np.c_[np.arange(20) * 0.003, np.zeros(20), np.full(20, 0.0011)]
    ids = sim.add_particles(position, 0.001, m)
    sim.set_up()
    sim.step(10)
    assert sorted(sim.particles()["id"].tolist()) == sorted(np.asarray(ids).tolist())


@pytest.mark.parametrize("length", [1, 1023, 1024, 1025, 65535, 65536, 200_003])
def test_blocked_scan_equals_the_serial_sum(ti_arch, length):
    """inclusive_scan gives numpy's cumsum exactly (integers), on both sides of the block size and
    past lavapipe's 65 535-iteration limit; the entry before ``first`` is untouched."""
    import taichi as ti

    from breakdem.kernels.scan import block_count, inclusive_scan

    rng = np.random.default_rng(length)
    counts = rng.integers(0, 7, size=length).astype(np.int32)
    values = ti.field(ti.i32, length + 1)
    scratch = ti.field(ti.i32, block_count(length))

    @ti.kernel
    def scan(n: ti.i32):
        inclusive_scan(values, 1, n, scratch)

    host = np.concatenate([[-5], counts]).astype(np.int32)
    values.from_numpy(host)
    scan(length)
    result = values.to_numpy()
    assert result[0] == -5
    np.testing.assert_array_equal(result[1:], np.cumsum(counts))


def test_the_particle_capacity_grows_by_doubling_and_says_so(ti_arch, caplog):
    """Particles added in batches past the capacity: each growth at least doubles it (a power of
    two), so reaching N from capacity c takes at most log2(N/c) rebuilds of the buffers, each
    reported in the log (a new size compiles the kernels again)."""
    import logging
    import math

    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0.0, 0.0, 0.0))
    m = sim.add_material("g", 2700.0, 7.0e10, 0.25)
    sim.set_contact(m, m, restitution=0.5)
    capacities, total = [sim.capacity], 0
    with caplog.at_level(logging.WARNING, logger="breakdem.engine"):
        for batch in (3, 10, 1, 40, 2):
            position = np.c_[(total + np.arange(batch)) * 0.003, np.zeros(batch), np.zeros(batch)]
            sim.add_particles(position, 0.001, m)
            total += batch
            if sim.capacity != capacities[-1]:
                capacities.append(sim.capacity)
    assert total == 56 and sim.capacity >= total
    growths = [r for r in caplog.records if "particle capacity" in r.getMessage()]
    assert len(growths) == len(capacities) - 1 <= math.ceil(math.log2(total / 4))
    assert all(b >= 2 * a and b & (b - 1) == 0 for a, b in zip(capacities, capacities[1:]))
    assert [f"{a} -> {b}" in r.getMessage() for r, a, b in zip(growths, capacities, capacities[1:])] == \
        [True] * len(growths)
    assert sim.num_particles == total   # (every particle carried over; no step: each size would compile it)
