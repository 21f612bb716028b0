"""The host-side state of a :class:`breakdem.engine.simulation.Simulation`, declared in one place.

Two records, besides the kernels' containers (``kernels/``):

- :class:`RunState`: what changes while the simulation runs (time, step
  count, the parity slot, dt, whether a set-up is pending, the sibling
  records not yet written into the list).  :mod:`breakdem.engine.state`
  saves and restores exactly these fields (``dataclasses.fields``); the
  metadata key ``saved_as`` is a field's key in a saved state's ``host``
  entry, ``arrays`` marks the two fields saved as arrays.
- :class:`SceneSetup`: what the scene builds before the run and the run
  only reads (materials, contact pairs, bodies, wall materials, mesh and
  sphere surfaces, the host copy of the pair tables).  A state is loaded
  into a simulation built the same way, so these are not saved; the
  signature of a state (``breakdem.engine.state``) checks that they match.

Other modules read and write these through ``sim.state`` and ``sim.setup``.
"""

from __future__ import annotations

from dataclasses import dataclass, field


def _saved_as(key: str, **kwargs):
    return field(metadata={"saved_as": key}, **kwargs)


@dataclass
class RunState:
    """What changes during a run (host side); saved and restored field by field."""

    time: float = _saved_as("time", default=0.0)                      # simulated time [s]
    step_count: int = _saved_as("step_count", default=0)
    rebuild_count: int = _saved_as("rebuild_count", default=0)        # neighbour-list rebuilds
    parity: int = _saved_as("_parity", default=0)                     # slot of x, v_half, ω_half the next step reads
    dt: float | None = _saved_as("_dt", default=None)                 # time step [s] (None: from the particles)
    rayleigh_time: float | None = _saved_as("rayleigh_time", default=None)   # smallest T_R of the set-up [s]
    skin_in_use: float | None = _saved_as("skin_in_use", default=None)       # Verlet skin of the grid [m]
    n_levels: int = _saved_as("_n_levels", default=1)                 # levels of the neighbour grid
    setup_pending: bool = _saved_as("_dirty", default=True)           # particles or walls changed since the set-up
    sibling_overlaps_applied: int = _saved_as("sibling_overlaps_applied", default=0)
    sibling_overlaps_dropped: int = _saved_as("sibling_overlaps_dropped", default=0)
    # sibling δ0 records (id a, id b) -> δ0 [m] and shield requests (ids) not yet written into the list
    sibling_records: dict = field(default_factory=dict, metadata={"arrays": True})
    shielded_ids: set = field(default_factory=set, metadata={"arrays": True})


@dataclass
class SceneSetup:
    """What the scene builds before a run; read, not changed, while it runs."""

    materials: list = field(default_factory=list)        # per material id: name, density, E, ν
    pairs: dict = field(default_factory=dict)            # (id a, id b) -> (restitution, friction, rolling friction)
    bodies: list = field(default_factory=list)           # per body: kind, mass, reference point
    wall_materials: list = field(default_factory=list)   # per wall: material id
    box_bounds: list = field(default_factory=list)       # (lower, upper) per add_box [m]
    mesh_surfaces: list = field(default_factory=list)    # (TriangleMesh, first wall, slots) per add_mesh
    sphere_surfaces: list = field(default_factory=list)  # (wall, centre, radius) per add_sphere
    cell_planes: list = field(default_factory=list)      # (wall, first body, cells) per add_cell_planes
    host_tables: dict | None = None                      # host copy of the pair tables (f64)
