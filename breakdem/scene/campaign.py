"""A campaign of single-particle tests: the grid of tests, their particles and their devices.

A laboratory characterises a material by series of single-particle tests:
size classes × specific impact energies × replicates.  ``[campaign]`` runs
them side by side in one simulation, one test per *isolation cell*
(:mod:`breakdem.kernels.particles`): particles of different cells never
meet, and each drop-weight striker is a rigid body of its own that acts on
its own cell only (``Simulation.add_cell_planes``), so every test is the
single-particle test it stands for, whatever its neighbours do.

Cells are numbered size class first, then energy, then replicate
(:func:`test_grid`), and laid out on a square grid in the x–y plane,
``cell_pitch`` diameters of the largest class apart (for the picture only:
the isolation does not depend on the distance).  The anvil (drop weight)
or the target plate (impact) is the plane z = 0 facing +z: fixed and flat,
one plane is every cell's anvil.

- ``drop_weight``: the particle rests on the anvil; its striker starts
  just above it with the speed it would have after the net drop height
  h = Ek m_p / (m g) (Tavares 2022, Eq. 2, m_p the particle's own mass);
  h is kept for every impact of the test (a laboratory drops the same
  weight from the same height on the survivors).
- ``impact``: the particle starts ``gap`` above the target moving at
  v = sqrt(2 Ek) towards it (Eq. 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breakdem.scene.model import Campaign


@dataclass(frozen=True)
class TestGrid:
    """Per test (cell) c: its size class, energy and replicate indices, nominal energy, place and size."""

    size_class: np.ndarray        # (C,) index into Campaign.size_classes
    energy_index: np.ndarray      # (C,) index into Campaign.specific_energies
    replicate: np.ndarray         # (C,)
    specific_energy: np.ndarray   # (C,) nominal Ek [J/kg]
    centre: np.ndarray            # (C, 2) x, y of the cell [m]
    diameter: np.ndarray          # (C,) of the cell's particle [m]
    sieves: np.ndarray            # (C, 2) upper, lower sieve of the class [m]

    def __len__(self) -> int:
        return len(self.diameter)


def test_grid(campaign: Campaign, rng: np.random.Generator) -> TestGrid:
    """The campaign's tests in cell order (size class, then energy, then replicate).

    ``rng`` draws the diameters when ``sizing = "uniform"`` (in cell order);
    with ``"geometric_mean"`` every particle of a class has d = sqrt(upper·lower).
    """
    classes, energies, replicates = len(campaign.size_classes), len(campaign.specific_energies), campaign.replicates
    size_class, energy_index, replicate = (a.ravel() for a in np.meshgrid(
        np.arange(classes), np.arange(energies), np.arange(replicates), indexing="ij"))
    sieves = np.array(campaign.size_classes, dtype=float)[size_class]
    if campaign.sizing == "geometric_mean":
        diameter = np.sqrt(sieves[:, 0] * sieves[:, 1])
    else:
        diameter = rng.uniform(sieves[:, 1], sieves[:, 0])
    count = len(diameter)
    side = math.ceil(math.sqrt(count))
    pitch = campaign.cell_pitch * max(upper for upper, _ in campaign.size_classes)
    k = np.arange(count)
    centre = np.c_[(k % side) * pitch, (k // side) * pitch]
    return TestGrid(size_class=size_class, energy_index=energy_index, replicate=replicate,
                    specific_energy=np.asarray(campaign.specific_energies, dtype=float)[energy_index],
                    centre=centre.astype(float), diameter=diameter, sieves=sieves)


def gap(campaign: Campaign, radius: np.ndarray) -> np.ndarray:
    """Start gap [m] between particle and striker face or target: ``gap_m``, or 1 % of the radius."""
    return np.full(len(radius), campaign.gap) if campaign.gap is not None else 0.01 * np.asarray(radius)


def particle_start(campaign: Campaign, grid: TestGrid) -> tuple[np.ndarray, np.ndarray]:
    """Centres (C, 3) [m] and velocities (C, 3) [m/s] of the cells' particles at the start."""
    radius = grid.diameter / 2.0
    position = np.c_[grid.centre, radius]
    velocity = np.zeros((len(grid), 3))
    if campaign.test == "impact":
        position[:, 2] += gap(campaign, radius)
        velocity[:, 2] = -np.sqrt(2.0 * grid.specific_energy)        # Eq. 1: Ek = v² / 2
    return position, velocity

