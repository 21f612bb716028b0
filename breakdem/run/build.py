"""From a checked Scene to a ready :class:`breakdem.engine.simulation.Simulation`.

:func:`build_simulation` makes the Simulation calls a scene describes:
materials, the contact parameters of every material pair, the particles of
every population (:mod:`breakdem.scene.placement`), and the walls:

- ``plane`` -> ``add_plane`` (prescribed velocity when non-zero);
- ``box`` -> ``add_box``;
- ``anvil`` -> a fixed plane facing +z at ``height_m``;
- ``target`` -> a fixed plane; every particle starts with −v·normal (Eq. 1);
- ``striker`` -> a rigid body of the striker's mass, guided along z, with one
  plane facing down; added by :meth:`BuiltScene.launch_striker` (after a bed
  has settled) just above the highest particle with its impact speed (Eq. 2).

It also knows how to draw the walls (:meth:`BuiltScene.surfaces`) for the
VTK output.  Nothing here steps the simulation; :mod:`breakdem.run.runner` does.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from breakdem.breakage.coupling import from_scene
from breakdem.engine.simulation import Simulation
from breakdem.materials import MaterialError
from breakdem.output import vtk
from breakdem.scene import devices, model, plausibility
from breakdem.scene.placement import PlacedParticles


class RunSetupError(ValueError):
    """A valid scene that this build of breakdem cannot set up (the message says why)."""


# A wall material without a density (rigid walls) still needs one for the engine's
# material table; walls have no mass from it, so any positive value does.
WALL_DENSITY_PLACEHOLDER = 1000.0


@dataclass
class BuiltScene:
    """A Simulation built from a scene, with what the runner and the output need to know."""

    scene: model.Scene
    sim: object
    material_ids: dict[str, int]
    placed: PlacedParticles
    domain: tuple[np.ndarray, np.ndarray]
    walls: list = field(default_factory=list)      # (geometry index, scene entry, engine handle)
    striker_handle: object = None
    striker_start: devices.StrikerStart | None = None
    breakage: object = None       # breakdem.breakage.coupling.DemBreakage when [breakage] is enabled

    @property
    def striker(self) -> model.Striker | None:
        return self.scene.striker()

    def launch_striker(self) -> devices.StrikerStart:
        """Put the striker just above the highest particle with its impact speed (add it the first time).

        The first call adds the striker body; later calls (repeated impacts)
        move it back to the start with the start velocity.
        """
        striker = self.striker
        p = self.sim.particles()
        start = devices.striker_start(striker, p["position"], p["radius"], p["mass"],
                                      self.scene.simulation.gravity)
        material = self.material_ids[striker.material]
        if self.striker_handle is None:
            self.striker_handle = self.sim.add_plane(
                (0.0, 0.0, start.face_height), (0.0, 0.0, -1.0), material, kinematics="rigid",
                mass=striker.mass, free_axes=(0, 0, 1), velocity=(0.0, 0.0, start.velocity))
        else:
            set_body_state(self.sim, self.striker_handle, (0.0, 0.0, start.face_height),
                           (0.0, 0.0, start.velocity))
        self.striker_start = start
        return start

    def park_striker(self, height_above: float) -> None:
        """Hold the striker at rest ``height_above`` [m] above the particles (between repeated impacts)."""
        p = self.sim.particles()
        top = float(np.max(p["position"][:, 2] + p["radius"]))
        set_body_state(self.sim, self.striker_handle, (0.0, 0.0, top + height_above), (0.0, 0.0, 0.0))

    def surfaces(self) -> dict[str, list]:
        """The walls for a VTK snapshot: {"walls": [...], "striker": [...]} (Surface objects)."""
        lower, upper = self.domain
        walls = []
        for index, entry, handle in self.walls:
            if isinstance(entry, model.Plane):
                position = self.sim.body(handle)["position"]
                surface = vtk.plane_in_box(position, entry.normal, lower, upper, index)
                if surface is not None:
                    walls.append(surface)
            elif isinstance(entry, model.Box):
                walls.append(vtk.box_faces(entry.lower, entry.upper, index))
            elif isinstance(entry, model.Anvil):
                walls.append(vtk.square((0.0, 0.0, entry.height), (0.0, 0.0, 1.0), entry.size, index))
            elif isinstance(entry, model.Target):
                walls.append(vtk.square(entry.point, entry.normal, entry.size, index))
            elif isinstance(entry, model.Mesh):
                # the engine's mesh handle carries the TriangleMesh (metres) and its body
                moved = self.sim.body(handle.body)["displacement"]
                walls.append(vtk.mesh_surface(handle.mesh.vertices + moved, handle.mesh.triangles, index))
        striker = []
        if self.striker_handle is not None:
            index = next(i for i, g in enumerate(self.scene.geometry) if isinstance(g, model.Striker))
            z = float(self.sim.body(self.striker_handle)["position"][2])
            striker.append(vtk.square((0.0, 0.0, z), (0.0, 0.0, -1.0), self.striker.size, index))
        return {"walls": walls, "striker": striker}


def set_body_state(sim, handle, position, velocity) -> None:
    """Move a body to ``position`` [m] (its reference point) with ``velocity`` [m/s], between steps
    (:meth:`breakdem.engine.simulation.Simulation.set_body_state`; the next step runs a set-up)."""
    sim.set_body_state(handle, position=position, velocity=velocity)


def scene_domain(scene: model.Scene, placed: PlacedParticles) -> tuple[np.ndarray, np.ndarray]:
    """The scene's [domain] box, or the bounding box of particles and finite geometry enlarged by 10 %."""
    if scene.domain is not None:
        return np.array(scene.domain.lower), np.array(scene.domain.upper)
    points = [placed.position - placed.radius[:, None], placed.position + placed.radius[:, None]]
    for entry in scene.geometry:
        if isinstance(entry, model.Box):
            points.append(np.array([entry.lower, entry.upper]))
        elif isinstance(entry, (model.Anvil, model.Striker)):
            h = getattr(entry, "height", 0.0)
            s = entry.size / 2
            points.append(np.array([[-s, -s, h], [s, s, h]]))
        elif isinstance(entry, (model.Plane, model.Target)):
            points.append(np.array([entry.point]))
    allp = np.concatenate(points)
    lower, upper = allp.min(axis=0), allp.max(axis=0)
    margin = 0.1 * np.max(upper - lower)
    return lower - margin, upper + margin


def build_simulation(scene: model.Scene, arch: str | None = None) -> BuiltScene:
    """Set up the Simulation of ``scene`` (the striker is added later by launch_striker)."""

    settings = scene.simulation
    # placed and checked for plausibility before anything is built: SceneError (exit 2, no output folder)
    placed, warnings = plausibility.place_checked(scene)
    plausibility.log_warnings(warnings)
    capacity = max(len(placed), 1)
    if settings.capacity is not None:
        capacity = max(capacity, settings.capacity)
    if scene.breakage.enabled and scene.breakage.max_particles is not None:
        capacity = max(capacity, scene.breakage.max_particles)
    engine_domain = None
    if scene.domain is not None:
        engine_domain = (scene.domain.lower, scene.domain.upper)
    sim = Simulation(arch=arch or settings.backend, precision=settings.precision,
                     gravity=settings.gravity, capacity=capacity, dt=settings.dt,
                     dt_safety=settings.dt_safety, seed=settings.seed, domain=engine_domain,
                     normal_force_clip=scene.contact_model.damping == "tsuji_clipped")
    material_ids = {}
    for name, spec in scene.materials.items():
        density = spec.density if spec.density is not None else WALL_DENSITY_PLACEHOLDER
        material_ids[name] = sim.add_material(name, density=density, young_modulus=spec.young_modulus,
                                              poisson_ratio=spec.poisson_ratio)
    for a, b in itertools.combinations_with_replacement(scene.materials, 2):
        restitution, friction, rolling = scene.contact(a, b)
        sim.set_contact(material_ids[a], material_ids[b], restitution=restitution, friction=friction,
                        rolling_friction=rolling)

    velocity = placed.velocity.copy()
    target = scene.target()
    if target is not None:
        velocity[:] = devices.target_velocity(target)
    if len(placed):
        sim.add_particles(position=placed.position, radius=placed.radius,
                          material=np.array([material_ids[m] for m in placed.material]),
                          velocity=velocity, angular_velocity=placed.angular_velocity)

    built = BuiltScene(scene=scene, sim=sim, material_ids=material_ids, placed=placed,
                       domain=scene_domain(scene, placed))
    for index, entry in enumerate(scene.geometry):
        material = material_ids.get(entry.material)
        if isinstance(entry, model.Plane):
            moving = any(v != 0.0 for v in entry.velocity)
            handle = sim.add_plane(entry.point, entry.normal, material,
                                   velocity=entry.velocity if moving else None)
        elif isinstance(entry, model.Box):
            handle = sim.add_box(entry.lower, entry.upper, material)
        elif isinstance(entry, model.Anvil):
            handle = sim.add_plane((0.0, 0.0, entry.height), (0.0, 0.0, 1.0), material)
        elif isinstance(entry, model.Target):
            handle = sim.add_plane(entry.point, entry.normal, material)
        elif isinstance(entry, model.Mesh):
            if not hasattr(sim, "add_mesh"):
                raise RunSetupError(f"geometry[{index}]: triangle-mesh walls are not in the DEM engine "
                                    "yet (breakdem.engine.simulation.Simulation has no add_mesh)")
            moving = any(v != 0.0 for v in entry.velocity)
            handle = sim.add_mesh(entry.file, material, scale=entry.scale, translation=entry.translate,
                                  velocity=entry.velocity if moving else None)
        elif isinstance(entry, model.Striker):
            continue
        else:  # pragma: no cover - the schema admits no other kind
            raise TypeError(entry)
        built.walls.append((index, entry, handle))
    if scene.breakage.enabled:

        try:
            built.breakage = from_scene(scene, sim, material_ids, sieves=scene.output.sieves or None)
        except (MaterialError, ValueError) as exc:
            raise RunSetupError(f"breakage: {exc}") from exc
    return built
