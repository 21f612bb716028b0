"""The Scene: a checked scene file as a tree of frozen dataclasses, in SI units.

Attribute names are the file's keys without their unit suffix
(``radius_m`` -> ``radius`` in m, ``sieve_upper_mm`` -> ``sieve_upper`` in
m, ``impact_energy_J_kg`` -> ``impact_energy`` in J/kg).  Vectors are
tuples; directions are unit vectors.  The dataclasses are built from the
schema generically (:func:`from_checked`), so a test can check that every
schema key has exactly one attribute here.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field, fields
from typing import Any

from breakdem.scene import schema

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SceneInfo:
    name: str
    description: str


@dataclass(frozen=True)
class SimulationSettings:
    backend: str
    precision: str
    seed: int
    gravity: Vec3            # m/s²
    dt: float | None         # s
    dt_safety: float
    capacity: int | None


@dataclass(frozen=True)
class Domain:
    lower: Vec3              # m
    upper: Vec3              # m


@dataclass(frozen=True)
class MaterialSpec:
    """A scene material, resolved: DEM properties in SI, the breakage model where there is one."""

    name: str
    table: str | None
    file: str | None
    density: float | None            # kg/m³
    young_modulus: float | None      # Pa
    poisson_ratio: float | None
    breakage: dict
    source: str = "inline"
    model: Any = None                # breakdem.materials.Material or None


@dataclass(frozen=True)
class ContactModel:
    normal: str
    damping: str
    tangential: str
    rolling: str
    restitution: float
    friction: float
    rolling_friction: float


@dataclass(frozen=True)
class ContactPair:
    materials: tuple[str, str]
    restitution: float | None
    friction: float | None
    rolling_friction: float | None


@dataclass(frozen=True)
class SingleParticle:
    kind: str
    material: str
    position: Vec3
    radius: float
    velocity: Vec3
    angular_velocity: Vec3


@dataclass(frozen=True)
class SizeClassParticles:
    kind: str
    material: str
    count: int
    sieve_upper: float       # m
    sieve_lower: float       # m
    sizing: str
    region_lower: Vec3
    region_upper: Vec3
    velocity: Vec3


@dataclass(frozen=True)
class Bed:
    kind: str
    material: str
    sieves: tuple[float, ...]        # m, coarsest first
    mass_fractions: tuple[float, ...]
    count: int | None
    mass: float | None               # kg
    placement: str
    settle_time: float               # s
    region_lower: Vec3
    region_upper: Vec3


@dataclass(frozen=True)
class Plane:
    kind: str
    material: str
    point: Vec3
    normal: Vec3
    velocity: Vec3


@dataclass(frozen=True)
class Box:
    kind: str
    material: str
    lower: Vec3
    upper: Vec3


@dataclass(frozen=True)
class Mesh:
    kind: str
    material: str
    file: str                # absolute path
    scale: float
    translate: Vec3
    velocity: Vec3


@dataclass(frozen=True)
class Anvil:
    kind: str
    material: str
    height: float
    size: float


@dataclass(frozen=True)
class Striker:
    kind: str
    material: str
    mass: float                      # kg
    drop_height: float | None        # m
    impact_energy: float | None      # J/kg
    energy_basis: str
    gap: float | None                # m
    impacts: int
    size: float


@dataclass(frozen=True)
class Target:
    kind: str
    material: str
    point: Vec3
    normal: Vec3
    impact_velocity: float | None    # m/s
    impact_energy: float | None      # J/kg
    size: float


@dataclass(frozen=True)
class Campaign:
    test: str                                    # "drop_weight" | "impact"
    material: str
    device_material: str
    size_classes: tuple[tuple[float, float], ...]   # (upper, lower) sieves [m]
    sizing: str
    specific_energies: tuple[float, ...]         # J/kg
    replicates: int
    impacts: int
    striker_mass: float | None                   # kg
    gap: float | None                            # m
    cell_pitch: float                            # diameters of the largest class


@dataclass(frozen=True)
class Breakage:
    enabled: bool
    model: str
    min_resolved_size: float         # m
    max_progeny_per_parent: int
    max_particles: int | None
    min_event_energy: float          # J/kg
    replace_at: str                  # "fracture" | "end_of_loading"


@dataclass(frozen=True)
class Stop:
    duration: float | None
    until_rest: bool
    until_striker_rebound: bool
    rest_speed: float
    max_duration: float
    max_steps: int | None


@dataclass(frozen=True)
class Output:
    directory: str | None
    snapshot_interval: float
    table_interval: float
    checkpoint_interval: float
    checkpoint_wall_interval: float
    sieves: tuple[float, ...] | None
    vtk: bool


@dataclass(frozen=True)
class Small:
    set: tuple[str, ...]


@dataclass(frozen=True)
class Scene:
    """A checked scene; build it with :func:`breakdem.scene.load_scene`."""

    scene: SceneInfo
    simulation: SimulationSettings
    domain: Domain | None
    materials: dict[str, MaterialSpec]
    contact_model: ContactModel
    contacts: tuple[ContactPair, ...]
    particles: tuple
    geometry: tuple
    campaign: Campaign | None
    breakage: Breakage
    stop: Stop
    output: Output
    small: Small
    source_file: str = ""
    raw: dict = field(default_factory=dict)   # the file as parsed, after --set overrides

    @property
    def name(self) -> str:
        return self.scene.name

    def contact(self, a: str, b: str) -> tuple[float, float, float]:
        """(restitution, friction, rolling_friction) of material pair (a, b), defaults filled."""
        chosen = None
        for pair in self.contacts:
            if sorted(pair.materials) == sorted((a, b)):
                chosen = pair   # a later entry for the same pair wins
        d = self.contact_model
        if chosen is None:
            return d.restitution, d.friction, d.rolling_friction
        return tuple(d_val if v is None else v for v, d_val in
                     ((chosen.restitution, d.restitution), (chosen.friction, d.friction),
                      (chosen.rolling_friction, d.rolling_friction)))

    def particle_materials(self) -> list[str]:
        """The names of the particles' materials (populations and campaign), sorted."""
        names = {population.material for population in self.particles}
        if self.campaign is not None:
            names.add(self.campaign.material)
        return sorted(names)

    def striker(self) -> Striker | None:
        return next((g for g in self.geometry if isinstance(g, Striker)), None)

    def target(self) -> Target | None:
        return next((g for g in self.geometry if isinstance(g, Target)), None)


TABLE_CLASSES = {
    "scene": SceneInfo, "simulation": SimulationSettings, "domain": Domain,
    "contact_model": ContactModel, "contacts": ContactPair, "campaign": Campaign, "breakage": Breakage,
    "stop": Stop,
    "output": Output, "small": Small,
}
PARTICLE_CLASSES = {"single": SingleParticle, "size_class": SizeClassParticles, "bed": Bed}
GEOMETRY_CLASSES = {"plane": Plane, "box": Box, "mesh": Mesh, "anvil": Anvil, "striker": Striker,
                    "target": Target}


def _to_si(key: schema.Key, value, scene_dir: pathlib.Path):
    if value is None:
        return None
    if key.type == schema.STR_LIST:
        return tuple(value)
    if key.type in (schema.VEC3, schema.FLOAT_LIST):
        return tuple(float(v) * key.to_si for v in value)
    if key.type == schema.DIRECTION:
        # scaled by the largest component first: no overflow for components near 1e308, whatever
        # floating-point mode the process runs in (math.hypot alone gave NaN there once Taichi ran)
        largest = max(abs(float(v)) for v in value)
        scaled = [float(v) / largest for v in value]
        norm = math.hypot(*scaled)
        return tuple(v / norm for v in scaled)
    if key.type == schema.MATERIAL_PAIR:
        return tuple(value)
    if key.type == schema.SIZE_CLASSES:
        return tuple((float(upper) * key.to_si, float(lower) * key.to_si) for upper, lower in value)
    if key.type == schema.MESH_FILE:
        return str((scene_dir / value).resolve())
    if key.type == schema.FLOAT:
        return float(value) * key.to_si
    if key.type == schema.NUMBER_TABLE:
        return dict(value)
    return value


def _build(cls, spec: schema.TableSpec, kind: str | None, checked: dict, scene_dir):
    values = {key.attr: _to_si(key, checked.get(key.name), scene_dir) for key in spec.keys_for(kind)}
    return cls(**values)


def from_checked(checked: dict, resolved_materials: dict, source_file: str,
                 scene_dir: pathlib.Path, raw: dict) -> Scene:
    """Build the Scene tree from a structure-checked, reference-checked scene dict."""
    parts: dict[str, Any] = {}
    for name, cls in TABLE_CLASSES.items():
        spec = schema.TABLES_BY_NAME[name]
        if spec.array:
            parts[name] = tuple(_build(cls, spec, None, e, scene_dir) for e in checked[name])
        elif name in ("domain", "campaign") and name not in raw:
            parts[name] = None
        else:
            parts[name] = _build(cls, spec, None, checked[name], scene_dir)
    parts["particles"] = tuple(
        _build(PARTICLE_CLASSES[e["kind"]], schema.PARTICLES, e["kind"], e, scene_dir)
        for e in checked["particles"])
    parts["geometry"] = tuple(
        _build(GEOMETRY_CLASSES[e["kind"]], schema.GEOMETRY, e["kind"], e, scene_dir)
        for e in checked["geometry"])
    materials = {}
    for entry in checked["materials"]:
        spec_values = {key.attr: _to_si(key, entry.get(key.name), scene_dir)
                       for key in schema.MATERIALS.keys}
        r = resolved_materials[entry["name"]]
        spec_values.update(density=r.density, young_modulus=r.young_modulus,
                           poisson_ratio=r.poisson_ratio)
        materials[entry["name"]] = MaterialSpec(**spec_values, source=r.source, model=r.model)
    return Scene(materials=materials, source_file=source_file, raw=raw, **parts)


def dataclass_attrs(cls) -> set[str]:
    return {f.name for f in fields(cls)}
