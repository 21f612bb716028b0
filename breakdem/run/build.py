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

A ``[campaign]`` (:mod:`breakdem.scene.campaign`) builds one test per
isolation cell: the particles with their cells, the anvil or target plane
z = 0, and for drop weights one striker per cell.  The strikers of every
scene are :class:`Strikers`: per-cell planes (``Simulation.add_cell_planes``),
one cell for an ordinary scene.

It also knows how to draw the walls (:meth:`BuiltScene.surfaces`) for the
VTK output.  Nothing here steps the simulation; :mod:`breakdem.run.runner` does.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from breakdem.breakage.coupling import from_scene
from breakdem.engine.simulation import Simulation
from breakdem.materials import MaterialError
from breakdem.output import vtk
from breakdem.scene import campaign as campaign_tests
from breakdem.scene import devices, model, plausibility
from breakdem.scene.placement import PlacedParticles


class RunSetupError(ValueError):
    """A valid scene that this build of breakdem cannot set up (the message says why)."""


# A wall material without a density (rigid walls) still needs one for the engine's
# material table; walls have no mass from it, so any positive value does.
WALL_DENSITY_PLACEHOLDER = 1000.0


@dataclass
class Strikers:
    """The drop weights of a run, one per isolation cell (one cell in an ordinary scene).

    Each cell's net drop height h (Eq. 2) and start gap are fixed at the
    first launch and kept for every later impact (the same weight from the
    same height on the survivors).
    """

    centre: np.ndarray            # (C, 2) x, y of each striker's face [m] (where it is drawn)
    mass: np.ndarray              # (C,) kg
    drop_height: np.ndarray       # (C,) net drop height h [m]
    gap: np.ndarray               # (C,) start gap above the cell's highest particle top [m]
    size: float                   # side of the square face drawn in the output [m]
    material: int
    handle: object = None         # the engine's CellPlanes, once launched

    @property
    def cells(self) -> int:
        return len(self.mass)

    def _tops(self, sim, particles=None) -> np.ndarray:
        """The highest particle top of each cell [m] (−inf where a cell has no particle left), from
        ``particles`` (``sim.particles()`` of now; read when not given)."""
        p = sim.particles() if particles is None else particles
        tops = np.full(self.cells, -np.inf)
        np.maximum.at(tops, p["cell"], p["position"][:, 2] + p["radius"])
        return tops

    def launch(self, sim, g: float, cells=None) -> None:
        """The strikers of ``cells`` (default all) just above their cells' particles, with the start
        speed that makes each reach them at sqrt(2 g h) after falling its gap (the first call
        adds the bodies, of every cell)."""
        cells = np.arange(self.cells) if cells is None else np.asarray(cells, dtype=np.int64).reshape(-1)
        tops = self._tops(sim)[cells]
        gap = np.minimum(self.gap, self.drop_height)[cells]     # never start above the drop height
        face = np.where(np.isfinite(tops), tops, 0.0) + gap
        start = np.sqrt(np.maximum(2.0 * g * (self.drop_height[cells] - gap), 0.0))
        points = np.c_[self.centre[cells], face]
        velocity = np.c_[np.zeros((cells.size, 2)), -start]
        if self.handle is None:
            if cells.size != self.cells:
                raise ValueError("the first launch starts every striker")
            self.handle = sim.add_cell_planes(points, (0.0, 0.0, -1.0), self.material, self.mass,
                                              free_axes=(0, 0, 1), velocities=velocity)
        else:
            sim.set_cell_bodies(self.handle, positions=points, velocities=velocity,
                                free_axes=np.tile([0.0, 0.0, 1.0], (cells.size, 1)), cells=cells)

    def park(self, sim, cells, height_above: float, particles=None) -> None:
        """Hold the strikers of ``cells`` still, ``height_above`` [m] over their cells' particles
        (``particles``: ``sim.particles()`` of now, when the caller has it)."""
        cells = np.asarray(cells, dtype=np.int64)
        tops = self._tops(sim, particles)[cells]
        face = np.where(np.isfinite(tops), tops, 0.0) + height_above
        sim.set_cell_bodies(self.handle, positions=np.c_[self.centre[cells], face],
                            velocities=np.zeros((len(cells), 3)), free_axes=np.zeros((len(cells), 3)),
                            cells=cells)

    def state(self, sim) -> dict:
        """Per cell: face height z [m], velocity v_z [m/s], force F_z [N] the particles exert."""
        bodies = sim.cell_bodies(self.handle)
        return {"z": bodies["position"][:, 2], "velocity": bodies["velocity"][:, 2],
                "force": bodies["force"][:, 2], "kinetic": 0.5 * self.mass * np.sum(bodies["velocity"] ** 2, axis=1)}


@dataclass
class BuiltScene:
    """A Simulation built from a scene, with what the runner and the output need to know."""

    scene: model.Scene
    sim: object
    material_ids: dict[str, int]
    placed: PlacedParticles
    domain: tuple[np.ndarray, np.ndarray]
    walls: list = field(default_factory=list)      # (geometry index, scene entry, engine handle)
    strikers: Strikers | None = None
    grid: campaign_tests.TestGrid | None = None    # the tests of a [campaign], in cell order
    feed_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))   # ids of placed
    breakage: object = None       # breakdem.breakage.coupling.DemBreakage when [breakage] is enabled

    @property
    def striker_handle(self):
        """The engine handle of the strikers once launched, else None."""
        return None if self.strikers is None else self.strikers.handle

    @property
    def feed_mass(self) -> np.ndarray:
        """Mass [kg] of each placed particle (in a campaign: of each test's particle)."""
        return self.placed.mass({n: m.density for n, m in self.scene.materials.items() if m.density})

    @property
    def impacts(self) -> int:
        """Impacts per test: the striker's or the campaign's (1 without a striker)."""
        if self.scene.campaign is not None:
            return self.scene.campaign.impacts
        striker = self.scene.striker()
        return 1 if striker is None else striker.impacts

    def launch_striker(self, cells=None) -> None:
        """Put the strikers of ``cells`` (default every one) just above their cells' particles with
        their impact speed (add them the first time; later calls, repeated impacts, move them back
        to the start)."""
        g = -float(self.scene.simulation.gravity[2])
        if self.strikers is None:
            self.strikers = self._strikers(g)
        self.strikers.launch(self.sim, g, cells)

    def place_survivors(self, cells) -> None:
        """Put the test particle of each campaign cell in ``cells`` back where it started, at rest
        (an unbroken particle before its next impact, as the operator puts it back on the anvil)."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        if cells.size:
            self.sim.place_particles(self.feed_ids[cells], self.placed.position[cells])

    def _strikers(self, g: float) -> Strikers:
        scene = self.scene
        if scene.campaign is not None:
            c, grid = scene.campaign, self.grid
            heights = devices.drop_height_for_energy(grid.specific_energy, c.striker_mass, self.feed_mass, g)
            return Strikers(centre=grid.centre, mass=np.full(len(grid), c.striker_mass), drop_height=heights,
                            gap=campaign_tests.gap(c, grid.diameter / 2.0), size=float(np.max(grid.diameter)), material=self.material_ids[c.device_material])
        striker = scene.striker()
        p = self.sim.particles()
        start = devices.striker_start(striker, p["position"], p["radius"], p["mass"], scene.simulation.gravity)
        top = float(np.max(p["position"][:, 2] + p["radius"]))
        return Strikers(centre=np.zeros((1, 2)), mass=np.array([striker.mass]),
                        drop_height=np.array([start.drop_height]), gap=np.array([start.face_height - top]),
                        size=striker.size,
                        material=self.material_ids[striker.material])

    def park_striker(self, cells, height_above: float, particles=None) -> None:
        """Hold the strikers of ``cells`` at rest ``height_above`` [m] above their cells' particles
        (``particles``: ``sim.particles()`` of now, when the caller has it)."""
        self.strikers.park(self.sim, cells, height_above, particles)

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
        if self.grid is not None:       # a campaign: each cell's anvil or target plate
            size = float(np.max(self.grid.diameter)) * 2.0
            walls.append(vtk.squares(np.c_[self.grid.centre, np.zeros(len(self.grid))], (0.0, 0.0, 1.0), size, 0))
        striker = []
        if self.striker_handle is not None:
            index = next((i for i, g in enumerate(self.scene.geometry) if isinstance(g, model.Striker)), 0)
            z = self.strikers.state(self.sim)["z"]
            striker.append(vtk.squares(np.c_[self.strikers.centre, z], (0.0, 0.0, -1.0), self.strikers.size, index))
        return {"walls": walls, "striker": striker}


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
    # room for the bodies: the walls' and one striker per cell (a campaign) or one
    cells = len(placed.grid) if placed.grid is not None else 1
    sim = Simulation(arch=arch or settings.backend, precision=settings.precision,
                     gravity=settings.gravity, capacity=capacity, dt=settings.dt,
                     dt_safety=settings.dt_safety, seed=settings.seed, domain=engine_domain,
                     normal_force_clip=scene.contact_model.damping == "tsuji_clipped",
                     max_bodies=max(16, 1 << math.ceil(math.log2(cells + 8))))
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
    feed_ids = np.zeros(0, dtype=np.int64)
    if len(placed):
        feed_ids = sim.add_particles(position=placed.position, radius=placed.radius,
                                     material=np.array([material_ids[m] for m in placed.material]),
                                     velocity=velocity, angular_velocity=placed.angular_velocity, cell=placed.cell)

    built = BuiltScene(scene=scene, sim=sim, material_ids=material_ids, placed=placed,
                       domain=scene_domain(scene, placed), grid=placed.grid, feed_ids=feed_ids)
    if scene.campaign is not None:     # every cell's anvil or target: the plane z = 0, facing +z
        sim.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), material_ids[scene.campaign.device_material])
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
