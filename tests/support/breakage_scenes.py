"""Breakage scenes through real DEM contacts: spheres dropped on a steel plane at the speed that
gives each the wanted absorbed energy (Tavares 2022 Eqs. 1, 9), and the settings and material
the breakage tests share."""

import math

import numpy as np
import pytest

from breakdem import materials, model

from .materials import STEEL

Z = 3.09
RADIUS = 0.005
YOUNG, POISSON = 1.0e10, 0.25      # stiff enough for δ/r < 6 % at 28 m/s
CAPACITY = 8192                     # one size for every test: compiled kernels are reused
SHARE = float(model.energy_share(model.stiffness_ratio(YOUNG, POISSON)))   # against steel


def granulite(**values):
    base = materials.fig17_case()["material"]
    return base.with_values(gamma=3.5, young_modulus=YOUNG, poisson_ratio=POISSON, **values)


def median_energy(material, diameter=2 * RADIUS):
    return float(model.median_fracture_energy(diameter, material.E_inf, material.d0, material.phi,
                                              stiffness_ratio=model.stiffness_ratio(YOUNG, POISSON)))


def impact_scene(material, absorbed_energies, settings, seed=11, ceiling=False, restitution=0.5,
                 spacing=3.0):
    """Spheres spaced apart just above a steel plane, moving down at v = √(2 eEk / e) (Eqs. 1, 9)."""
    from breakdem.breakage.coupling import DemBreakage
    from breakdem.engine.simulation import Simulation

    import gc

    gc.collect()    # the previous test's simulation gives its containers back: no recompilation
    energies = np.asarray(absorbed_energies, dtype=float)
    n = energies.size
    sim = Simulation(arch=arch_under_test(), gravity=(0, 0, 0), capacity=CAPACITY,
                     dt_safety=0.1, seed=seed)
    m = sim.add_material("granulite", material.density, YOUNG, POISSON)
    steel = sim.add_material(*STEEL)
    sim.set_contact(m, steel, restitution=restitution)
    sim.set_contact(m, m, restitution=restitution)
    sim.add_plane((0, 0, 0), (0, 0, 1), steel)
    if ceiling:
        sim.add_plane((0, 0, 2.2 * RADIUS), (0, 0, -1), steel)
    side = int(math.ceil(math.sqrt(n)))
    k = np.arange(n)
    d = 2 * RADIUS
    position = np.c_[(k % side) * spacing * d, (k // side) * spacing * d, np.full(n, 1.02 * RADIUS)]
    velocity = np.zeros((n, 3))
    velocity[:, 2] = -np.sqrt(2.0 * energies / SHARE)
    ids = sim.add_particles(position, RADIUS, m, velocity=velocity)
    return sim, DemBreakage(sim, {m: material}, settings), ids


def arch_under_test():
    """The backend the tests run on (``BREAKDEM_TEST_ARCH``, default cpu)."""
    import os

    return os.environ.get("BREAKDEM_TEST_ARCH", "cpu")


# The statistical tests step thousands of particles for thousands of steps: minutes on Mesa's
# software Vulkan.  They test the model's statistics, which the kernels' laws (tested on every
# backend in test_breakage_kernel_laws.py) and the single-particle tests here carry over.
cpu_only = pytest.mark.skipif(arch_under_test() != "cpu", reason="statistical DEM test: cpu backend only (CI time)")


def law_rtol():
    """Kernel-vs-model tolerance: f64 math, or f32 log/exp/pow where shaders lack 64-bit ones."""
    from breakdem.kernels.breakage import transcendentals_in_f32

    return 1e-5 if transcendentals_in_f32() else 1e-12


def stir(sim, seed=5):
    """Add a random sideways velocity (±2 m/s along x) and spin (±500 rad/s) to every particle."""
    rng = np.random.default_rng(seed)
    P = sim.P
    n = sim.num_particles
    v = P.v.to_numpy()
    v[:n, 0] += rng.uniform(-2, 2, n)
    w = P.w.to_numpy()
    w[:n] = rng.uniform(-500, 500, (n, 3))
    P.v.from_numpy(v)
    P.w.from_numpy(w)


def settings(**values):
    from breakdem.breakage.settings import BreakageSettings

    base = dict(min_resolved_diameter=0.8 * RADIUS, max_progeny_per_parent=8, replace_at="end_of_loading")
    base.update(values)
    return BreakageSettings(**base)


def broken_parents(breakage, ids):
    table = breakage.event_table()
    if not len(breakage.event_log):
        return np.zeros(len(ids), dtype=bool)
    return np.isin(ids, table["particle_id"][table["generation"] == 0])
