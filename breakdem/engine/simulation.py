"""The DEM engine: spheres, walls and Hertz–Mindlin contacts, stepped by Taichi kernels.

:class:`Simulation` owns the state containers of :mod:`breakdem.kernels` and
is the one place that knows the order of the kernels:

- ``step(n)``: ``begin_step`` (kick + drift), then n times
  ``compute_forces_and_advance`` (forces, kick, and the next kick + drift
  fused into one launch), rebuilding the Verlet list between launches when
  the drift flagged it; stability flags are read every ``check_interval``
  steps and at the end.
- a *set-up* (before the first step and after particles were added or
  removed): contact tables, time step, grid levels, a rebuild and the
  initial force evaluation.

Contact law: LIGGGHTS ``hertz tangential history`` (SPEC §2, see
:mod:`breakdem.kernels.contact_laws`); rolling resistance of Ai et al.
(2011) type A when a pair has ``rolling_friction`` > 0.

Bodies: ``add_body(kinematics="fixed"|"prescribed"|"rigid", ...)`` returns a
body handle; ``add_plane``/``add_box`` attach surfaces to a body (a new one
if ``body`` is None, with the kinematics given there).

Particle order: the arrays of ``particles()`` are in the engine's slot
order (it changes at neighbour rebuilds); ``id`` is the stable identity, and
``contacts()`` indexes into the arrays of a ``particles()`` call made at the
same time.
"""

from __future__ import annotations

import contextlib
import logging
import math
import weakref
from dataclasses import dataclass, field

import numpy as np

from breakdem.contact import laws
from breakdem.contact.timestep import check_time_step, rayleigh_time
from breakdem.engine import backend, cpu_wait
from breakdem.engine.cell_order import brick_width, bucket_table
from breakdem.engine.handles import (
    Body,
    Box,
    CapacityError,
    CellPlanes,
    SimulationUnstable,
    Wall,
    as_vec3,
)
from breakdem.engine.run_state import RunState, SceneSetup
from breakdem.engine.state import load_state, save_state, set_body_state
from breakdem.engine.surfaces import (
    add_mesh,
    add_sphere,
    check_mesh_overflow,
    mesh_walls,
)
from breakdem.engine.views import contact_arrays, energies, particle_arrays
from breakdem.kernels import bodies as kb
from breakdem.kernels import integrate
from breakdem.kernels import neighbors as nb
from breakdem.kernels import particle_views
from breakdem.kernels import step as ks
from breakdem.kernels.bodies import KINEMATICS, PLANE, RIGID, WallSet
from breakdem.kernels.contact_table import ContactTable
from breakdem.kernels.field_group import (acquire, clear_pool, copy_into, fill, read, read_one, reading, real_type,
                                          release, write)
from breakdem.kernels.integrate import finish_kicks
from breakdem.kernels.neighbors import (
    NeighborGrid,
    NeighborSlots,
    set_initial_overlaps,
    shield_current_overlaps,
)
from breakdem.kernels.pair_blocks import (
    DEFAULT_CPU_BLOCKS,
    link_mirror_slots,
    mirror_pair_history,
    order_rows_by_role,
)
from breakdem.kernels.particles import ParticleState
from breakdem.kernels.run_control import EVENTS, NO_EVENT, RunControl
from breakdem.kernels.step import NO_BREAKAGE
from breakdem.kernels.wall_contacts import (
    HISTORY_NAMES,
    WallContactHistory,
    mark_far_walls,
    sort_wall_history,
    sum_body_forces,
)

# a Taichi reset frees the fields of every pooled container
backend.on_reset(clear_pool)

MAX_MATERIALS = 32
MAX_LEVELS = 8


def _release_all(held):
    while held:
        release(held.pop())


@dataclass
class _Material:
    name: str
    density: float
    young_modulus: float
    poisson_ratio: float


@dataclass
class _BodyInfo:
    kind: str
    mass: float
    reference: np.ndarray = field(default_factory=lambda: np.zeros(3))


# capacity growth is reported here: every new size compiles the kernels again (seconds)
_log = logging.getLogger("breakdem.engine")

# On the CPU, up to this many particles the steps run several per launch on one thread: a launch
# of the parallel step costs more than what the other cores save (benchmarks/results_small_scenes.md,
# 2 cores: serial ×3 or more up to 2048 particles early, ×1.7 dense at 2048, still ×1.3 at 8192 dense;
# more cores move the crossover down, not measured yet: 2048 until then).
SERIAL_MAX_PARTICLES = 2048


def _list_size(slots):
    """Slots of a neighbour list with room for ``slots``: a power of two, at least 1024.

    Every size is a compilation of the kernels that take the list (field shapes are compile-time
    constants), so sizes come from a short ladder, as the particle capacity does: a regrowth
    during a run recompiles at most once per doubling, and simulations of similar sizes share
    the pooled lists and the compiled kernels.
    """
    return 1 << max(10, int(math.ceil(math.log2(max(1.0, float(slots))))))


def _forward_to_state(name, doc):
    """A property of Simulation that reads and writes ``self.state.<name>``."""
    return property(lambda self: getattr(self.state, name), lambda self, value: setattr(self.state, name, value),
                    doc=doc)


class Simulation:
    """A DEM simulation of spheres and wall bodies.

    Parameters: ``arch`` (cpu, gpu, vulkan, cuda, auto), ``precision``
    (f64 default; f32 see README), ``gravity`` [m/s²], ``capacity`` initial
    particle capacity (grows on demand), ``dt`` time step [s] or None for
    ``dt_safety`` × the smallest Rayleigh time, ``seed`` (recorded; the
    engine itself draws no random numbers), ``skin`` Verlet skin [m]
    (default 0.2 × smallest radius at the set-up), ``max_overlap_fraction``
    instability threshold δ/r (default 0.1: Hertz theory assumes δ ≪ r, and
    a well-resolved run stays below a few per cent, so 10 % means dt too large
    or particles created overlapping), ``max_dt_fraction`` refusal limit
    for a user dt in Rayleigh times (0.3), ``domain`` optional
    ((lower), (upper)) box a particle must not leave, ``normal_force_clip``
    clip attractive normal forces, ``check_interval`` steps between
    stability checks, ``pair_blocks`` the number K of slot blocks whose
    pairs are evaluated once (:mod:`kernels.pair_blocks`; default 16 on
    ``cpu``, 0 elsewhere: every pair evaluated from both sides, all
    particles in parallel; results depend on K in the last digits only,
    never on the thread count), ``serial_max_particles`` on the CPU, up to
    this many particles the steps of a ``step(n)`` call run several per
    launch on one thread (:func:`kernels.step.advance_serially`; the same
    results as one launch per step, bit for bit; at any size when the CPU
    backend has one thread; 0: never).
    """

    def __init__(self, arch="cpu", precision="f64", gravity=(0.0, 0.0, -9.81), capacity=1000, dt=None,
                 dt_safety=0.2, seed=0, *, skin=None, max_overlap_fraction=0.1, max_dt_fraction=0.3,
                 domain=None, normal_force_clip=False, check_interval=1000, list_capacity_per_particle=16,
                 max_walls=8, pair_blocks=None, serial_max_particles=SERIAL_MAX_PARTICLES, max_bodies=16):
        self._ti = backend.init(arch, precision)

        cpu_wait.policy()  # (a bad BREAKDEM_CPU_WAIT is refused here, before any step)

        if not (capacity >= 1):
            raise ValueError(f"capacity must be >= 1, got {capacity!r}")
        if not (0.0 < dt_safety <= max_dt_fraction):
            raise ValueError(f"dt_safety must lie in (0, max_dt_fraction = {max_dt_fraction}], got {dt_safety!r}")
        if not (0.0 < max_overlap_fraction < 1.0):
            raise ValueError(f"max_overlap_fraction must lie in (0, 1), got {max_overlap_fraction!r}")
        self.arch, self.precision, self.seed = arch, precision, seed
        if pair_blocks is None:

            pair_blocks = DEFAULT_CPU_BLOCKS if arch == "cpu" else 0
        if isinstance(pair_blocks, bool) or not isinstance(pair_blocks, (int, np.integer)) or pair_blocks < 0:
            raise ValueError(f"pair_blocks must be an integer >= 0 (0: one block per particle), got {pair_blocks!r}")
        self.pair_blocks = int(pair_blocks)
        self.gravity = as_vec3(gravity, "gravity")
        self._dt_safety = float(dt_safety)
        self.max_dt_fraction = float(max_dt_fraction)
        self._user_dt = None if dt is None else float(dt)
        self._in_host_view = False
        self.skin = None if skin is None else float(skin)
        self.check_interval = int(check_interval)
        if isinstance(serial_max_particles, bool) or not isinstance(serial_max_particles, (int, np.integer)) \
                or serial_max_particles < 0:
            raise ValueError(f"serial_max_particles must be an integer >= 0, got {serial_max_particles!r}")
        self.serial_max_particles = int(serial_max_particles)
        self.normal_force_clip = bool(normal_force_clip)
        self._list_per_particle = int(list_capacity_per_particle)
        # the host-side state, declared in breakdem/engine/run_state.py: what changes during the run
        # (saved and restored by breakdem/engine/state.py) and what the scene sets up
        self.state = RunState(dt=self._user_dt)
        self.setup = SceneSetup()
        # containers come from a pool so that a new simulation of the same sizes reuses the
        # compiled kernels (see kernels/field_group.py); they go back when this object dies
        self._held = []
        self._breakage_ref = None  # weak reference to the attached breakage hook (attach_breakage)
        self.M = None  # the kernel tables of the mesh and sphere surfaces (kernels/mesh_contacts.MeshWalls), made at set-up
        weakref.finalize(self, _release_all, self._held)
        self._retired = []  # objects kept alive for the life of the simulation (keep_alive)

        self.C = self._take(RunControl)
        self.T = self._take(ContactTable, MAX_MATERIALS)
        if isinstance(max_bodies, bool) or not isinstance(max_bodies, (int, np.integer)) or max_bodies < 1:
            raise ValueError(f"max_bodies must be an integer >= 1, got {max_bodies!r}")
        self.S = self._take(WallSet, max_walls, int(max_bodies))
        self.C.gravity[None] = self.gravity.tolist()
        self.C.max_overlap_fraction[None] = float(max_overlap_fraction)
        self.C.clip_normal_force[None] = int(self.normal_force_clip)
        self.domain = None
        if domain is not None:
            lower, upper = as_vec3(domain[0], "domain lower"), as_vec3(domain[1], "domain upper")
            if not np.all(upper > lower):
                raise ValueError(f"domain upper {upper} must exceed lower {lower} on every axis")
            self.domain = (lower, upper)
            self.C.use_domain[None] = 1
            self.C.domain_lower[None] = lower.tolist()
            self.C.domain_upper[None] = upper.tolist()
        self._allocate_particle_buffers(int(capacity), None)

    # ------------------------------------------------------------------
    # buffers
    # ------------------------------------------------------------------
    def _allocate_particle_buffers(self, capacity, old):
        """(Re-)create the capacity-sized containers; copy ``old`` (P, G, L, H) into them if given."""

        table = 1 << max(10, int(math.ceil(math.log2(2 * capacity))))
        P = self._take(ParticleState, capacity)
        G = self._take(NeighborGrid, capacity, table, MAX_LEVELS)
        H = self._take(WallContactHistory, capacity, self.S.max_walls)
        if old is None:
            L = self._take(NeighborSlots, _list_size(self._list_per_particle * capacity))
        else:
            oP, oG, oL, oH = old
            copy_into(oP, P, oP.state_names)
            for name in ("n_live", "next_id", "overflow"):
                getattr(P, name)[None] = getattr(oP, name)[None]
            copy_into(oG, G, ("row_start", "old_row_start", "own_count", "reverse_count", "evaluated_end"))
            for name in ("old_n_live", "built_n_live", "total_entries", "pair_blocks", "pair_block_size"):
                getattr(G, name)[None] = getattr(oG, name)[None]
            copy_into(oH, H, HISTORY_NAMES)
            L = oL
            for container in (oP, oG, oH):
                self._give(container)
        self.P, self.G, self.L, self.H = P, G, L, H
        self.capacity = capacity

    def _grow_particles(self, needed):
        # powers of two: few distinct sizes, so pooled containers (compiled kernels) get reused
        new_capacity = 1 << int(math.ceil(math.log2(max(2 * self.capacity, int(needed)))))
        _log.warning("particle capacity %d -> %d (%d particles): the kernels compile again for the new "
                     "size; a capacity given up front (Simulation(capacity=...), or a scene's "
                     "breakage.max_particles) avoids it", self.capacity, new_capacity, int(needed))
        self._allocate_particle_buffers(new_capacity, (self.P, self.G, self.L, self.H))

    def _grow_list(self, needed):
        old = self.L
        new = self._take(NeighborSlots, _list_size(1.3 * needed))
        _log.info("neighbour-list capacity %d -> %d slots (%d needed): the kernels compile again for the "
                  "new size", old.list_capacity, new.list_capacity, int(needed))
        copy_into(old, new, NeighborSlots.old_names)
        self.L = new
        self._give(old)

    def resize_buffers(self, capacity, list_capacity, max_walls):
        """Take containers of these sizes (particles, list slots, walls; from the container pool) in place
        of the current ones, for a state of those sizes to be loaded into (``breakdem.engine.state``).
        The walls only grow; the particle and list contents are not carried over (the load writes them)."""

        while self.S.max_walls < max_walls:
            self.grow_walls()
        if capacity != self.capacity:
            old = (self.P, self.G, self.H)
            L = self.L
            self._allocate_particle_buffers(int(capacity), None)
            self._give(self.L)
            self.L = L
            for container in old:
                self._give(container)
        if list_capacity != self.L.list_capacity:
            old = self.L
            self.L = self._take(NeighborSlots, int(list_capacity))
            self._give(old)

    def keep_alive(self, obj):
        """Keep ``obj`` (a container whose fields compiled kernels reference) for the life of the simulation."""
        self._retired.append(obj)

    def grow_walls(self):
        """Double the wall capacity (walls and per-wall contact history), keeping their contents."""
        oS, oH = self.S, self.H
        S = self._take(WallSet, 2 * oS.max_walls, oS.max_bodies)
        _log.info("wall capacity %d -> %d", oS.max_walls, S.max_walls)
        old, new = read(oS, *WallSet.names), read(S, *WallSet.names)
        for name in WallSet.names:
            new[name][: old[name].shape[0]] = old[name]
        write(S, new)
        S.n_walls[None], S.n_bodies[None] = oS.n_walls[None], oS.n_bodies[None]
        H = self._take(WallContactHistory, self.capacity, S.max_walls)
        names = HISTORY_NAMES
        old, new = read(oH, *names), read(H, *names)
        for name in names:
            # (walls × particles) without padding: in f32 an odd-sized old field has one more
            # particle column than the new, even-sized one (kernels/field_group.py)
            walls, particles = oH.max_walls, oH.capacity
            new[name][:walls, :particles] = old[name][:walls, :particles]
        write(H, new)
        self._give(oS)
        self._give(oH)
        self.S, self.H = S, H

    def _take(self, cls, *args):
        obj = acquire(cls, *args)
        self._held.append(obj)
        return obj

    def _give(self, obj):
        self._held.remove(obj)
        release(obj)

    def reserve(self, count):
        """Make room for ``count`` more particles (call before a kernel inserts fragments)."""
        needed = self.num_particles + int(count)
        if needed > self.capacity:
            self._grow_particles(needed)

    def mark_particles_changed(self):
        """Tell the engine a kernel inserted or removed particles: the next step starts with a set-up."""
        self.state.setup_pending = True

    # ------------------------------------------------------------------
    # materials and contact parameters
    # ------------------------------------------------------------------
    def add_material(self, name, density, young_modulus, poisson_ratio):
        """Register a material [kg/m³, Pa, -]; returns its integer id (E = inf: a rigid wall)."""
        if len(self.setup.materials) >= MAX_MATERIALS:
            raise ValueError(f"at most {MAX_MATERIALS} materials are supported")
        if not (density > 0.0 and math.isfinite(density)):
            raise ValueError(f"material {name!r}: density must be > 0 kg/m3, got {density!r}")
        if not (young_modulus > 0.0):
            raise ValueError(f"material {name!r}: young_modulus must be > 0 Pa (inf: rigid), got {young_modulus!r}")
        if not (-1.0 < poisson_ratio < 0.5):
            raise ValueError(f"material {name!r}: poisson_ratio must lie in (-1, 0.5), got {poisson_ratio!r}")
        self.setup.materials.append(_Material(str(name), float(density), float(young_modulus), float(poisson_ratio)))
        self.state.setup_pending = True
        return len(self.setup.materials) - 1

    def set_contact(self, material_a, material_b, restitution, friction=0.0, rolling_friction=0.0):
        """Contact parameters of a material pair (symmetric): restitution e ∈ (0, 1], μ ≥ 0, μ_r ≥ 0."""
        for m in (material_a, material_b):
            self.check_material(m)
        if not (0.0 < restitution <= 1.0):
            raise ValueError(f"restitution must lie in (0, 1], got {restitution!r}")
        if not (friction >= 0.0):
            raise ValueError(f"friction must be >= 0, got {friction!r}")
        if not (rolling_friction >= 0.0):
            raise ValueError(f"rolling_friction must be >= 0, got {rolling_friction!r}")
        value = (float(restitution), float(friction), float(rolling_friction))
        self.setup.pairs[(material_a, material_b)] = value
        self.setup.pairs[(material_b, material_a)] = value
        self.state.setup_pending = True

    def check_material(self, m):
        """Raise ``ValueError`` unless ``m`` is a material id returned by :meth:`add_material`."""
        if not (isinstance(m, (int, np.integer)) and 0 <= m < len(self.setup.materials)):
            raise ValueError(f"material must be an id returned by add_material (0..{len(self.setup.materials) - 1}), got {m!r}")

    def _write_contact_table(self, used_pairs):
        n = MAX_MATERIALS
        tables = {name: np.zeros((n, n)) for name in ("youngs_modulus_eff", "shear_modulus_eff", "damping_beta",
                                                      "friction", "rolling_friction", "energy_share")}
        for (a, b) in used_pairs:
            if (a, b) not in self.setup.pairs:
                raise ValueError(f"no contact parameters for materials {self.setup.materials[a].name!r} and "
                                 f"{self.setup.materials[b].name!r}: call sim.set_contact({a}, {b}, restitution=...)")
            ma, mb = self.setup.materials[a], self.setup.materials[b]
            e, mu, mu_r = self.setup.pairs[(a, b)]
            tables["youngs_modulus_eff"][a, b] = laws.effective_youngs_modulus(ma.young_modulus, ma.poisson_ratio,
                                                                               mb.young_modulus, mb.poisson_ratio)
            tables["shear_modulus_eff"][a, b] = laws.effective_shear_modulus(ma.young_modulus, ma.poisson_ratio,
                                                                             mb.young_modulus, mb.poisson_ratio)
            if self.normal_force_clip:
                tables["damping_beta"][a, b] = laws.damping_beta_for_restitution(e, clipped=True)
            else:
                tables["damping_beta"][a, b] = laws.damping_beta_from_restitution(e)
            tables["friction"][a, b] = mu
            tables["rolling_friction"][a, b] = mu_r
            tables["energy_share"][a, b] = laws.energy_share(ma.young_modulus, ma.poisson_ratio,
                                                             mb.young_modulus, mb.poisson_ratio)
        write(self.T, tables)
        self.setup.host_tables = tables

    # ------------------------------------------------------------------
    # particles
    # ------------------------------------------------------------------
    def add_particles(self, position, radius, material, velocity=None, angular_velocity=None, cell=None,
                      lineage=None):
        """Add spheres: position (N,3) [m], radius (N,) [m], material id or (N,) ids; returns their ids.

        ``cell`` (int or (N,) ints >= 0, default 0): the isolation cell of each
        (:mod:`breakdem.kernels.particles`): particles of different cells never
        touch; a per-cell wall (:meth:`add_cell_planes`) acts on each through its
        own cell's body.  ``lineage``: for fragments, a dict of (N,) arrays written
        with them, ``mass`` [kg] (the family's own, default density × volume),
        ``generation``, ``parent_id`` and ``family``."""
        position = np.atleast_2d(np.asarray(position, dtype=float))
        n_new = position.shape[0]
        if position.shape != (n_new, 3) or not np.all(np.isfinite(position)):
            raise ValueError(f"position must be a finite (N, 3) array in m, got shape {position.shape}")
        radius = np.broadcast_to(np.asarray(radius, dtype=float), (n_new,)).copy()
        if not np.all((radius > 0.0) & np.isfinite(radius)):
            raise ValueError("radius must be finite and > 0 m for every particle")
        material = np.broadcast_to(np.asarray(material), (n_new,)).astype(np.int64)
        for m in np.unique(material):
            self.check_material(int(m))
        if any(math.isinf(self.setup.materials[int(m)].young_modulus) for m in np.unique(material)):
            raise ValueError("particles need a finite young_modulus (inf is for walls)")
        velocity = np.zeros((n_new, 3)) if velocity is None else np.asarray(velocity, float).reshape(n_new, 3)
        angular_velocity = (np.zeros((n_new, 3)) if angular_velocity is None
                            else np.asarray(angular_velocity, float).reshape(n_new, 3))
        cell = np.broadcast_to(np.asarray(0 if cell is None else cell), (n_new,))
        if not np.issubdtype(cell.dtype, np.integer) or np.any(cell < 0):
            raise ValueError("cell must be an integer >= 0 for every particle")

        n = self.P.n_live[None]
        if n + n_new > self.capacity:
            self._grow_particles(n + n_new)
        density = np.array([m.density for m in self.setup.materials])[material]
        mass = 4.0 / 3.0 * math.pi * radius ** 3 * density
        first_id = self.P.next_id[None]
        ids = np.arange(first_id, first_id + n_new, dtype=np.int64)
        P = self.P
        values = {"id": ids, "alive": 1, "material": material, "radius": radius, "mass": mass,
                  "inertia": 0.4 * mass * radius ** 2, "v": velocity, "w": angular_velocity, "force": 0.0,
                  "torque": 0.0, "normal_work_loading": 0.0, "normal_work_net": 0.0, "fracture_energy": 0.0, "damage": 0.0,
                  "pending_surface_loss": 0.0, "generation": 0, "parent_id": -1, "family": 0, "cell": cell,
                  "x_build": position,
                  "overlap_step": NO_EVENT, "nonfinite_step": NO_EVENT, "outside_step": NO_EVENT}
        if lineage:
            unknown = set(lineage) - {"mass", "generation", "parent_id", "family"}
            if unknown:
                raise ValueError(f"lineage: unknown fields {sorted(unknown)}")
            values.update({k: np.broadcast_to(np.asarray(v), (n_new,)) for k, v in lineage.items()})
            values["inertia"] = 0.4 * values["mass"] * radius ** 2
        slotted = {"x": position, "vh": velocity, "wh": angular_velocity}  # (parity slot, particle)
        rows = n + n_new          # the slots in use from now: only they travel
        arrays = read(P, *values, *slotted, rows=rows)
        for name, value in values.items():
            arrays[name][n:n + n_new] = value
        for name, value in slotted.items():
            arrays[name][:, n:n + n_new] = value
        write(P, arrays, rows=rows)
        self._clear_wall_history(np.arange(n, n + n_new), rows)
        P.n_live[None] = n + n_new
        P.next_id[None] = first_id + n_new
        self.state.setup_pending = True
        return ids

    def place_particles(self, ids, position, velocity=None, angular_velocity=None):
        """Between steps, put the particles ``ids`` at ``position`` (N, 3) [m] with ``velocity`` and
        ``angular_velocity`` (N, 3) (default: at rest), as an operator puts a test particle back on
        the anvil (a campaign's survivor before its next impact).

        Their wall-contact histories (tangential spring, last overlap, force and work) start
        afresh; meant for particles without neighbours (one per isolation cell): a pair contact
        a moved particle still has keeps its history.  Mass, damage and breakage state stay.
        Raises ``ValueError`` for an id that is not live."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        position = np.asarray(position, dtype=float).reshape(ids.size, 3)
        if not np.all(np.isfinite(position)):
            raise ValueError("position must be finite (N, 3) in m")
        velocity = np.zeros((ids.size, 3)) if velocity is None else np.asarray(velocity, float).reshape(ids.size, 3)
        angular_velocity = (np.zeros((ids.size, 3)) if angular_velocity is None
                            else np.asarray(angular_velocity, float).reshape(ids.size, 3))
        if ids.size == 0:
            return
        n = self.P.n_live[None]
        arrays = read(self.P, "id", "alive", "x", "v", "w", "vh", "wh", rows=n)
        live = np.flatnonzero(arrays["alive"][:n] == 1)
        slot_of = dict(zip(arrays["id"][live].tolist(), live.tolist()))
        missing = [int(i) for i in ids if int(i) not in slot_of]
        if missing:
            raise ValueError(f"place_particles: no live particle with id {missing[:5]}")
        slots = np.array([slot_of[int(i)] for i in ids])
        arrays["x"][:, slots] = position        # both parity slots: the next step starts from here
        arrays["v"][slots], arrays["vh"][:, slots] = velocity, velocity
        arrays["w"][slots], arrays["wh"][:, slots] = angular_velocity, angular_velocity
        write(self.P, {k: arrays[k] for k in ("x", "v", "w", "vh", "wh")}, rows=n)
        self._clear_wall_history(slots, n)
        self.state.setup_pending = True

    def _clear_wall_history(self, slots, rows):
        """Zero the wall-contact history of particle ``slots`` (all below ``rows``): a fresh start."""
        history = read(self.H, *HISTORY_NAMES, rows=rows)
        for a in history.values():
            a[:, slots] = 0.0
        write(self.H, history, rows=rows)

    def remove_particles(self, ids):
        """Remove the particles with these ids (they vanish at the next set-up; ids are never reused)."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        n = self.P.n_live[None]
        arrays = read(self.P, "id", "alive", rows=n)
        live_ids, alive = arrays["id"], arrays["alive"]
        known = np.isin(ids, live_ids[alive == 1])
        if not np.all(known):
            raise ValueError(f"remove_particles: no live particle with id(s) {ids[~known][:10].tolist()}")
        alive[np.isin(live_ids, ids)] = 0
        write(self.P, {"alive": alive}, rows=n)
        self.state.setup_pending = True

    def _live_ids(self):
        n = self.P.n_live[None]
        arrays = read(self.P, "id", "alive", rows=n)
        return arrays["id"][:n][arrays["alive"][:n] == 1]

    def add_sibling_overlaps(self, ids_a, ids_b, overlaps):
        """Register sibling pairs created overlapping: ids (P,) and (P,) of live particles, δ0 (P,) ≥ 0 [m].

        Each pair then feels the effective overlap δ_eff = max(δ − δ0, 0)
        and δ0 ← min(δ0, max(δ, 0)) after every step (the ratchet of
        :mod:`breakdem.kernels.pair_contacts`; numpy twin
        ``breakdem.breakage.placement.sibling_effective_overlap``).  Usually
        called right after ``add_particles``: the records are kept on the host
        and written into both list slots of each pair at the next neighbour
        rebuild (the set-up's); a pair not in the list then (not within reach)
        is dropped and counted in ``sibling_overlaps_dropped``.  A later record
        of the same pair replaces an earlier pending one.
        """
        ids_a = np.asarray(ids_a).reshape(-1)
        ids_b = np.asarray(ids_b).reshape(-1)
        overlaps = np.asarray(overlaps, dtype=float).reshape(-1)
        if not (ids_a.shape == ids_b.shape == overlaps.shape):
            raise ValueError(f"add_sibling_overlaps: ids_a, ids_b and overlaps must have one shape, got "
                             f"{ids_a.shape}, {ids_b.shape} and {overlaps.shape}")
        for name, ids in (("ids_a", ids_a), ("ids_b", ids_b)):
            if ids.size and not np.issubdtype(ids.dtype, np.integer):
                raise ValueError(f"add_sibling_overlaps: {name} must be integer particle ids, got {ids.dtype}")
        if not np.all(np.isfinite(overlaps) & (overlaps >= 0.0)):
            raise ValueError("add_sibling_overlaps: overlaps (initial overlaps δ0) must be finite and >= 0 m")
        if np.any(ids_a == ids_b):
            raise ValueError(f"add_sibling_overlaps: a pair of a particle with itself "
                             f"(id {int(ids_a[ids_a == ids_b][0])})")
        live = self._live_ids()
        for ids in (ids_a, ids_b):
            known = np.isin(ids, live)
            if not np.all(known):
                raise ValueError(f"add_sibling_overlaps: no live particle with id(s) {ids[~known][:10].tolist()}")
        records = self.state.sibling_records
        for a, b, d0 in zip(ids_a.tolist(), ids_b.tolist(), overlaps.tolist()):
            records[(min(a, b), max(a, b))] = d0
        if not self.state.setup_pending:
            self._apply_sibling_overlaps()  # the list is current: no need to wait for a rebuild

    def shield_current_overlaps(self, ids):
        """Neutralise every overlap the particles ``ids`` have with other particles when created.

        At the next neighbour rebuild (the set-up's, after ``add_particles``)
        each pair of the list with a particle of ``ids`` and overlap δ > 0 gets
        δ0 = max(δ0, δ) [m]: the sibling ratchet of ``add_sibling_overlaps``
        with δ0 the overlap as the engine computes it, so such pairs start with
        δ_eff = 0 exactly.  Meant for fragments of a broken particle: besides
        their siblings they can overlap the neighbours their parent overlapped
        under a ratchet (a former sibling), which would otherwise push them apart
        with the full overlap.  Walls are not affected.
        """
        ids = np.asarray(ids).reshape(-1)
        if ids.size and not np.issubdtype(ids.dtype, np.integer):
            raise ValueError(f"shield_current_overlaps: ids must be integer particle ids, got {ids.dtype}")
        live = self._live_ids()
        known = np.isin(ids, live)
        if not np.all(known):
            raise ValueError(f"shield_current_overlaps: no live particle with id(s) {ids[~known][:10].tolist()}")
        shielded = self.state.shielded_ids
        shielded.update(int(k) for k in ids.tolist())
        if not self.state.setup_pending:
            self._apply_sibling_overlaps()

    def _apply_sibling_overlaps(self):
        """Write the pending sibling records into the list (called by ``_rebuild`` after the carry-over)."""

        self._apply_sibling_records()
        shielded = self.state.shielded_ids
        if shielded:
            n = self.P.n_live[None]
            arrays = read(self.P, "id", "alive", rows=n)
            flagged = np.isin(arrays["id"][:n], np.array(sorted(shielded), dtype=np.int64))
            flagged &= arrays["alive"][:n] == 1
            shield_current_overlaps(self.P, self.G, self.L, self.state.parity,
                                    np.ascontiguousarray(np.r_[flagged, False].astype(np.int32)))
            shielded.clear()

    def _apply_sibling_records(self):
        records = self.state.sibling_records
        if not records:
            return
        import taichi as ti

        pairs = np.array(sorted(records), dtype=np.int64).reshape(-1, 2)
        values = np.array([records[tuple(p)] for p in pairs.tolist()])
        n = self.P.n_live[None]
        arrays = read(self.P, "id", "alive", rows=n)
        ids = arrays["id"][:n].astype(np.int64)
        alive = arrays["alive"][:n] == 1
        order = np.argsort(ids, kind="stable")
        where = np.searchsorted(ids[order], pairs)
        where = np.minimum(where, max(n - 1, 0))
        slots = order[where] if n else np.zeros_like(pairs)
        present = (ids[slots] == pairs).all(axis=1) & alive[slots].all(axis=1) if n else np.zeros(len(pairs), bool)
        pairs, values, slots = pairs[present], values[present], slots[present]
        real = np.float32 if real_type() == ti.f32 else np.float64
        row = np.concatenate([slots[:, 0], slots[:, 1]]).astype(np.int32)
        partner = np.concatenate([pairs[:, 1], pairs[:, 0]]).astype(np.int32)
        found = np.zeros(row.size, dtype=np.int32)
        if row.size:
            set_initial_overlaps(self.L, self.G, row, partner, np.concatenate([values, values]).astype(real), found)
        applied = int(np.count_nonzero(found[:len(pairs)] & found[len(pairs):]))
        self.state.sibling_overlaps_applied = self.state.sibling_overlaps_applied + applied
        self.state.sibling_overlaps_dropped = self.state.sibling_overlaps_dropped + len(records) - applied
        records.clear()

    def set_up(self):
        """Run the set-up the next step would run first (tables, dt, grid, list, first forces); idempotent."""
        if self.state.setup_pending:
            self._set_up()

    def save_state(self):
        """Everything needed to continue bit-identically, as ``dict[str, np.ndarray]``
        (:func:`breakdem.engine.state.save_state`; nothing is run)."""

        return save_state(self)

    def load_state(self, arrays, source="the state"):
        """Overwrite this simulation, built the same way as the saved one, with ``save_state()``'s
        arrays (:func:`breakdem.engine.state.load_state`; ValueError naming the field if they do not fit)."""

        load_state(self, arrays, source)

    def set_body_state(self, handle, position=None, velocity=None):
        """Move a body (handle of ``add_body``/``add_plane``/...) to ``position`` [m] (its reference point)
        and/or set its ``velocity`` [m/s], between steps (:func:`breakdem.engine.state.set_body_state`)."""

        set_body_state(self, handle, position, velocity)

    # the run's changing scalars live in self.state (breakdem/engine/run_state.py)
    time = _forward_to_state("time", "Simulated time [s].")
    step_count = _forward_to_state("step_count", "Steps taken since the start.")
    rebuild_count = _forward_to_state("rebuild_count", "Neighbour-list rebuilds so far.")
    rayleigh_time = _forward_to_state("rayleigh_time", "The smallest Rayleigh time of the last set-up [s].")
    skin_in_use = _forward_to_state("skin_in_use", "The Verlet skin of the neighbour grid [m].")
    sibling_overlaps_applied = _forward_to_state("sibling_overlaps_applied",
                                                 "Sibling δ0 records written into the list so far.")
    sibling_overlaps_dropped = _forward_to_state("sibling_overlaps_dropped",
                                                 "Sibling δ0 records dropped (the pair was not in the list).")

    @property
    def dt(self):
        """The time step [s] (a set-up runs first if particles or walls changed)."""
        if self.state.setup_pending:
            self._set_up()
        return self.state.dt

    @property
    def num_particles(self):
        """Number of live particles."""
        n = self.P.n_live[None]
        if self.state.setup_pending:
            return int(np.count_nonzero(read_one(self.P, "alive", rows=n)))
        return int(n)

    # ------------------------------------------------------------------
    # bodies and walls
    # ------------------------------------------------------------------
    def add_body(self, kinematics="fixed", velocity=(0.0, 0.0, 0.0), mass=None, free_axes=(1, 1, 1)):
        """A wall body: ``fixed``, ``prescribed`` (constant ``velocity`` [m/s]) or ``rigid`` (``mass`` [kg],
        moving under gravity and contact forces along ``free_axes``, e.g. (0, 0, 1) for a guided drop weight)."""

        if kinematics not in KINEMATICS:
            raise ValueError(f"kinematics must be one of {sorted(KINEMATICS)}, got {kinematics!r}")
        velocity = as_vec3(velocity, "velocity")
        if kinematics == "fixed" and np.any(velocity != 0.0):
            raise ValueError("a fixed body has zero velocity; use kinematics='prescribed'")
        kind = KINEMATICS[kinematics]
        if kind == RIGID:
            if mass is None or not (mass > 0.0 and math.isfinite(mass)):
                raise ValueError(f"a rigid body needs a finite mass > 0 kg, got {mass!r}")
        else:
            mass = math.inf
        free = np.asarray(free_axes, dtype=float).reshape(3)
        b = self.S.n_bodies[None]
        if b >= self.S.max_bodies:
            raise ValueError(f"at most {self.S.max_bodies} bodies are supported")
        self.S.body_kind[b] = kind
        self.S.body_mass[b] = mass if math.isfinite(mass) else 1.0
        self.S.body_free_axes[b] = free.tolist()
        self.S.velocity[b] = velocity.tolist()
        self.S.velocity_half[b] = velocity.tolist()
        self.S.displacement[b] = [0.0, 0.0, 0.0]
        self.S.n_bodies[None] = b + 1
        self.setup.bodies.append(_BodyInfo(kinematics, float(mass)))
        self.state.setup_pending = True
        return Body(b)

    def body_for(self, body, kinematics, velocity, mass, free_axes):
        """The body a new wall belongs to: ``body`` (a handle), or a new one with these kinematics."""
        if body is not None:
            return body if isinstance(body, Body) else body.body
        if kinematics is None:
            kinematics = "fixed" if velocity is None or not np.any(np.asarray(velocity) != 0.0) else "prescribed"
        return self.add_body(kinematics, (0.0, 0.0, 0.0) if velocity is None else velocity, mass,
                             (1, 1, 1) if free_axes is None else free_axes)

    def add_plane(self, point, normal, material, velocity=None, body=None, kinematics=None, mass=None,
                  free_axes=None):
        """An infinite plane through ``point`` [m] with unit ``normal`` into the domain; returns a Wall.

        It belongs to ``body`` if given, else to a new body of ``kinematics``
        (default: fixed, or prescribed if a non-zero ``velocity`` is given).
        """

        self.check_material(material)
        point = as_vec3(point, "point")
        normal = as_vec3(normal, "normal")
        length = np.linalg.norm(normal)
        if length == 0.0:
            raise ValueError("normal must be a non-zero vector")
        normal = normal / length
        handle = self.body_for(body, kinematics, velocity, mass, free_axes)
        w = self.S.n_walls[None]
        if w >= self.S.max_walls:
            self.grow_walls()
        self.S.wall_kind[w] = PLANE
        self.S.wall_body[w] = handle.index
        self.S.wall_material[w] = int(material)
        self.S.plane_point[w] = point.tolist()
        self.S.plane_normal[w] = normal.tolist()
        self.S.n_walls[None] = w + 1
        self.setup.wall_materials.append(int(material))
        if not np.any(self.setup.bodies[handle.index].reference):
            self.setup.bodies[handle.index].reference = point.copy()
        self.state.setup_pending = True
        return Wall(w, handle)

    def add_cell_planes(self, points, normal, material, masses, free_axes=(0, 0, 1), velocities=None):
        """One plane per isolation cell, each on a rigid body of its own (the strikers of a campaign).

        ``points`` (C, 3) [m]: a point of cell c's plane (its body's position);
        ``normal``: the unit normal of every copy, into the domain; ``masses``
        (C,) [kg] of the bodies, which move under gravity and the contact
        forces along ``free_axes``; ``velocities`` (C, 3) [m/s], default 0.
        Cell c's particles (``add_particles(cell=...)``) meet only cell c's
        copy.  Returns the :class:`~breakdem.engine.handles.CellPlanes` handle
        (its bodies are consecutive: ``first_body`` .. ``first_body + cells - 1``).
        """
        self.check_material(material)
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or not len(points) or not np.all(np.isfinite(points)):
            raise ValueError(f"add_cell_planes: points must be a finite (C, 3) array in m, got shape {points.shape}")
        cells = len(points)
        masses = np.broadcast_to(np.asarray(masses, dtype=float), (cells,))
        if not np.all((masses > 0.0) & np.isfinite(masses)):
            raise ValueError("add_cell_planes: every mass must be finite and > 0 kg")
        normal = as_vec3(normal, "normal")
        if np.linalg.norm(normal) == 0.0:
            raise ValueError("normal must be a non-zero vector")
        normal = normal / np.linalg.norm(normal)
        first = self.S.n_bodies[None]
        if first + cells > self.S.max_bodies:
            raise ValueError(f"add_cell_planes: {cells} bodies do not fit: at most {self.S.max_bodies} bodies "
                             f"({first} in use); pass a larger Simulation(max_bodies=...)")
        free = np.asarray(free_axes, dtype=float).reshape(3)
        velocities = np.zeros((cells, 3)) if velocities is None else np.asarray(velocities, float).reshape(cells, 3)
        S = self.S
        arrays = read(S, "body_kind", "body_mass", "body_free_axes", "velocity", "velocity_half", "displacement")
        body = slice(first, first + cells)
        arrays["body_kind"][body] = RIGID
        arrays["body_mass"][body] = masses
        arrays["body_free_axes"][body] = free
        arrays["velocity"][body] = velocities
        arrays["velocity_half"][body] = velocities
        arrays["displacement"][body] = points
        write(S, arrays)
        S.n_bodies[None] = first + cells
        self.setup.bodies.extend(_BodyInfo("rigid", float(m)) for m in masses)
        w = S.n_walls[None]
        if w >= S.max_walls:
            self.grow_walls()
            S = self.S
        S.wall_kind[w] = PLANE
        S.wall_body[w] = first
        S.wall_per_cell[w] = 1
        S.wall_material[w] = int(material)
        S.plane_point[w] = [0.0, 0.0, 0.0]
        S.plane_normal[w] = normal.tolist()
        S.n_walls[None] = w + 1
        self.setup.wall_materials.append(int(material))
        self.setup.cell_planes.append((w, first, cells))
        self.state.setup_pending = True
        return CellPlanes(w, first, cells)

    def particles_per_cell(self, cells: int) -> np.ndarray:
        """Live particles in each isolation cell 0 .. cells−1 (counted on the device, no copy of the
        particles)."""
        counts = np.zeros(int(cells), dtype=np.int32)
        if counts.size:
            particle_views.count_per_cell(self.P, counts)
        return counts

    def cell_bodies(self, handle):
        """Position [m] (C, 3), velocity [m/s] (C, 3) and force [N] (C, 3) of the bodies of a
        :class:`~breakdem.engine.handles.CellPlanes` (the force the particles exert on each)."""
        if not self._in_host_view:
            self._sum_body_forces()
        arrays = read(self.S, "displacement", "velocity", "force")
        body = slice(handle.first_body, handle.first_body + handle.cells)
        return {"position": arrays["displacement"][body].copy(), "velocity": arrays["velocity"][body].copy(),
                "force": arrays["force"][body].copy()}

    def set_cell_bodies(self, handle, positions=None, velocities=None, free_axes=None, cells=None):
        """Between steps, move the bodies of a ``CellPlanes`` handle: ``positions`` (K, 3) [m],
        ``velocities`` (K, 3) [m/s], ``free_axes`` (K, 3) of 0/1 (all 0 holds a body still: a parked
        striker), for the cells ``cells`` (K,) (default all, in order)."""
        cells = np.arange(handle.cells) if cells is None else np.asarray(cells, dtype=np.int64).reshape(-1)
        if cells.size and (cells.min() < 0 or cells.max() >= handle.cells):
            raise ValueError(f"set_cell_bodies: cells must lie in [0, {handle.cells})")
        body = handle.first_body + cells
        arrays = read(self.S, "displacement", "velocity", "velocity_half", "body_free_axes")
        if positions is not None:
            arrays["displacement"][body] = np.asarray(positions, float).reshape(len(cells), 3)
        if velocities is not None:
            v = np.asarray(velocities, float).reshape(len(cells), 3)
            arrays["velocity"][body] = v
            arrays["velocity_half"][body] = v
        if free_axes is not None:
            arrays["body_free_axes"][body] = np.asarray(free_axes, float).reshape(len(cells), 3)
        write(self.S, arrays)
        self.mark_particles_changed()

    def add_box(self, lower, upper, material, velocity=None, body=None, kinematics=None, mass=None,
                free_axes=None):
        """Six inward-facing planes bounding [lower, upper] [m], on one body; returns a Box."""
        lower, upper = as_vec3(lower, "lower"), as_vec3(upper, "upper")
        if not np.all(upper > lower):
            raise ValueError(f"add_box: upper {upper} must exceed lower {lower} on every axis")
        handle = self.body_for(body, kinematics, velocity, mass, free_axes)
        walls = []
        for axis in range(3):
            n = np.zeros(3)
            n[axis] = 1.0
            walls.append(self.add_plane(lower, n, material, body=handle))
            walls.append(self.add_plane(upper, -n, material, body=handle))
        self.setup.bodies[handle.index].reference = lower.copy()
        self.setup.box_bounds.append((lower, upper))
        return Box(tuple(walls), handle)

    def add_mesh(self, path_or_mesh, material, **kwargs):
        """A triangle-mesh surface (STL, OBJ, ... or a TriangleMesh) on a body; see
        :func:`breakdem.engine.surfaces.add_mesh` for the keywords (velocity, body, kinematics, mass,
        free_axes, scale, translation, contacts_per_particle)."""

        return add_mesh(self, path_or_mesh, material, **kwargs)

    def add_sphere(self, center, radius, material, **kwargs):
        """An exact sphere surface (a ball striker) on a body; see :func:`breakdem.engine.surfaces.add_sphere`."""

        return add_sphere(self, center, radius, material, **kwargs)

    def body(self, handle):
        """State of a body: position (reference point + displacement) [m], displacement, velocity [m/s],
        force [N] (sum of the contact forces the particles exert on it), mass [kg], kinematics."""
        b = handle.index if isinstance(handle, Body) else handle.body.index
        if not self._in_host_view:
            self._sum_body_forces()
        arrays = read(self.S, "displacement", "velocity", "force")
        displacement = arrays["displacement"][b]
        return {"position": self.setup.bodies[b].reference + displacement, "displacement": displacement,
                "velocity": arrays["velocity"][b], "force": arrays["force"][b],
                "mass": self.setup.bodies[b].mass, "kinematics": self.setup.bodies[b].kind}

    @contextlib.contextmanager
    def host_view(self):
        """A block of host reads of the current state (a snapshot's records): the bodies' forces are
        summed once, and each container is copied from the device once
        (:func:`breakdem.kernels.field_group.reading`).  Nothing inside may change the state."""
        if self._in_host_view:
            yield
            return
        self._sum_body_forces()
        self._in_host_view = True
        try:
            with reading():
                yield
        finally:
            self._in_host_view = False

    def _sum_body_forces(self):
        sum_body_forces(self.P, self.S, self.H)

    # ------------------------------------------------------------------
    # set-up: tables, time step, grid, first forces
    # ------------------------------------------------------------------
    def _host_particles(self):
        n = self.P.n_live[None]
        arrays = read(self.P, "alive", "radius", "material", "x", rows=n)
        alive = arrays["alive"][:n] == 1
        return (arrays["radius"][:n][alive], arrays["material"][:n][alive],
                arrays["x"][self.state.parity, :n][alive])

    def _set_up(self):
        radius, material, position = self._host_particles()
        if self.setup.cell_planes:
            n = self.P.n_live[None]
            arrays = read(self.P, "alive", "cell", rows=n)
            cells = arrays["cell"][:n][arrays["alive"][:n] == 1]
            fewest = min(count for _, _, count in self.setup.cell_planes)
            if cells.size and cells.max() >= fewest:
                raise ValueError(f"a particle of isolation cell {int(cells.max())} meets a per-cell wall of "
                                 f"{fewest} cells (add_cell_planes): give every cell its body")
        used, counts = np.unique(material, return_counts=True)
        used = used.tolist()
        # pairs that can meet: particle materials among themselves (a lone particle needs no
        # self-contact) and with every wall material
        pairs = {(a, b) for a in used for b in used if a != b or counts[used.index(a)] > 1}
        pairs |= {(a, w) for a in used for w in self.setup.wall_materials} | {(w, a) for a in used for w in self.setup.wall_materials}
        self._write_contact_table(pairs)
        self._set_time_step(radius, material)
        if radius.size:
            self._configure_grid(radius, position)
        integrate.set_half_step_velocities(self.P, self.state.parity)
        kb.set_half_step_velocities_of_bodies(self.S)
        self._rebuild()
        self.M = mesh_walls(self, float(radius.max()) if radius.size else 0.0)
        hook, BM, BB = self._breakage_tables()
        if self._steps_serially():
            ks.advance_serially(self.P, self.G, self.L, self.S, self.H, self.T, self.C, self.state.parity,
                                self.step_count, 1, 1, ks.SETUP, self._has_rigid_bodies(), self.M,
                                hook is not None, BM, BB)
        else:
            ks.compute_forces_and_advance(self.P, self.G, self.L, self.S, self.H, self.T, self.C,
                                          self.state.parity, self.step_count, ks.SETUP,
                                          self._has_rigid_bodies(), self.M, hook is not None, BM, BB)
        self.state.setup_pending = False

    def _has_rigid_bodies(self):
        return any(b.kind == "rigid" for b in self.setup.bodies)

    def _set_time_step(self, radius, material):
        if radius.size == 0:
            if self.state.dt is None:
                raise ValueError("dt is None and there are no particles to derive it from; add particles or give dt")
            self.C.dt[None] = self.state.dt
            return
        limit, what = math.inf, ""
        for m in np.unique(material):
            mat = self.setup.materials[int(m)]
            r = radius[material == m].min()
            t = float(rayleigh_time(r, mat.density, mat.young_modulus, mat.poisson_ratio))
            if t < limit:
                limit, what = t, f"the smallest particle of material {mat.name!r} (radius {r:.6g} m)"
        self.rayleigh_time = limit
        if self._user_dt is None:
            self.state.dt = self._dt_safety * limit
        else:
            check_time_step(self._user_dt, limit, self.max_dt_fraction, what)
            self.state.dt = self._user_dt
        self.C.dt[None] = self.state.dt

    def _configure_grid(self, radius, position):
        r_max, r_min = float(radius.max()), float(radius.min())
        skin = self.skin if self.skin is not None else 0.2 * r_min
        if not (skin > 0.0):
            raise ValueError(f"skin must be > 0 m, got {skin!r}")
        n_levels = int(min(MAX_LEVELS, max(1, math.floor(math.log2(r_max / r_min)) + 1)))
        reference = r_max * (1.0 + 1e-12)
        lower, upper = position.min(axis=0), position.max(axis=0)
        for lo, up in self.setup.box_bounds + ([self.domain] if self.domain is not None else []):
            lower, upper = np.minimum(lower, lo), np.maximum(upper, up)
        G = self.G
        budget, base = G.table_size, 0
        # each particle's level (kernels/neighbors.py level_of_radius), for the brick widths
        particle_level = np.clip(np.floor(np.log2(reference / radius)), 0, n_levels - 1).astype(np.int64)
        for level in range(n_levels):
            h = (2.0 * reference / 2.0 ** level + skin) * (1.0 + 1e-9)
            origin = lower - h
            dims = np.ceil((upper - lower + 2.0 * h) / h).astype(np.int64) + 1
            cells = int(np.prod(dims))
            linear = base + cells <= budget
            G.cell_size[level] = h
            G.origin[level] = origin.tolist()
            G.dims[level] = [int(min(d, 2 ** 30)) for d in dims]
            G.linear[level] = int(linear)
            G.base[level] = base
            G.brick_width[level] = 1
            if linear:
                base += cells
                # slot order of the level (breakdem/engine/cell_order.py): bricks about one pair block big
                cell = np.clip(np.floor((position[particle_level == level] - origin) / h), 0, dims - 1)
                occupied = len(np.unique(cell.astype(np.int64) @ np.array([1, dims[0], dims[0] * dims[1]])))
                density = cell.shape[0] / max(occupied, 1)
                G.brick_width[level] = brick_width(radius.size, self.pair_blocks, dims, density)
        G.n_levels[None] = n_levels
        self.write_cell_order()
        G.reference_radius[None] = reference
        G.skin[None] = skin
        self.C.half_skin_squared[None] = (0.5 * skin) ** 2
        self.state.n_levels = n_levels
        self.skin_in_use = skin

    def write_cell_order(self):
        """``G.cell_rank`` from the grid's dense levels and their brick widths (:mod:`breakdem.engine.cell_order`)."""

        G = self.G
        grid = read(G, "dims", "base", "linear", "brick_width")
        dims, base, linear, width = grid["dims"], grid["base"], grid["linear"], grid["brick_width"]
        levels = [(int(base[k]), dims[k], int(width[k])) for k in range(G.n_levels[None]) if linear[k] == 1]
        write(G, {"cell_rank": bucket_table(G.table_size, levels)})

    def _rebuild(self):
        P, G, parity = self.P, self.G, self.state.parity
        self._mirror_pair_history()  # both slots of every pair as the owner left them
        nb.snapshot_history(P, G, self.L)
        nb.bin_particles_by_bucket(P, G, parity)
        n_before = P.n_live[None]
        filed = G.bucket_start[G.table_size + 1]
        if filed != n_before:
            # never drop particles silently (a driver that cut a loop short did, see kernels/scan.py)
            raise RuntimeError(
                f"neighbour rebuild filed {filed} of {n_before} particle slots in the bucket table "
                f"(backend {self.arch}); this is a defect of the backend or of breakdem, please report it")
        nb.sort_particles_by_bucket(P, G, parity)
        sort_wall_history(self.H, self.S, G, n_before)
        multilevel = int(self.state.n_levels > 1)
        nb.count_neighbors(P, G, self.L, parity)
        counted_in = self.L  # (holds the count's finds, which the fill copies, unless the list is regrown)
        self._ensure_list_capacity(G.total_entries[None])
        if multilevel:
            # fill the own rows once to credit cross-level finds to the bigger particles
            nb.fill_neighbors(P, G, self.L, parity, 0, int(self.L is counted_in))
            nb.count_reverse_neighbors(P, G, self.L)
            self._ensure_list_capacity(G.total_entries[None])
        nb.fill_neighbors(P, G, self.L, parity, multilevel, int(self.L is counted_in))
        G.pair_blocks[None] = self.pair_blocks
        order_rows_by_role(P, G, self.L)
        nb.carry_over_history(P, G, self.L, parity)
        link_mirror_slots(P, G, self.L)
        self._apply_sibling_overlaps()
        mark_far_walls(P, self.S, self.H, G, parity)
        self.C.rebuild_needed[None] = 0
        self.rebuild_count += 1

    def _ensure_list_capacity(self, total):
        if total > self.L.list_capacity:
            self._grow_list(total)

    # ------------------------------------------------------------------
    # stepping
    # ------------------------------------------------------------------
    def step(self, n=1):
        """Advance ``n`` time steps (kernel launches only; flags read every ``check_interval`` steps).

        With breakage attached (:meth:`attach_breakage`), the fused step checks
        every particle's stressing event; when a particle is to be replaced or
        a surface loss is due, the loop stops after that step, the hook's
        ``on_action()`` handles it (replacement: a set-up follows), and the
        remaining steps go on.  Under the ``active`` CPU wait policy idle-priority helpers keep the
        cores awake while it runs (:mod:`breakdem.engine.cpu_wait`).
        """

        n = int(n)
        # (the cores' wait policy between the step kernels; serial steps leave the other cores idle)
        with cpu_wait.stepping(self.arch, parallel=not self._steps_serially()):
            while n > 0:
                done = self._advance(n)
                n -= done
                hook = self._breakage_hook()
                if hook is not None and hook.B.action[None]:
                    hook.on_action()

    def attach_breakage(self, hook):
        """Check breakage inside every step: ``hook`` (a :class:`breakdem.breakage.coupling.DemBreakage`,
        kept by weak reference) has tables ``M``, ``B`` and methods ``before_steps()`` (called after
        a set-up, before stepping) and ``on_action()`` (called when the step raised ``B.action``).
        ``None`` detaches; a new hook means a recompilation of the step kernel."""
        self._breakage_ref = None if hook is None else weakref.ref(hook)

    def _breakage_hook(self):
        ref = self._breakage_ref
        return None if ref is None else ref()

    def _breakage_tables(self):
        hook = self._breakage_hook()
        if hook is None or hook.B is None:
            return None, NO_BREAKAGE, NO_BREAKAGE
        return hook, hook.M, hook.B

    def _advance(self, n):
        """Up to ``n`` steps in one fused loop; returns how many were taken (fewer when the breakage
        check raised its flag: the state is then the synchronised one at the end of that step)."""

        if self.state.setup_pending:
            self._set_up()
        hook = self._breakage_hook()
        if hook is not None:
            hook.before_steps()
            if self.state.setup_pending:
                self._set_up()
        hook, BM, BB = self._breakage_tables()
        breakage = hook is not None
        P, G, S, H, T, C = self.P, self.G, self.S, self.H, self.T, self.C
        rigid = self._has_rigid_bodies()
        first = self.step_count + 1
        ks.begin_step(P, S, C, self.state.parity, first)
        self.state.parity ^= 1
        done = n
        serial = self._steps_serially()
        k = 0
        while k < n:
            if C.rebuild_needed[None]:
                self._rebuild()
            if serial:
                # the steps up to the next event check in one launch; it stops early where the
                # loop below would do something between two launches (kernels/step.py)
                limit = self.check_interval - k % self.check_interval
                ks.advance_serially(P, G, self.L, S, H, T, C, self.state.parity, first + k, n - k, limit,
                                    ks.FINISH, rigid, self.M, breakage, BM, BB)
                k += C.steps_taken[None]
                self.state.parity = C.parity_now[None]
                last = k == n
                acted = breakage and not last and BB.action[None]
            else:
                last = k == n - 1
                ks.compute_forces_and_advance(P, G, self.L, S, H, T, C, self.state.parity, first + k,
                                              ks.FINISH if last else ks.CONTINUE, rigid, self.M, breakage, BM, BB)
                k += 1
                acted = breakage and not last and BB.action[None]
                if not last and not acted:
                    self.state.parity ^= 1
            if acted:
                # stop after step first + k − 1: x and the forces of that step are stored (the kernel
                # stores forces when breakage is on, and held the bodies back), v and ω follow
                # from them exactly as in the kernel; the kick and drift it did into the other
                # parity slot are dropped and redone by the next begin_step

                finish_kicks(P, C, self.state.parity)
                C.rebuild_needed[None] = 0
                done = k
                break
            if k % self.check_interval == 0 and not last:
                self._raise_on_events(first + k - 1)
        self.step_count += done
        self.time += done * self.state.dt
        self._raise_on_events(self.step_count)
        return done

    def _steps_serially(self):
        """Whether the steps run as :func:`kernels.step.advance_serially` (several per launch, one
        thread) rather than one parallel launch each: on the CPU, up to SERIAL_MAX_PARTICLES
        particles (``serial_max_particles``; 0: never), where a launch costs more than what the
        other cores save, and at any size when the CPU backend has one thread."""
        if self.arch != "cpu" or self.serial_max_particles == 0:
            return False
        # on one thread a parallel launch has nothing to share out: the serial loop is the same work
        return backend.cpu_threads() == 1 or self.P.n_live[None] <= self.serial_max_particles

    def run(self, duration):
        """Advance by ``duration`` seconds of simulated time (rounded to whole steps)."""
        if self.state.setup_pending:
            self._set_up()
        self.step(max(1, int(round(float(duration) / self.state.dt))))

    def _mirror_pair_history(self):
        """The step updates a once-evaluated pair's history in its owner slot only: copy it into the
        other slot (kernels/pair_blocks.py).  Nothing to copy with blocks of one slot (GPUs, or fewer
        particles than blocks): every pair is evaluated from both sides."""

        if self.G.pair_block_size[None] > 1:
            mirror_pair_history(self.G, self.L)

    def _raise_on_events(self, step_now):
        self._mirror_pair_history()  # before the host (or an error's reader) can look at the contacts
        C = self.C
        check_mesh_overflow(self)
        if self.P.overflow[None]:
            self.P.overflow[None] = 0
            raise CapacityError(
                f"a kernel tried to insert a particle with no free slot (capacity {self.capacity}); call "
                f"sim.reserve(count) before inserting, or construct Simulation(capacity=...) larger")
        checks = [
            ("nonfinite", "a position or velocity became NaN or infinite",
             "reduce dt (or dt_safety), check material constants and initial velocities"),
            ("overlap", f"an overlap exceeded max_overlap_fraction = {C.max_overlap_fraction[None]:g} of the "
                        "smaller radius",
             "reduce dt (or dt_safety), lower impact velocities, or avoid creating overlapping particles"),
            ("outside", "a particle left the declared domain",
             "check the walls and dt, or enlarge Simulation(domain=...)"),
        ]
        if not C.event_flag[None]:
            return
        n = self.P.n_live[None]
        arrays = read(self.P, "id", *(event + "_step" for event, _, _ in checks), rows=n)
        ids = arrays["id"][:n]
        for event, what, advice in checks:
            steps = arrays[event + "_step"][:n]
            hit = steps != NO_EVENT
            if np.any(hit):
                step_at = int(steps[hit].min())
                particle = int(ids[hit & (steps == step_at)].min())
                t = self.time + (step_at - self.step_count) * self.state.dt if step_at <= step_now else self.time
                self._clear_events()  # reported once; the state is left as it was for inspection
                raise SimulationUnstable(
                    f"unstable run: {what} (particle id {particle}, first at step {step_at}, t = {t:.6g} s, "
                    f"dt = {self.state.dt:.6g} s); {advice}")
        C.event_flag[None] = 0

    def _clear_events(self):
        fill(self.P, NO_EVENT, *(event + "_step" for event in EVENTS))
        self.C.event_flag[None] = 0

    # ------------------------------------------------------------------
    # read-out
    # ------------------------------------------------------------------
    def particles(self):
        """Live particles as numpy arrays (engine slot order; ``id`` is stable). SI units.

        Keys: id, position, velocity, angular_velocity, radius, mass, material,
        force (sum of contact forces, N), torque, normal_work_loading (J: the largest value of
        normal_work_net, the running sum of its share of the signed contact work, since its last
        stressing event ended), fracture_energy, damage, generation, parent_id, family, cell.
        """

        return particle_arrays(self)

    def reset_normal_work_loading(self, ids=None):
        """Set ``normal_work_loading`` and its running sum ``normal_work_net`` to 0 (of the given ids,
        or of all particles).

        With breakage attached, the stressing events of those particles are closed too (not
        evaluated): an open event always has W > 0, which the step's check relies on
        (:func:`kernels.breakage.check_in_step`).
        """
        hook = self._breakage_hook()
        if hook is not None:
            hook.close_events(ids)
        arrays = read(self.P, "normal_work_loading", "normal_work_net", "id")
        for name in ("normal_work_loading", "normal_work_net"):
            a = arrays[name]
            if ids is None:
                a[:] = 0.0
            else:
                n = self.P.n_live[None]
                a[:n][np.isin(arrays["id"][:n], np.asarray(ids))] = 0.0
        write(self.P, {name: arrays[name] for name in ("normal_work_loading", "normal_work_net")})

    def contacts(self):
        """Active contacts (overlap > 0), pairs once: see :func:`breakdem.engine.views.contact_arrays`."""

        return contact_arrays(self)

    def energy(self):
        """Energies [J]: kinetic_translational, kinetic_rotational, gravitational_potential,
        elastic_normal, elastic_tangential, total."""

        return energies(self)
