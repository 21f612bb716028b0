"""Initial particles of a scene's populations: sizes and non-overlapping positions (numpy only).

:func:`place_particles` turns the ``[[particles]]`` populations of a Scene
into arrays (SI) ready for ``Simulation.add_particles``.  All randomness
comes from one ``numpy.random.Generator`` seeded with the scene's seed, so
the same scene and seed give the same particles.

- ``single``: as given.
- ``size_class``: ``count`` diameters (the class's geometric mean, or
  uniform between the sieves), placed by random sequential addition without
  overlap inside the region.
- a ``[campaign]``: one particle per test, each in its own isolation cell
  (:func:`breakdem.scene.campaign.particle_start`).
- ``bed``: diameters drawn so that the expected mass in each class is its
  mass fraction (a particle of class i is drawn with probability
  proportional to w_i / d_i³, d_i the class's geometric mean; its diameter
  uniform between the class's sieves), until ``count`` particles or
  ``mass_kg`` is reached; ``packed`` places them by random sequential
  addition, largest first, ``poured`` on a cubic lattice from the bottom of
  the region (they fall and settle during ``settle_time_s``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from breakdem.scene import campaign
from breakdem.scene.model import Bed, Scene, SingleParticle, SizeClassParticles

# Random sequential addition gives up after this many tries per particle: a
# region that cannot take the particles loosely is a scene mistake, reported.
MAX_TRIES_PER_PARTICLE = 2000


class PlacementError(ValueError):
    """Particles that do not fit their region; ``path`` names the population (``particles[0]``)."""

    def __init__(self, path: str, message: str):
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}")


@dataclass
class PlacedParticles:
    position: np.ndarray          # (N, 3) m
    radius: np.ndarray            # (N,) m
    velocity: np.ndarray          # (N, 3) m/s
    angular_velocity: np.ndarray  # (N, 3) rad/s
    material: list                # (N,) material names
    population: np.ndarray        # (N,) index of the [[particles]] entry (0 in a campaign)
    cell: np.ndarray | None = None    # (N,) isolation cell (a campaign's test), None: all in cell 0
    grid: object = None               # a campaign's breakdem.scene.campaign.TestGrid

    def __len__(self) -> int:
        return len(self.radius)

    def mass(self, densities: dict) -> np.ndarray:
        """Sphere masses [kg] for ``densities`` (material name -> kg/m³)."""
        rho = np.array([densities[m] for m in self.material], dtype=np.float64)
        return rho * 4.0 / 3.0 * np.pi * self.radius ** 3


def _random_sequential(radii, lower, upper, rng, placed_pos, placed_rad, label):
    """Positions for ``radii`` inside [lower, upper] overlapping neither each other nor the placed."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    pos_list = list(placed_pos)
    rad_list = list(placed_rad)
    out = np.empty((len(radii), 3))
    for k, r in enumerate(radii):
        lo, hi = lower + r, upper - r
        if np.any(lo > hi):
            raise PlacementError(label, f"a particle of radius {r:g} m does not fit the region "
                                 f"{lower.tolist()} .. {upper.tolist()} m; enlarge the region")
        existing_pos = np.array(pos_list).reshape(-1, 3)
        existing_rad = np.array(rad_list)
        for _ in range(MAX_TRIES_PER_PARTICLE):
            candidate = rng.uniform(lo, hi)
            if len(existing_rad) == 0 or np.all(
                    np.linalg.norm(existing_pos - candidate, axis=1) >= existing_rad + r):
                break
        else:
            raise PlacementError(label, f"could not place particle {k + 1} of {len(radii)} without "
                                 f"overlap after {MAX_TRIES_PER_PARTICLE} tries; enlarge the region "
                                 "or place fewer particles")
        out[k] = candidate
        pos_list.append(candidate)
        rad_list.append(r)
    return out


def _lattice(radii, lower, upper, label):
    """Cubic lattice of spacing = the largest diameter, filled from the bottom (z) up."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    spacing = 2.0 * float(np.max(radii)) * 1.01
    counts = np.floor((upper - lower) / spacing).astype(int)
    if np.any(counts < 1) or np.prod(counts) < len(radii):
        raise PlacementError(label, f"a lattice of spacing {spacing:g} m in the region holds "
                             f"{max(int(np.prod(np.maximum(counts, 0))), 0)} particles, not "
                             f"{len(radii)}; enlarge the region (taller for a poured bed)")
    iz, iy, ix = np.unravel_index(np.arange(len(radii)), (counts[2], counts[1], counts[0]))
    return lower + spacing * (np.stack([ix, iy, iz], axis=1) + 0.5)


def _bed_diameters(bed: Bed, density: float, rng) -> np.ndarray:
    sieves = np.asarray(bed.sieves)
    upper, lower = sieves[:-1], sieves[1:]
    weights = np.asarray(bed.mass_fractions) / np.sqrt(upper * lower) ** 3
    probability = weights / weights.sum()
    diameters: list[float] = []
    total_mass = 0.0
    while True:
        if bed.count is not None and len(diameters) >= bed.count:
            break
        if bed.mass is not None and total_mass >= bed.mass:
            break
        i = rng.choice(len(probability), p=probability)
        d = rng.uniform(lower[i], upper[i])
        diameters.append(d)
        total_mass += density * np.pi / 6.0 * d ** 3
    return np.array(diameters)


def place_particles(scene: Scene, rng: np.random.Generator | None = None) -> PlacedParticles:
    """The initial particles of every population of ``scene``, non-overlapping, in SI."""
    rng = rng if rng is not None else np.random.default_rng(scene.simulation.seed)
    if scene.campaign is not None:
        return _campaign_particles(scene, rng)
    positions, radii, velocities, spins, materials, populations = [], [], [], [], [], []
    all_pos = np.zeros((0, 3))
    all_rad = np.zeros(0)
    for index, pop in enumerate(scene.particles):
        label = f"particles[{index}]"
        if isinstance(pop, SingleParticle):
            pos = np.array([pop.position])
            rad = np.array([pop.radius])
            vel = np.array([pop.velocity])
            spin = np.array([pop.angular_velocity])
        elif isinstance(pop, SizeClassParticles):
            if pop.sizing == "geometric_mean":
                diameters = np.full(pop.count, np.sqrt(pop.sieve_upper * pop.sieve_lower))
            else:
                diameters = rng.uniform(pop.sieve_lower, pop.sieve_upper, pop.count)
            rad = diameters / 2.0
            pos = _random_sequential(rad, pop.region_lower, pop.region_upper, rng, all_pos, all_rad, label)
            vel = np.tile(pop.velocity, (pop.count, 1))
            spin = np.zeros((pop.count, 3))
        elif isinstance(pop, Bed):
            density = scene.materials[pop.material].density
            rad = np.sort(_bed_diameters(pop, density, rng))[::-1] / 2.0   # largest first
            if pop.placement == "packed":
                pos = _random_sequential(rad, pop.region_lower, pop.region_upper, rng, all_pos,
                                         all_rad, label)
            else:
                pos = _lattice(rad, pop.region_lower, pop.region_upper, label)
            vel = np.zeros((len(rad), 3))
            spin = np.zeros((len(rad), 3))
        else:  # pragma: no cover - the schema admits no other kind
            raise TypeError(pop)
        positions.append(pos)
        radii.append(rad)
        velocities.append(vel)
        spins.append(spin)
        materials += [pop.material] * len(rad)
        populations.append(np.full(len(rad), index))
        all_pos = np.concatenate([all_pos, pos])
        all_rad = np.concatenate([all_rad, rad])
    return PlacedParticles(
        position=np.concatenate(positions), radius=np.concatenate(radii),
        velocity=np.concatenate(velocities).astype(float),
        angular_velocity=np.concatenate(spins).astype(float),
        material=materials, population=np.concatenate(populations))


def _campaign_particles(scene: Scene, rng: np.random.Generator) -> PlacedParticles:
    """One particle per test of the campaign, in its own cell (:mod:`breakdem.scene.campaign`)."""
    grid = campaign.test_grid(scene.campaign, rng)
    position, velocity = campaign.particle_start(scene.campaign, grid)
    count = len(grid)
    return PlacedParticles(position=position, radius=grid.diameter / 2.0, velocity=velocity,
                           angular_velocity=np.zeros((count, 3)), material=[scene.campaign.material] * count,
                           population=np.zeros(count, dtype=int), cell=np.arange(count), grid=grid)
