"""Physical plausibility of a scene: values no laboratory test has, particles that cannot start where they are.

The schema checks types, signs and the ranges where a quantity is defined
(a radius > 0, a Poisson ratio <= 0.5).  A scene can pass it and still
describe no test that could exist: a 1e300 kg striker, two spheres placed
inside each other, a particle centred inside the anvil.  Such a scene fails
at step 0 (``SimulationUnstable``) or, worse, runs to the end and reports
nonsense.  This module refuses it before anything is built, each problem as
``file: key path: expected ..., got ...`` with the numbers:

- :func:`value_problems` (the scene alone, SI): the bounds below; run by
  :func:`breakdem.scene.load_scene` on every scene it loads.
- :func:`placement_findings` (the scene and its placed particles): particles
  overlapping each other or a wall, centres inside a wall, particles outside
  the domain, the striker's drop (Eq. 2 needs the particle masses), a time
  step set by the user against the Rayleigh time and the Hertz contact duration.
- :func:`place_checked`: placement and both checks, raising SceneError; what
  ``breakdem validate`` and :func:`breakdem.run.build.build_simulation` call.

Each bound lies beyond what laboratory breakage tests use, so that only
mistakes (a wrong unit, a lost sign, a typo in an exponent) are refused;
the reason is next to each, and scenes/README.md ("What validation checks")
lists them.  Two findings are warnings, not refusals, because the scene may
still run as meant: a time step that resolves the shortest expected contact
with fewer than ``WARN_STEPS_PER_CONTACT`` steps (but at least
``MIN_STEPS_PER_CONTACT``), and an impact whose elastic Hertz peak overlap
exceeds the engine's limit ``ENGINE_MAX_OVERLAP`` (damping lowers the peak,
and most of the speeds are upper bounds).  Nothing here imports Taichi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from breakdem.contact import laws as contact_laws
from breakdem.contact import timestep
from breakdem.geometry import mesh
from breakdem.geometry import triangles as triangle_geometry
from breakdem.scene import devices, model
from breakdem.scene.errors import SceneError, SceneProblem
from breakdem.scene.placement import PlacedParticles, PlacementError, place_particles

# -- bounds (SI) ---------------------------------------------------------------------------
# Particle radius [m]: breakage tests use particles of about 0.1 mm to 0.3 m; below 1 µm adhesion,
# which the Hertz–Mindlin law lacks, governs contacts; 1 m is a boulder 2 m across.
PARTICLE_RADIUS_M = (1.0e-6, 1.0)
# Density [kg/m³]: air is 1.2 kg/m³; the densest element, osmium, 22 590 kg/m³.
DENSITY_KG_M3 = (1.0, 3.0e4)
# Young's modulus [Pa] (inf: a rigid wall): soft gels have about 1 kPa; diamond, the stiffest solid, 1.2 TPa.
YOUNG_MODULUS_PA = (1.0e3, 1.2e12)
# Striker mass [kg]: drop-weight testers use 0.1-50 kg (the JK drop-weight tester up to 50 kg),
# drop towers for rock blocks a few hundred kg; 10 t is beyond them all.
STRIKER_MASS_KG = (1.0e-3, 1.0e4)
# Net drop height [m]: testers drop from at most a few metres, drop towers from tens of metres.
MAX_DROP_HEIGHT_M = 100.0
# Drop energy m g h [J]: the JK drop-weight tester gives at most about 0.5 kJ (50 kg from 1 m);
# 100 kJ is 10 t from 1 m.
MAX_DROP_ENERGY_J = 1.0e5
# Speed [m/s] of an impact, an initial particle velocity, the surface of a spinning particle or a
# moving wall: air guns and rotary impact testers reach about 300 m/s.
MAX_SPEED_M_S = 500.0
# Specific impact energy [J/kg]: that of an impact at the largest speed, Ek = v²/2 (Eq. 1).
MAX_SPECIFIC_ENERGY_J_KG = 0.5 * MAX_SPEED_M_S ** 2
# Gravity [m/s²]: geotechnical centrifuges reach a few hundred g; 1000 g is beyond them.
MAX_GRAVITY_M_S2 = 1.0e4
# Coordinates, sizes and gaps [m]: a test rig is metres across.
MAX_LENGTH_M = 1.0e3
# Particles: about 45 GiB of engine state at 4.7 KiB a particle (benchmarks/results_settle.md);
# laboratory tests have at most thousands.  Bounds the initial count, capacity and breakage cap.
MAX_PARTICLES = 10_000_000
# Initial overlap [fraction of the smaller radius]: an overlap δ stores (8/15) Y* √R* δ^(5/2)
# (Hertz), released as speed in the first steps.  For two granulite spheres (E = 70 GPa) that is
# 6 J/kg at δ = 1 % of the radius (comparable with a 9 J/kg drop-weight test) and 350 J/kg at 5 %;
# the engine stops a run at 10 %.  Touching (δ = 0), or a rounding error apart, is accepted.
MAX_INITIAL_OVERLAP = 0.01
# A time step set by the user must stay within the engine's limit of 0.3 Rayleigh times
# (breakdem.engine.simulation.Simulation, max_dt_fraction) and resolve the shortest expected Hertz
# contact with MIN_STEPS_PER_CONTACT steps (refused below: a handful of steps cannot follow the
# force pulse); below WARN_STEPS_PER_CONTACT the contact is coarsely resolved (a warning: the
# usual rule asks for 10-20 steps or more; breakdem.contact.timestep's default keeps about 20).
MAX_DT_RAYLEIGH_FRACTION = 0.3
MIN_STEPS_PER_CONTACT = 5
WARN_STEPS_PER_CONTACT = 10
# The engine stops a run when an overlap exceeds this fraction of the smaller radius
# (breakdem.engine.simulation.Simulation, max_overlap_fraction): an impact whose elastic Hertz peak
# overlap goes beyond it is warned of (damping makes the peak smaller, so the run may still go).
ENGINE_MAX_OVERLAP = 0.1


@dataclass
class Findings:
    """What the placement checks found: ``problems`` refuse the scene, ``warnings`` do not."""

    problems: list[SceneProblem] = field(default_factory=list)
    warnings: list[SceneProblem] = field(default_factory=list)


class _Report:
    def __init__(self, file: str):
        self.file = file
        self.findings = Findings()

    def problem(self, path: str, message: str) -> None:
        self.findings.problems.append(SceneProblem(self.file, path, message))

    def warning(self, path: str, message: str) -> None:
        self.findings.warnings.append(SceneProblem(self.file, path, message))

    def within(self, path: str, value: float, low: float, high: float, what: str, unit: str,
               why: str, per_si: float = 1.0) -> bool:
        """Report ``value`` [SI] outside [low, high] (shown in ``unit`` = SI × ``per_si``); True if inside."""
        if low <= value <= high:
            return True
        self.problem(path, f"expected {what} of {low * per_si:g} to {high * per_si:g} {unit} ({why}), "
                           f"got {value * per_si:g} {unit}")
        return False

    def at_most(self, path: str, value: float, high: float, what: str, unit: str, why: str) -> bool:
        if value <= high:
            return True
        self.problem(path, f"expected {what} of at most {high:g} {unit} ({why}), got {value:g} {unit}")
        return False

    def lengths(self, path: str, vector) -> None:
        largest = max(abs(v) for v in vector)
        if largest > MAX_LENGTH_M:
            self.problem(path, f"expected coordinates within ±{MAX_LENGTH_M:g} m (a test rig is metres "
                               f"across), got {list(vector)}")

    def length(self, path: str, value: float) -> None:
        self.at_most(path, abs(value), MAX_LENGTH_M, "a length", "m", "a test rig is metres across")

    def speed(self, path: str, velocity, what: str = "a speed") -> None:
        self.at_most(path, math.hypot(*velocity), MAX_SPEED_M_S, what, "m/s",
                     "air guns and rotary impact testers reach about 300 m/s")


# -- values alone --------------------------------------------------------------------------

_RADIUS_WHY = "no laboratory particle is smaller or larger"


def _material_key(scene: model.Scene, index: int, key: str) -> str:
    """Key path of a material value: the entry's own key if the scene gives it, else its source."""
    entries = scene.raw.get("materials", [])
    entry = entries[index] if index < len(entries) and isinstance(entries[index], dict) else {}
    if key in entry:
        return f"materials[{index}].{key}"
    source = "table" if entry.get("table") else "file" if entry.get("file") else key
    return f"materials[{index}].{source}"


def _mean_bed_particle_mass(bed: model.Bed, density: float) -> float:
    """Expected mass [kg] of one particle of ``bed`` under placement's drawing law (breakdem.scene.placement)."""
    sieves = np.asarray(bed.sieves)
    upper, lower = sieves[:-1], sieves[1:]
    weights = np.asarray(bed.mass_fractions) / np.sqrt(upper * lower) ** 3
    probability = weights / weights.sum()
    mean_cube = (upper ** 4 - lower ** 4) / (4.0 * (upper - lower))   # E[d³], d uniform in a class
    return float(density * math.pi / 6.0 * np.sum(probability * mean_cube))


def _particle_value_problems(scene: model.Scene, report: _Report) -> None:
    low, high = PARTICLE_RADIUS_M
    total = 0.0
    for i, pop in enumerate(scene.particles):
        path = f"particles[{i}]"
        if isinstance(pop, model.SingleParticle):
            report.within(f"{path}.radius_m", pop.radius, low, high, "a radius", "m", _RADIUS_WHY)
            report.lengths(f"{path}.position_m", pop.position)
            report.speed(f"{path}.velocity_m_s", pop.velocity)
            surface = math.hypot(*pop.angular_velocity) * pop.radius
            report.at_most(f"{path}.angular_velocity_rad_s", surface, MAX_SPEED_M_S,
                           "a surface speed |ω| r", "m/s", "the fastest impacts are about 300 m/s")
            total += 1
            continue
        report.lengths(f"{path}.region_lower_m", pop.region_lower)
        report.lengths(f"{path}.region_upper_m", pop.region_upper)
        if isinstance(pop, model.SizeClassParticles):
            for key, size in (("sieve_upper_mm", pop.sieve_upper), ("sieve_lower_mm", pop.sieve_lower)):
                report.within(f"{path}.{key}", size, 2 * low, 2 * high, "a particle size", "mm",
                              _RADIUS_WHY, per_si=1e3)
            report.speed(f"{path}.velocity_m_s", pop.velocity)
            report.at_most(f"{path}.count", pop.count, MAX_PARTICLES, "a particle count", "particles",
                           "laboratory tests have thousands; see scenes/README.md")
            total += pop.count
        elif isinstance(pop, model.Bed):
            sizes_ok = all(report.within(f"{path}.sieves_mm", size, 2 * low, 2 * high, "sieves",
                                         "mm", _RADIUS_WHY, per_si=1e3) for size in pop.sieves)
            if pop.count is not None:
                count, key = float(pop.count), "count"
            else:
                density = scene.materials[pop.material].density
                if not (sizes_ok and DENSITY_KG_M3[0] <= density <= DENSITY_KG_M3[1]):
                    continue
                count, key = pop.mass / _mean_bed_particle_mass(pop, density), "mass_kg"
            if report.at_most(f"{path}.{key}", count, MAX_PARTICLES, "a particle count", "particles",
                              "laboratory tests have thousands; see scenes/README.md"):
                total += count
    if total > MAX_PARTICLES:
        report.problem("particles", f"expected at most {MAX_PARTICLES:g} particles in all (laboratory "
                                    f"tests have thousands), got about {total:.4g}")


def _geometry_value_problems(scene: model.Scene, report: _Report) -> None:
    g = math.hypot(*scene.simulation.gravity)
    for i, entry in enumerate(scene.geometry):
        path = f"geometry[{i}]"
        if isinstance(entry, model.Plane):
            report.lengths(f"{path}.point_m", entry.point)
            report.speed(f"{path}.velocity_m_s", entry.velocity)
        elif isinstance(entry, model.Box):
            report.lengths(f"{path}.lower_m", entry.lower)
            report.lengths(f"{path}.upper_m", entry.upper)
        elif isinstance(entry, model.Mesh):
            report.lengths(f"{path}.translate_m", entry.translate)
            report.speed(f"{path}.velocity_m_s", entry.velocity)
        elif isinstance(entry, model.Anvil):
            report.length(f"{path}.height_m", entry.height)
            report.length(f"{path}.size_m", entry.size)
        elif isinstance(entry, model.Striker):
            report.within(f"{path}.mass_kg", entry.mass, *STRIKER_MASS_KG, "a striker mass", "kg",
                          "drop-weight testers use 0.1-50 kg, drop towers a few hundred kg")
            if entry.drop_height is not None and report.at_most(
                    f"{path}.drop_height_m", entry.drop_height, MAX_DROP_HEIGHT_M, "a drop height", "m",
                    "drop towers are tens of metres tall"):
                _drop_problems(report, f"{path}.drop_height_m", entry.mass, g, entry.drop_height)
            if entry.impact_energy is not None:
                report.at_most(f"{path}.impact_energy_J_kg", entry.impact_energy,
                               MAX_SPECIFIC_ENERGY_J_KG, "a specific impact energy", "J/kg",
                               f"that of an impact at {MAX_SPEED_M_S:g} m/s")
            if entry.gap is not None:
                report.length(f"{path}.gap_m", entry.gap)
            report.length(f"{path}.size_m", entry.size)
        elif isinstance(entry, model.Target):
            report.lengths(f"{path}.point_m", entry.point)
            if entry.impact_velocity is not None:
                report.speed(f"{path}.impact_velocity_m_s", (entry.impact_velocity,), "an impact speed")
            if entry.impact_energy is not None:
                report.at_most(f"{path}.impact_energy_J_kg", entry.impact_energy,
                               MAX_SPECIFIC_ENERGY_J_KG, "a specific impact energy", "J/kg",
                               f"that of an impact at {MAX_SPEED_M_S:g} m/s")
            report.length(f"{path}.size_m", entry.size)


def _drop_problems(report: _Report, path: str, mass: float, g: float, height: float) -> None:
    """The striker's impact speed sqrt(2 g h) and drop energy m g h against their bounds."""
    report.speed(path, (math.sqrt(2.0 * g * height),), "an impact speed sqrt(2 g h)")
    energy = mass * g * height
    report.at_most(path, energy, MAX_DROP_ENERGY_J, "a drop energy m g h", "J",
                   "drop-weight testers give at most about 0.5 kJ")


def value_problems(scene: model.Scene) -> list[SceneProblem]:
    """The values of ``scene`` outside the plausibility bounds of this module (no placement needed)."""
    report = _Report(scene.source_file)
    settings = scene.simulation
    report.at_most("simulation.gravity_m_s2", math.hypot(*settings.gravity), MAX_GRAVITY_M_S2,
                   "an acceleration of gravity", "m/s²", "centrifuges reach a few hundred g")
    if settings.capacity is not None:
        report.at_most("simulation.capacity", settings.capacity, MAX_PARTICLES, "a capacity",
                       "particles", "see scenes/README.md")
    if scene.breakage.max_particles is not None:
        report.at_most("breakage.max_particles", scene.breakage.max_particles, MAX_PARTICLES,
                       "a particle cap", "particles", "see scenes/README.md")
    smallest_diameter = 2 * PARTICLE_RADIUS_M[0]
    if scene.breakage.min_resolved_size < smallest_diameter:
        report.problem("breakage.min_resolved_size_mm", f"expected a diameter of at least "
                       f"{smallest_diameter * 1e3:g} mm ({_RADIUS_WHY}), got "
                       f"{scene.breakage.min_resolved_size * 1e3:g} mm")
    if scene.domain is not None:
        report.lengths("domain.lower_m", scene.domain.lower)
        report.lengths("domain.upper_m", scene.domain.upper)
    for i, spec in enumerate(scene.materials.values()):
        if spec.density is not None:
            report.within(_material_key(scene, i, "density_kg_m3"), spec.density, *DENSITY_KG_M3,
                          "a density", "kg/m³", "air has 1.2 kg/m³, osmium 22 590 kg/m³")
        if spec.young_modulus is not None and not math.isinf(spec.young_modulus):
            report.within(_material_key(scene, i, "young_modulus_Pa"), spec.young_modulus,
                          *YOUNG_MODULUS_PA, "a Young's modulus (or inf: rigid)", "Pa",
                          "soft gels have about 1 kPa, diamond 1.2 TPa")
    _particle_value_problems(scene, report)
    _geometry_value_problems(scene, report)
    if scene.campaign is not None:
        _campaign_value_problems(scene.campaign, report)
    return report.findings.problems


def _campaign_value_problems(c: model.Campaign, report: _Report) -> None:
    low, high = PARTICLE_RADIUS_M
    for k, (upper, lower) in enumerate(c.size_classes):
        for size in (upper, lower):
            report.within(f"campaign.size_classes_mm[{k}]", size, 2 * low, 2 * high, "a particle size", "mm",
                          _RADIUS_WHY, per_si=1e3)
    for energy in c.specific_energies:
        report.at_most("campaign.specific_energies_J_kg", energy, MAX_SPECIFIC_ENERGY_J_KG,
                       "a specific impact energy", "J/kg", f"that of an impact at {MAX_SPEED_M_S:g} m/s")
    tests = len(c.size_classes) * len(c.specific_energies) * c.replicates
    report.at_most("campaign.replicates", tests, MAX_PARTICLES, "a number of tests", "tests",
                   "laboratory campaigns have hundreds; see scenes/README.md")
    if c.striker_mass is not None:
        report.within("campaign.striker_mass_kg", c.striker_mass, *STRIKER_MASS_KG, "a striker mass", "kg",
                      "drop-weight testers use 0.1-50 kg, drop towers a few hundred kg")
    if c.gap is not None:
        report.length("campaign.gap_m", c.gap)


# -- where the particles are ---------------------------------------------------------------

def _touching_pairs(position: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Index pairs (i, j), i < j, of spheres that touch or overlap (distance <= r_i + r_j).

    A cell list: cells at least one largest diameter wide, so touching
    spheres lie in the same or neighbouring cells; the 13 neighbours of a
    half neighbourhood and the cell itself give each pair once.
    """
    n = len(radius)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    lower = position.min(axis=0)
    extent = float(np.max(position.max(axis=0) - lower))
    size = max(2.0 * float(radius.max()), extent / 1.0e6)   # at most ~1e6 cells per axis: one int64 key
    cells = np.floor((position - lower) / size).astype(np.int64) + 1   # (neighbours at -1 stay >= 0)
    dims = cells.max(axis=0) + 2
    key = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    offsets = [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
               if (dx, dy, dz) >= (0, 0, 0)]
    found = []
    for dx, dy, dz in offsets:
        neighbour = key + (dx * dims[1] + dy) * dims[2] + dz
        start = np.searchsorted(sorted_key, neighbour, "left")
        count = np.searchsorted(sorted_key, neighbour, "right") - start
        i = np.repeat(np.arange(n), count)
        within = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        j = order[np.repeat(start, count) + within]
        keep = i < j if (dx, dy, dz) == (0, 0, 0) else np.ones(len(i), bool)
        i, j = i[keep], j[keep]
        touching = np.linalg.norm(position[i] - position[j], axis=1) <= radius[i] + radius[j]
        found.append(np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)[touching])
    return np.concatenate(found)


def _which(placed: PlacedParticles, k: int) -> str:
    """Particle ``k`` named by its population: ``particle 3 of 10 of particles[1]``, or ``particles[0]``."""
    population = int(placed.population[k])
    members = np.flatnonzero(placed.population == population)
    if len(members) == 1:
        return f"particles[{population}]"
    rank = int(np.searchsorted(members, k)) + 1
    return f"particle {rank} of {len(members)} of particles[{population}]"


def _position_path(scene: model.Scene, placed: PlacedParticles, k: int) -> str:
    population = int(placed.population[k])
    single = isinstance(scene.particles[population], model.SingleParticle)
    return f"particles[{population}]" + (".position_m" if single else "")


def _where(placed: PlacedParticles, k: int) -> str:
    centre = ", ".join(f"{x:.6g}" for x in placed.position[k])
    return f"centre [{centre}] m, radius {placed.radius[k]:.6g} m"


def _overlap_problems(scene, placed, report: _Report) -> None:
    pairs = _touching_pairs(placed.position, placed.radius)
    if len(pairs) == 0:
        return
    i, j = pairs[:, 0], pairs[:, 1]
    distance = np.linalg.norm(placed.position[i] - placed.position[j], axis=1)
    overlap = placed.radius[i] + placed.radius[j] - distance
    fraction = overlap / np.minimum(placed.radius[i], placed.radius[j])
    bad = np.flatnonzero(fraction > MAX_INITIAL_OVERLAP)
    if len(bad) == 0:
        return
    worst = bad[np.argmax(fraction[bad])]
    a, b = int(i[worst]), int(j[worst])
    others = f" ({len(bad)} pairs in all)" if len(bad) > 1 else ""
    report.problem(_position_path(scene, placed, b),
                   f"expected particles overlapping by at most {MAX_INITIAL_OVERLAP:.0%} of the smaller "
                   f"radius (an overlap is elastic energy released at the start), got {_which(placed, b)} "
                   f"({_where(placed, b)}) overlapping {_which(placed, a)} ({_where(placed, a)}) by "
                   f"{overlap[worst]:.4g} m = {fraction[worst]:.0%} of the smaller radius{others}")


def _planes(entry) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """The planes (point, unit normal into the domain, what) of a flat wall entry."""
    if isinstance(entry, model.Anvil):
        return [(np.array([0.0, 0.0, entry.height]), np.array([0.0, 0.0, 1.0]),
                 f"the anvil face at z = {entry.height:g} m")]
    if isinstance(entry, (model.Plane, model.Target)):
        name = "the target face" if isinstance(entry, model.Target) else "the plane"
        return [(np.array(entry.point), np.array(entry.normal), f"{name} through {list(entry.point)} m "
                 f"with normal {[round(v, 6) for v in entry.normal]}")]
    if isinstance(entry, model.Box):
        lower, upper = np.array(entry.lower), np.array(entry.upper)
        faces = []
        for axis, name in enumerate("xyz"):
            normal = np.eye(3)[axis]
            faces.append((lower, normal, f"the box face {name} = {lower[axis]:g} m"))
            faces.append((upper, -normal, f"the box face {name} = {upper[axis]:g} m"))
        return faces
    return []


def _wall_problems(scene, placed, report: _Report) -> None:
    for index, entry in enumerate(scene.geometry):
        if isinstance(entry, model.Mesh):
            _mesh_overlap_problems(scene, placed, report, index, entry)
            continue
        for point, normal, what in _planes(entry):
            distance = (placed.position - point) @ normal      # signed: > 0 on the particles' side
            inside = np.flatnonzero(distance < 0.0)
            if len(inside):
                k = int(inside[np.argmin(distance[inside])])
                report.problem(_position_path(scene, placed, k),
                               f"expected particles on the inner side of geometry[{index}] ({what}), got "
                               f"{_which(placed, k)} ({_where(placed, k)}) centred {-distance[k]:.4g} m "
                               f"inside it" + (f" ({len(inside)} particles in all)" if len(inside) > 1 else ""))
                continue
            fraction = (placed.radius - distance) / placed.radius
            bad = np.flatnonzero(fraction > MAX_INITIAL_OVERLAP)
            if len(bad):
                k = int(bad[np.argmax(fraction[bad])])
                report.problem(_position_path(scene, placed, k),
                               f"expected particles overlapping geometry[{index}] ({what}) by at most "
                               f"{MAX_INITIAL_OVERLAP:.0%} of their radius, got {_which(placed, k)} "
                               f"({_where(placed, k)}) overlapping it by {placed.radius[k] - distance[k]:.4g} m "
                               f"= {fraction[k]:.0%} of its radius"
                               + (f" ({len(bad)} particles in all)" if len(bad) > 1 else ""))


def _mesh_overlap_problems(scene, placed, report: _Report, index: int, entry: model.Mesh) -> None:
    """Particles overlapping a mesh wall by more than the fraction (contact is two-sided, so a
    particle inside a closed mesh, a container, is where it may be)."""

    try:
        surface = mesh.load_mesh(entry.file, scale=entry.scale, translation=entry.translate)
    except (mesh.MeshError, OSError) as exc:
        report.problem(f"geometry[{index}].file", f"mesh file cannot be used: {exc}")
        return
    corners = surface.triangle_vertices                      # (T, 3, 3)
    low, high = corners.min(axis=1), corners.max(axis=1)     # bounding box of each triangle
    worst_fraction, worst_k, count = 0.0, -1, 0
    chunk = max(1, 2_000_000 // max(len(corners), 1))
    for first in range(0, len(placed), chunk):
        centre = placed.position[first:first + chunk, None, :]
        reach = placed.radius[first:first + chunk, None, None]
        near = np.all((centre >= low - reach) & (centre <= high + reach), axis=2)
        for k_local, t in zip(*np.nonzero(near)):
            k = first + int(k_local)
            q, _ = triangle_geometry.closest_point_on_triangle(placed.position[k], *corners[t])
            fraction = 1.0 - float(np.linalg.norm(placed.position[k] - q)) / placed.radius[k]
            if fraction > MAX_INITIAL_OVERLAP:
                count += 1
                if fraction > worst_fraction:
                    worst_fraction, worst_k = fraction, k
    if worst_k >= 0:
        report.problem(_position_path(scene, placed, worst_k),
                       f"expected particles overlapping geometry[{index}] (the mesh {entry.file!r}) by at most "
                       f"{MAX_INITIAL_OVERLAP:.0%} of their radius, got {_which(placed, worst_k)} "
                       f"({_where(placed, worst_k)}) overlapping it by {worst_fraction:.0%} of its radius"
                       + (f" ({count} particle-triangle contacts in all)" if count > 1 else ""))


def _domain_problems(scene, placed, report: _Report) -> None:
    if scene.domain is None:
        return
    lower, upper = np.array(scene.domain.lower), np.array(scene.domain.upper)
    r = placed.radius[:, None]
    outside = np.flatnonzero(np.any((placed.position - r < lower) | (placed.position + r > upper), axis=1))
    for population in np.unique(placed.population[outside]):
        members = outside[placed.population[outside] == population]
        k = int(members[0])
        report.problem(_position_path(scene, placed, k),
                       f"expected particles inside the domain {list(scene.domain.lower)} .. "
                       f"{list(scene.domain.upper)} m, got {_which(placed, k)} ({_where(placed, k)}) "
                       f"reaching outside it" + (f" ({len(members)} particles in all)" if len(members) > 1 else ""))


def _striker_problems(scene, placed, masses, report: _Report) -> None:
    """The drop of a striker given by its specific energy: Eq. 2 needs the particle masses."""
    for index, entry in enumerate(scene.geometry):
        if isinstance(entry, model.Striker) and entry.impact_energy is not None and len(placed):
            start = devices.striker_start(entry, placed.position, placed.radius, masses,
                                          scene.simulation.gravity)
            path = f"geometry[{index}].impact_energy_J_kg"
            if report.at_most(path, start.drop_height, MAX_DROP_HEIGHT_M,
                              "a drop height h = Ek m̄p / (m g) (Eq. 2)", "m", "drop towers are tens of metres tall"):
                _drop_problems(report, path, entry.mass, -scene.simulation.gravity[2], start.drop_height)


@dataclass(frozen=True)
class _Impact:
    """A speed [m/s] a contact of the scene starts with, and the key that sets it."""

    speed: float
    path: str
    source: str             # in words
    wall: object = None     # the geometry entry it is against (striker, target); None: any contact


def _impacts(scene, placed, masses) -> list[_Impact]:
    """The speeds contacts start with: the striker's and the target's exactly, the others as upper
    bounds (two particles meeting, a particle and a moving wall, a fall across the particles)."""
    impacts = []
    gravity = scene.simulation.gravity
    if scene.campaign is not None:
        return _campaign_impacts(scene, placed, masses)
    target = scene.target()
    for index, entry in enumerate(scene.geometry):
        if isinstance(entry, model.Target):
            key = "impact_velocity_m_s" if entry.impact_velocity is not None else "impact_energy_J_kg"
            impacts.append(_Impact(float(np.linalg.norm(devices.target_velocity(entry))),
                                   f"geometry[{index}].{key}", "the impact on the target", entry))
        elif isinstance(entry, model.Striker) and gravity[2] < 0:
            start = devices.striker_start(entry, placed.position, placed.radius, masses, gravity)
            key = "drop_height_m" if entry.drop_height is not None else "impact_energy_J_kg"
            impacts.append(_Impact(start.impact_speed, f"geometry[{index}].{key}",
                                   "the striker's impact, sqrt(2 g h)", entry))
    if target is None:   # (a target gives every particle its velocity: they start together)
        speed = np.linalg.norm(placed.velocity, axis=1)
        fastest = f"particles[{int(placed.population[int(np.argmax(speed))])}].velocity_m_s"
        # two particles meeting: at most the diagonal of the box of the initial velocities
        relative = float(np.linalg.norm(placed.velocity.max(axis=0) - placed.velocity.min(axis=0)))
        impacts.append(_Impact(relative, fastest, "two particles meeting at their initial velocities"))
        for index, entry in enumerate(scene.geometry):
            if isinstance(entry, (model.Plane, model.Mesh)) and any(entry.velocity):
                impacts.append(_Impact(float(speed.max()) + math.hypot(*entry.velocity),
                                       f"geometry[{index}].velocity_m_s", "a particle meeting the moving wall"))
    # a fall across the height of the particles, less one smallest diameter (a particle resting on
    # the floor falls nothing)
    height = float(np.ptp(placed.position[:, 2]) + placed.radius.max() - placed.radius.min())
    impacts.append(_Impact(math.sqrt(2.0 * math.hypot(*gravity) * height), "simulation.gravity_m_s2",
                           "a fall across the height of the particles"))
    return [impact for impact in impacts if impact.speed > 0.0]


def _campaign_impacts(scene, placed, masses) -> list[_Impact]:
    """The fastest impact of a campaign, on its striker (Eq. 2: v² = 2 Ek m_p / m) or target (Eq. 1)."""
    c = scene.campaign
    energies = placed.grid.specific_energy
    if c.test == "drop_weight":
        speed = float(np.max(np.sqrt(2.0 * energies * masses / c.striker_mass)))
        wall = model.Striker("striker", c.device_material, c.striker_mass, None, None, "mean_particle", c.gap,
                             c.impacts, 0.0)
        source = "the fastest striker's impact, sqrt(2 g h)"
    else:
        speed = float(np.sqrt(2.0 * np.max(energies)))
        wall = model.Target("target", c.device_material, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), speed, None, 0.0)
        source = "the fastest impact on the target"
    return [_Impact(speed, "campaign.specific_energies_J_kg", source, wall)]


@dataclass(frozen=True)
class _Contact:
    """The elastic Hertz impact (Johnson 1985, §11.4) of the smallest particle of a material."""

    duration: float         # s
    peak_overlap: float     # fraction of the smaller radius (elastic: damping makes it smaller)
    what: str
    impact: _Impact


def _contacts(scene, placed, masses) -> list[_Contact]:
    """Each impact for the smallest particle of every material: on the body it is against, or on
    every particle material and every wall material (rigid walls included)."""
    materials = scene.materials
    smallest = {}   # particle material -> index of its smallest particle
    names = np.array(placed.material)
    for name in dict.fromkeys(placed.material):
        members = np.flatnonzero(names == name)
        smallest[name] = int(members[np.argmin(placed.radius[members])])

    def hertz(a, k, partner, radius, mass, what, impact):
        b = materials[partner]
        youngs = contact_laws.effective_youngs_modulus(materials[a].young_modulus, materials[a].poisson_ratio,
                                                       b.young_modulus, b.poisson_ratio)
        r_eff = float(contact_laws.effective_radius(placed.radius[k], radius))
        m_eff = float(contact_laws.effective_mass(masses[k], mass))
        peak = timestep.hertz_peak_overlap(youngs, r_eff, m_eff, impact.speed)
        return _Contact(timestep.hertz_contact_duration(youngs, r_eff, m_eff, impact.speed),
                        peak / min(placed.radius[k], radius), what, impact)

    contacts = []
    walls = dict.fromkeys(entry.material for entry in scene.geometry)
    for impact in _impacts(scene, placed, masses):
        for name, k in smallest.items():
            if impact.wall is not None:
                mass = impact.wall.mass if isinstance(impact.wall, model.Striker) else math.inf
                contacts.append(hertz(name, k, impact.wall.material, math.inf, mass,
                                      f"the smallest particle of {name!r} on the {impact.wall.kind}", impact))
                continue
            for other, j in smallest.items():
                contacts.append(hertz(name, k, other, placed.radius[j], masses[j],
                                      f"the smallest particles of {name!r} and {other!r}", impact))
            for wall in walls:
                contacts.append(hertz(name, k, wall, math.inf, math.inf,
                                      f"the smallest particle of {name!r} on a {wall!r} wall", impact))
    return contacts


def _contact_problems(scene, placed, masses, report: _Report) -> None:
    """Impacts the engine cannot follow (a warning), and a user time step against the Rayleigh
    time and the shortest expected contact."""
    contacts = _contacts(scene, placed, masses)
    for impact in dict.fromkeys(c.impact for c in contacts):
        deepest = max((c for c in contacts if c.impact == impact), key=lambda c: c.peak_overlap)
        if deepest.peak_overlap > ENGINE_MAX_OVERLAP:
            report.warning(impact.path, f"expected impacts that compress a particle by at most "
                           f"{ENGINE_MAX_OVERLAP:.0%} of its radius (the engine stops a run beyond), got "
                           f"{impact.source} at {impact.speed:.4g} m/s compressing {deepest.what} by "
                           f"{deepest.peak_overlap:.0%} (Hertz, elastic: (15 m* v² / (16 Y* √R*))^(2/5))")
    dt = scene.simulation.dt
    if dt is None:
        return
    materials = scene.materials
    # the Rayleigh time of the smallest particle of each material, as the engine computes it
    rayleigh = []
    for name in dict.fromkeys(placed.material):
        k = int(np.flatnonzero(np.array(placed.material) == name)[np.argmin(
            placed.radius[np.array(placed.material) == name])])
        spec = materials[name]
        rayleigh.append((float(timestep.rayleigh_time(placed.radius[k], spec.density, spec.young_modulus,
                                                      spec.poisson_ratio)), name, float(placed.radius[k])))
    time, name, radius = min(rayleigh)
    limit = MAX_DT_RAYLEIGH_FRACTION * time
    if dt > limit:
        report.problem("simulation.dt_s", f"expected a time step of at most {MAX_DT_RAYLEIGH_FRACTION} x the "
                       f"Rayleigh time {time:.4g} s of the smallest particle of {name!r} (radius {radius:.4g} m) "
                       f"= {limit:.4g} s (the engine's stability limit), got {dt:g} s")
        return
    if not contacts:
        return
    shortest = min(contacts, key=lambda c: c.duration)
    steps = shortest.duration / dt
    if steps >= WARN_STEPS_PER_CONTACT:
        return
    message = (f"expected a time step that resolves the shortest expected contact with at least "
               f"{{need}} steps, got dt = {dt:g} s: {steps:.1f} steps in the Hertz contact of {shortest.what} "
               f"at {shortest.impact.speed:.3g} m/s ({shortest.impact.source}; duration "
               f"{shortest.duration:.4g} s); dt <= {shortest.duration / WARN_STEPS_PER_CONTACT:.4g} s "
               f"gives {WARN_STEPS_PER_CONTACT}")
    if steps < MIN_STEPS_PER_CONTACT:
        report.problem("simulation.dt_s", message.format(need=MIN_STEPS_PER_CONTACT))
    else:
        report.warning("simulation.dt_s", message.format(need=WARN_STEPS_PER_CONTACT))


def placement_findings(scene: model.Scene, placed: PlacedParticles) -> Findings:
    """What is wrong with where the particles of ``scene`` start (module docstring)."""
    report = _Report(scene.source_file)
    if len(placed) == 0:
        return report.findings
    masses = placed.mass({name: spec.density for name, spec in scene.materials.items()
                          if spec.density is not None})
    _domain_problems(scene, placed, report)
    _overlap_problems(scene, placed, report)
    _wall_problems(scene, placed, report)
    _striker_problems(scene, placed, masses, report)
    if not report.findings.problems:
        _contact_problems(scene, placed, masses, report)
    return report.findings


def check(scene: model.Scene, placed: PlacedParticles) -> Findings:
    """Every plausibility check of ``scene`` with its ``placed`` particles: values and placement."""
    findings = placement_findings(scene, placed)
    findings.problems[:0] = value_problems(scene)
    return findings


def place_checked(scene: model.Scene) -> tuple[PlacedParticles, list[SceneProblem]]:
    """Place the particles of ``scene`` and check them; return them with the warnings.

    Raises :class:`SceneError` (``file: particles[i]...: ...``) when the
    particles cannot be placed or :func:`check` finds problems.
    """
    try:
        placed = place_particles(scene)
    except PlacementError as exc:
        raise SceneError([SceneProblem(scene.source_file, exc.path, exc.message)]) from exc
    findings = check(scene, placed)
    if findings.problems:
        raise SceneError(findings.problems)
    return placed, findings.warnings


def log_warnings(warnings: list[SceneProblem]) -> None:
    """Show the warnings of :func:`place_checked` on the ``breakdem.scene`` logger (stderr by default)."""
    import logging

    for warning in warnings:
        logging.getLogger("breakdem.scene").warning("warning: %s", warning)
