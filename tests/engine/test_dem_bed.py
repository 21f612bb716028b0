"""A bed of 2000 spheres poured into a box comes to rest, reproducibly (bit for bit on the CPU)."""

import numpy as np
import pytest

EDGE, HEIGHT = 0.022, 0.06


REPEATED_CHUNKS = 10  # the determinism check repeats the first 10 of the 50 chunks (1520 steps: the impact on the floor)


def _pour(ti_arch, n_side=10, layers=20, chunks=50):
    """Pour the bed for ``chunks`` × 5 ms; returns the simulation, the kinetic energy after each chunk and
    the particles after REPEATED_CHUNKS chunks."""
    from breakdem.engine.simulation import Simulation

    rng = np.random.default_rng(7)
    spacing = EDGE / n_side
    i, j, k = np.meshgrid(np.arange(n_side), np.arange(n_side), np.arange(layers), indexing="ij")
    centres = (np.stack([i, j, k], axis=-1).reshape(-1, 3) + 0.5) * spacing
    centres[:, 2] += 0.002
    centres += rng.uniform(-0.05, 0.05, centres.shape) * spacing
    radius = rng.uniform(0.85, 1.0, len(centres)) * 0.45 * spacing  # gaps > 0: no initial overlap
    # skin 0.4 mm (~0.45 r): falling at up to 1 m/s the list then lasts ~10 steps
    sim = Simulation(arch=ti_arch, capacity=2048, gravity=(0.0, 0.0, -9.81), skin=4.0e-4,
                     domain=((-0.01, -0.01, -0.01), (EDGE + 0.01, EDGE + 0.01, HEIGHT + 0.01)))
    glass = sim.add_material("soft glass", 2500.0, 2.0e6, 0.3)
    sim.set_contact(glass, glass, restitution=0.3, friction=0.5)
    sim.add_particles(centres, radius, glass)
    sim.add_box((0.0, 0.0, 0.0), (EDGE, EDGE, HEIGHT), glass)
    kinetic = []
    early = None
    for chunk in range(chunks):
        sim.run(0.005)
        kinetic.append(sim.energy()["kinetic_translational"])
        if chunk + 1 == REPEATED_CHUNKS:
            early = sim.particles()
    return sim, np.array(kinetic), early


@pytest.mark.taichi
@pytest.mark.slow
def test_poured_bed_comes_to_rest_inside_the_box_reproducibly(ti_arch):
    if ti_arch != "cpu":
        pytest.skip("7600 + 1520 steps of 2000 spheres: CPU only (CI time); the kernels are those of the other Vulkan tests")
    sim, kinetic, early = _pour(ti_arch)
    p = sim.particles()
    # at rest: the kinetic energy fell to < 0.1 % of its peak (the free-fall peak is ~1e-4 J)
    assert kinetic[-1] < 1e-3 * kinetic.max()
    # nobody left the box (centres inside by at least 90 % of the radius: overlaps with the walls are ~1 %)
    r = p["radius"][:, None]
    x = p["position"]
    assert np.all(x >= 0.9 * r) and np.all(x[:, :2] <= EDGE - 0.9 * r) and np.all(x[:, 2] <= HEIGHT)
    assert sim.num_particles == 2000
    # a sensible bed: solid fraction between loose random packing of frictional spheres and dense packing
    height = np.max(x[:, 2] + p["radius"])
    solid = np.sum(4.0 / 3.0 * np.pi * p["radius"] ** 3) / (EDGE * EDGE * height)
    assert 0.45 < solid < 0.64, solid
    # the same pour again, through the impact on the floor and the first rebuilds: the same state bit for
    # bit (no float atomics, fixed sum orders)
    sim2, kinetic2, early2 = _pour(ti_arch, chunks=REPEATED_CHUNKS)
    order, order2 = np.argsort(early["id"]), np.argsort(early2["id"])
    assert np.abs(early["velocity"]).max() > 0.1   # still moving: the repeat is not of a bed at rest
    for key in ("position", "velocity", "angular_velocity", "force", "normal_work_loading"):
        np.testing.assert_array_equal(early[key][order], early2[key][order2])
    np.testing.assert_array_equal(kinetic[:REPEATED_CHUNKS], kinetic2)
