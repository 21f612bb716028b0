"""How well a particle's loading work W measures the energy it absorbs, against the time step.

Two cases, no gravity, granulite (ρ 2700, E 70 GPa, ν 0.25, r 14.45 mm) on steel, e = 0.5:

- ``impact``: the sphere hits a steel plane at v = sqrt(2 Ek); reference e_s · Ek, e_s the
  particle's compliance share (Eq. 9);
- ``drop weight``: the sphere rests on a steel anvil and a rigid steel striker of mass M hits it
  with ½ M V² = Ek m_p (Eq. 2); reference e_s · Ek (the striker's whole energy, less what the
  particle and striker keep at the peak).

Prints W/(e_s Ek m_p) − 1 at the peak of the loading for dt_safety 0.3, 0.2, 0.1, 0.05.

Run: ``python benchmarks/accuracy_loading_work.py [--energy 60]`` (about a minute on 2 cores).
"""

from __future__ import annotations

import argparse

import numpy as np

from breakdem import model
from breakdem.engine.simulation import Simulation

RADIUS = 0.01445
ROCK = ("granulite", 2700.0, 7.0e10, 0.25)
STEEL = ("steel", 7850.0, 2.08e11, 0.3)


def peak_loading_work(dt_safety, striker_mass, energy):
    """(W at the peak [J], the reference e_s Ek m_p [J]) of one impact or drop."""
    sim = Simulation(arch="cpu", gravity=(0, 0, 0), capacity=16, dt_safety=dt_safety, seed=1)
    rock, steel = sim.add_material(*ROCK), sim.add_material(*STEEL)
    for a, b in ((rock, rock), (rock, steel), (steel, steel)):
        sim.set_contact(a, b, restitution=0.5, friction=0.5)
    sim.add_plane((0, 0, 0), (0, 0, 1), steel)
    if striker_mass is None:
        sim.add_particles([[0, 0, RADIUS + 1e-6]], RADIUS, rock, velocity=[[0, 0, -np.sqrt(2 * energy)]])
    else:
        sim.add_particles([[0, 0, RADIUS]], RADIUS, rock)
        mass = sim.particles()["mass"][0]
        speed = np.sqrt(2 * energy * mass / striker_mass)
        sim.add_plane((0, 0, 2 * RADIUS + 1e-6), (0, 0, -1), steel, kinematics="rigid", mass=striker_mass,
                      free_axes=(0, 0, 1), velocity=(0, 0, -speed))
    mass = sim.particles()["mass"][0]
    work = []
    for _ in range(20000):
        sim.step(1)
        work.append(sim.particles()["normal_work_loading"][0])
        if len(work) > 3 and work[-1] == work[-2] == work[-3] > 0 and not sim.contacts()["i"].size:
            break
    share = float(model.energy_share(model.stiffness_ratio(ROCK[2], ROCK[3], STEEL[2], STEEL[3])))
    return max(work), share * energy * mass


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--energy", type=float, default=60.0, help="Ek [J/kg]")
    args = parser.parse_args()
    print(f"Ek = {args.energy:g} J/kg; W / (e_s Ek m_p) - 1 at the peak")
    print("case                     " + "".join(f"  dt_safety {d:<5}" for d in (0.3, 0.2, 0.1, 0.05)))
    for label, mass in (("impact on a plane", None), ("drop weight, M = 5 kg", 5.0), ("drop weight, M = 0.5 kg", 0.5)):
        row = []
        for dt_safety in (0.3, 0.2, 0.1, 0.05):
            work, reference = peak_loading_work(dt_safety, mass, args.energy)
            row.append(work / reference - 1.0)
        print(f"{label:<25}" + "".join(f"  {value:+.2e}      " for value in row))


if __name__ == "__main__":
    main()
