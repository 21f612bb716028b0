"""Time-step refusal, instability stops, bad input: the messages say what happened and what to change."""

import math

import numpy as np
import pytest

from breakdem.contact.timestep import rayleigh_time
from support.materials import STEEL


def _two_spheres(ti_arch, **kwargs):
    from breakdem.engine.simulation import Simulation

    sim = Simulation(arch=ti_arch, capacity=4, gravity=(0, 0, 0), **kwargs)
    rock = sim.add_material("granite", 2700.0, 5.0e10, 0.25)
    sim.set_contact(rock, rock, restitution=0.5, friction=0.5)
    return sim, rock


def test_rayleigh_time_of_the_settle_benchmark():
    """SPEC §4: r = 1 mm, ρ = 2650, E = 5e7, ν = 0.25 gives T_R = 3.942e-5 s."""
    assert rayleigh_time(1.0e-3, 2650.0, 5.0e7, 0.25) == pytest.approx(3.942e-5, rel=1e-3)


@pytest.mark.taichi
def test_automatic_time_step_is_the_safety_fraction_of_the_rayleigh_time(ti_arch):
    sim, rock = _two_spheres(ti_arch, dt_safety=0.15)
    sim.add_particles([[0, 0, 0], [0.01, 0, 0], [0.0, 0.02, 0]], [0.002, 0.004, 0.001], rock)
    assert sim.dt == pytest.approx(0.15 * rayleigh_time(0.001, 2700.0, 5.0e10, 0.25), rel=1e-12)


@pytest.mark.taichi
def test_too_large_user_time_step_is_refused_with_the_limit(ti_arch):
    sim, rock = _two_spheres(ti_arch, dt=1e-3)
    sim.add_particles([[0, 0, 0]], 0.001, rock)
    with pytest.raises(ValueError, match=r"exceeds the stability limit .* Rayleigh time .* use dt <="):
        sim.step(1)


@pytest.mark.taichi
def test_overlap_instability_stops_with_particle_step_and_advice(ti_arch):
    from breakdem.engine.simulation import SimulationUnstable

    sim, rock = _two_spheres(ti_arch, check_interval=10)
    r = 0.001
    # created 30 % overlapping: beyond max_overlap_fraction = 10 % at the first force evaluation
    sim.add_particles([[0, 0, 0], [1.4 * r, 0, 0]], r, rock)
    with pytest.raises(SimulationUnstable, match=r"overlap exceeded .*particle id 0, first at step \d+.*reduce dt"):
        sim.step(20)


@pytest.mark.taichi
def test_leaving_the_domain_stops_the_run(ti_arch):
    from breakdem.engine.simulation import SimulationUnstable

    sim, rock = _two_spheres(ti_arch, domain=((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01)), check_interval=50)
    sim.add_particles([[0, 0, 0]], 0.001, rock, velocity=[[1000.0, 0, 0]])
    with pytest.raises(SimulationUnstable, match=r"left the declared domain \(particle id 0, first at step"):
        sim.run(1e-4)


@pytest.mark.taichi
def test_nan_velocity_stops_the_run(ti_arch):
    from breakdem.engine.simulation import SimulationUnstable

    sim, rock = _two_spheres(ti_arch)
    sim.add_particles([[0, 0, 0]], 0.001, rock, velocity=[[math.nan, 0, 0]])
    with pytest.raises(SimulationUnstable, match=r"NaN or infinite \(particle id 0"):
        sim.step(3)


@pytest.mark.taichi
def test_bad_input_names_the_field(ti_arch):
    sim, rock = _two_spheres(ti_arch)
    with pytest.raises(ValueError, match="radius"):
        sim.add_particles([[0, 0, 0]], -1.0, rock)
    with pytest.raises(ValueError, match="position"):
        sim.add_particles([[0, 0]], 0.001, rock)
    with pytest.raises(ValueError, match="restitution"):
        sim.set_contact(rock, rock, restitution=1.5)
    with pytest.raises(ValueError, match="material"):
        sim.add_particles([[0, 0, 0]], 0.001, 7)
    with pytest.raises(ValueError, match="mass"):
        sim.add_body("rigid")
    other = sim.add_material(*STEEL)
    sim.add_particles([[0, 0, 0], [0.01, 0, 0]], 0.001, [rock, other])
    with pytest.raises(ValueError, match="no contact parameters for materials 'granite' and 'steel'"):
        sim.step(1)
    assert np.isfinite(sim.time)
