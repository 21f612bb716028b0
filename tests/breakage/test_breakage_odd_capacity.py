"""Breakage and checkpoints at odd buffer capacities.

kernels/field_group.py pads every 32-bit field of odd length by one entry (a
lavapipe workaround), so at an odd particle capacity ``P.material.to_numpy()``
(i32) is one entry longer than ``P.mass.to_numpy()`` (f64).  (List capacities
are powers of two, never odd.)  Host code that
combines whole copies of such fields fails with "operands could not be
broadcast together"; ``DemBreakage._replace`` (at the first breakage) and
``breakdem.engine.state.load_state`` work on the slots in use.  The scene test runs
``breakdem run scenes/projectile_target.toml --small --set stop.duration_s=1e-3``,
whose small form has an odd particle capacity too.
"""

import csv
import gc
import math
import os

import numpy as np
import pytest
from support.breakage_scenes import POISSON, RADIUS, SHARE, YOUNG, granulite, median_energy, settings
from support.paths import SCENES

pytestmark = pytest.mark.taichi

PRECISION = os.environ.get("BREAKDEM_TEST_PRECISION", "f64")
CAPACITY = 9          # odd: one sphere and room for its (at most 8) fragments, so the buffers never grow


def one_sphere_onto_a_plate(arch, material):
    """One sphere just above a steel plate, moving down at the speed for eEk = 4 E50 (Eqs. 1, 9):
    with σ = 0.2 it breaks on its first impact (P(4 E50) = 1 − 3e-12)."""
    from breakdem.breakage.coupling import DemBreakage
    from breakdem.model.fracture_energy import STEEL_POISSON_RATIO, STEEL_YOUNG_MODULUS
    from breakdem.engine.simulation import Simulation

    gc.collect()    # containers of earlier simulations go back to the pool: compiled kernels are reused
    sim = Simulation(arch=arch, precision=PRECISION, gravity=(0, 0, 0), capacity=CAPACITY, dt_safety=0.1,
                     seed=11)
    m = sim.add_material("granulite", material.density, YOUNG, POISSON)
    steel = sim.add_material("steel", 7800.0, STEEL_YOUNG_MODULUS, STEEL_POISSON_RATIO)
    sim.set_contact(m, steel, restitution=0.5)
    sim.set_contact(m, m, restitution=0.5)
    sim.add_plane((0, 0, 0), (0, 0, 1), steel)
    speed = math.sqrt(2.0 * 4.0 * median_energy(material) / SHARE)
    sim.add_particles([[0.0, 0.0, 1.02 * RADIUS]], RADIUS, m, velocity=[[0.0, 0.0, -speed]])
    chosen = settings(min_resolved_diameter=0.3 * RADIUS, max_progeny_per_parent=CAPACITY - 1,
                      replace_at="fracture")
    return sim, DemBreakage(sim, {m: material}, chosen)


def test_a_particle_breaks_at_an_odd_capacity_and_its_state_round_trips(ti_arch):
    material = granulite(sigma=0.2)
    sim, breakage = one_sphere_onto_a_plate(ti_arch, material)
    # the premise: 32-bit fields carry a padding entry at this capacity
    assert sim.capacity % 2 == 1 and sim.P.material.to_numpy().shape == (sim.capacity + 1,)
    for _ in range(400):
        breakage.step(1)
        if breakage.event_log:
            break
    assert len(breakage.event_log) == 1
    event = breakage.event_log[0]
    # the parent's values were read from its own slot: size, mass and material of the sphere
    rtol = 1e-12 if PRECISION == "f64" else 1e-6
    mass = 4.0 / 3.0 * math.pi * RADIUS ** 3 * material.density
    assert event.particle_id == 0 and event.material == 0 and event.generation == 0
    assert event.diameter == pytest.approx(2 * RADIUS, rel=rtol)
    assert event.mass == pytest.approx(mass, rel=rtol)
    assert event.energy >= event.fracture_energy > 0.0
    after = sim.particles()
    kids = after["parent_id"] == 0
    assert kids.sum() == event.progeny >= 1 and sim.capacity == CAPACITY    # no growth: still odd
    assert math.fsum(after["mass"][kids]) + event.fines_mass == pytest.approx(event.mass, rel=1e-15, abs=0)
    assert abs(breakage.total_mass() - breakage.initial_mass) <= 1e-14 * breakage.initial_mass

    # checkpoint: the engine and breakage states saved at these odd capacities load into a
    # simulation built the same way (on the same containers, zeroed by the pool: no recompiling)
    # and save again identically
    engine_state, breakage_state = sim.save_state(), breakage.save_state()
    total_mass = breakage.total_mass()
    del sim, breakage, after
    twin, twin_breakage = one_sphere_onto_a_plate(ti_arch, material)
    twin.load_state(engine_state)
    twin_breakage.load_state(breakage_state)
    for saved, loaded in ((engine_state, twin.save_state()), (breakage_state, twin_breakage.save_state())):
        assert sorted(loaded) == sorted(saved)
        for key, value in saved.items():
            np.testing.assert_array_equal(loaded[key], value, err_msg=key)
    assert twin_breakage.total_mass() == total_mass


def test_the_projectile_scene_that_crashed_breaks_and_conserves_mass(tmp_path, ti_arch):
    """The small projectile-target form run to 1 ms, as `breakdem run ... --small --set
    stop.duration_s=1e-3` (the command of the issue, which stopped at its first breakage with
    "operands could not be broadcast together with shapes (3,) (4,)").  CPU only: the fault is in
    host code, which the test above runs on every backend, and 2 400 steps take about 10 minutes
    on Mesa's Vulkan."""
    from breakdem.run.runner import run_scene
    from breakdem.scene import load_scene

    if ti_arch != "cpu":
        pytest.skip("host-side fault, covered on every backend by the odd-capacity test above")
    overrides = ["stop.duration_s=1e-3"]
    scene = load_scene(SCENES / "projectile_target.toml", overrides, small=True)
    # the particle capacity as breakdem.run.build sets it: odd, so the 32-bit fields are padded
    capacity = max(scene.particles[0].count, scene.simulation.capacity or 1, scene.breakage.max_particles or 1)
    assert capacity % 2 == 1, "this regression test needs the scene's small form at an odd particle capacity"
    result = run_scene(SCENES / "projectile_target.toml", small=True, progress=False, arch=ti_arch,
                       out=tmp_path / "run", overrides=overrides + [f'simulation.precision="{PRECISION}"'])
    assert not result.interrupted and result.time == pytest.approx(1e-3, rel=1e-3)
    with open(result.directory / "breakage_events.csv") as handle:
        events = list(csv.DictReader(handle))
    assert events and all(float(e["specific_energy_J_kg"]) >= float(e["fracture_energy_J_kg"]) for e in events)
    with open(result.directory / "mass.csv") as handle:
        rows = list(csv.DictReader(handle))
    initial = float(rows[0]["total_mass_kg"])
    last = rows[-1]
    parts = [float(last[k]) for k in ("resolved_mass_kg", "body_fines_mass_kg", "surface_fines_mass_kg")]
    assert parts[1] > 0.0                                   # body-breakage fines
    assert abs(math.fsum(parts) / initial - 1.0) <= 1e-12   # resolved + fines = initial, to round-off
