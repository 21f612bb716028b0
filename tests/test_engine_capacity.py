"""A large particle capacity must not change what the engine holds.

Known defect (found 2026-12-14, session 2): on Vulkan over Mesa lavapipe,
a Simulation with capacity ≥ 20000 loses every particle in its set-up
(``P.n_live`` becomes 0; 8000 is fine), silently.  Not yet located (a
driver buffer limit is suspected: the neighbour-grid or list buffers
scale with the capacity).  The test is a strict xfail on Vulkan so that it
turns red once the cause is fixed; CPU must pass.
"""

import os

import numpy as np
import pytest

pytestmark = pytest.mark.taichi

ON_VULKAN = os.environ.get("BREAKDEM_TEST_ARCH", "cpu") == "vulkan"


@pytest.mark.xfail(ON_VULKAN, strict=True,
                   reason="lavapipe: capacity >= 20000 loses every particle in the set-up (open defect)")
def test_set_up_keeps_every_particle_at_a_large_capacity(ti_arch):
    from breakdem.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=20000, gravity=(0.0, 0.0, -9.81))
    m = sim.add_material("g", 2700.0, 7.0e10, 0.25)
    sim.set_contact(m, m, restitution=0.5)
    sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), m)
    position = np.c_[np.arange(20) * 0.003, np.zeros(20), np.full(20, 0.0011)]
    ids = sim.add_particles(position, 0.001, m)
    sim.set_up()
    sim.step(10)
    assert sorted(sim.particles()["id"].tolist()) == sorted(np.asarray(ids).tolist())
