"""Test devices: the drop-weight striker's start and the projection speed (Tavares 2022, Eqs. 1-2).

A drop-weight run does not simulate the free fall: the striker starts a
small gap above the highest particle top with the speed that makes it
arrive with exactly sqrt(2 g h), the speed after falling the net drop
height h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def drop_height_for_energy(specific_energy: float, striker_mass: float, particle_mass: float,
                           g: float) -> float:
    """Net drop height h [m] giving the specific impact energy Ek [J/kg].

    Tavares 2022, Eq. 2: Ek = m g h / m̄p, so h = Ek m̄p / (m g); m the striker
    mass [kg], m̄p the (mean) particle mass [kg], g [m/s²].
    """
    return specific_energy * particle_mass / (striker_mass * g)


def specific_energy_of_drop(drop_height: float, striker_mass: float, particle_mass: float,
                            g: float) -> float:
    """Tavares 2022, Eq. 2: Ek = m g h / m̄p [J/kg]."""
    return striker_mass * g * drop_height / particle_mass


def projection_speed(specific_energy: float) -> float:
    """Impact speed [m/s] for a specific energy Ek [J/kg]; Tavares 2022, Eq. 1: Ek = v² / 2."""
    return math.sqrt(2.0 * specific_energy)


@dataclass(frozen=True)
class StrikerStart:
    face_height: float        # z of the striker face at the start [m]
    velocity: float           # z velocity at the start [m/s] (negative: downwards)
    impact_speed: float       # speed on reaching the particles, sqrt(2 g h) [m/s]
    drop_height: float        # net drop height h [m]
    specific_energy: float    # Ek [J/kg] (Eq. 2)
    particle_mass: float      # m̄p used in Eq. 2 [kg]


def striker_start(striker, positions, radii, masses, gravity) -> StrikerStart:
    """Where and how fast the striker starts, for particles (N,3) m, (N,) m, (N,) kg.

    ``striker`` is a :class:`breakdem.scene.model.Striker`; ``gravity`` a
    vector (its z component must be negative: the striker falls along -z).
    The start speed v0 = sqrt(2 g h − 2 g gap) makes the striker reach the top
    particle with exactly sqrt(2 g h) after falling the gap.
    """
    g = -float(gravity[2])
    if g <= 0.0:
        raise ValueError("a drop-weight striker needs gravity along -z (simulation.gravity_m_s2)")
    positions = np.asarray(positions, float).reshape(-1, 3)
    radii = np.asarray(radii, float)
    masses = np.asarray(masses, float)
    if len(radii) == 0:
        raise ValueError("a drop-weight striker needs particles below it")
    top = float(np.max(positions[:, 2] + radii))
    particle_mass = float(masses.mean() if striker.energy_basis == "mean_particle" else masses.sum())
    if striker.drop_height is not None:
        h = striker.drop_height
    else:
        h = drop_height_for_energy(striker.impact_energy, striker.mass, particle_mass, g)
    gap = striker.gap if striker.gap is not None else 0.01 * float(radii.min())
    gap = min(gap, h)    # never start above the drop height
    impact_speed = math.sqrt(2.0 * g * h)
    start_speed = math.sqrt(max(impact_speed ** 2 - 2.0 * g * gap, 0.0))
    return StrikerStart(face_height=top + gap, velocity=-start_speed, impact_speed=impact_speed,
                        drop_height=h, specific_energy=specific_energy_of_drop(h, striker.mass,
                                                                              particle_mass, g),
                        particle_mass=particle_mass)


def target_velocity(target) -> np.ndarray:
    """Velocity [m/s] given to projected particles: −v · normal, v from the target (Eq. 1)."""
    speed = target.impact_velocity if target.impact_velocity is not None \
        else projection_speed(target.impact_energy)
    return -speed * np.asarray(target.normal, float)
