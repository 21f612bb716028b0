"""The complete state of a :class:`breakdem.engine.simulation.Simulation`, as numpy arrays, and back.

:func:`save_state` returns everything the kernels and the step loop work
on, so that a Simulation *built the same way* (same constructor arguments,
materials, contact pairs, bodies and surfaces, in the same order) and given
it with :func:`load_state` continues exactly as the original would (same
kernels on the same numbers: bit-identical on the CPU).  Nothing is run:
a state saved with a set-up pending (particles just added) is loaded with
that set-up pending too.

Keys (``dict[str, np.ndarray]``):

- ``"<container>.<field>"`` for every field of the engine containers
  ``P`` (particles), ``G`` (neighbour grid), ``L`` (Verlet list and pair
  history, incl. the sibling δ0 ``initial_overlap``), ``S`` (walls and
  bodies), ``H`` (wall-contact history), ``T`` (pair tables), ``C`` (run
  control); shapes follow the capacities recorded in ``host``;
- ``"host_tables.<name>"``: the host copy of the pair tables (f64, what
  ``energy()`` reads);
- ``"siblings.pairs"`` (P, 2) int64 ids, ``"siblings.initial_overlap"``
  (P,) [m], ``"siblings.shielded"`` (K,) int64 ids: the sibling records and
  shield requests not yet written into the list (``add_sibling_overlaps``,
  ``shield_current_overlaps``);
- ``"host"``: JSON (uint8 bytes) of the run's scalars, every field of
  :class:`breakdem.engine.run_state.RunState` under its ``saved_as`` key
  (time, step count, parity, dt, the set-up flag, ...), the capacities, the
  bodies' host state (kind, mass, reference point) and the mesh broad-phase
  reach; the scene signature (:class:`~breakdem.engine.run_state.SceneSetup`)
  is compared at load.

The mesh and sphere surfaces themselves (``Simulation.M``) are geometry of
the scene: they are re-made from the rebuilt scene with the saved reach.
"""

from __future__ import annotations

import json
from dataclasses import fields

import numpy as np

from breakdem.engine.handles import Body, as_vec3
from breakdem.engine.run_state import RunState
from breakdem.engine.surfaces import mesh_walls
from breakdem.kernels.field_group import array_dtype, array_shape, read, write
from breakdem.kernels.mesh_contacts import MeshWalls
from breakdem.kernels.pair_blocks import SIBLING_FLAG

CONTAINERS = ("P", "G", "L", "S", "H", "T", "C")
# lookup tables that are functions of the saved grid configuration: not saved, rebuilt at load
DERIVED = ("G.cell_rank",)  # the brick-order bucket table (breakdem/engine/cell_order.py)
# what a kernel reports to the host right after it runs, read at once: not state
SCRATCH = ("C.steps_taken", "C.parity_now")
# fields added after format 3, with the value that reproduces what states saved before them did
ADDED_LATER = {"G.brick_width": 2 ** 30,   # (≥ the grid: row-by-row cell order)
               "P.cell": 0, "S.wall_per_cell": 0,   # (one isolation cell, no per-cell walls)
               "P.normal_work_net": 0.0}   # (restarts the running sum: an open event keeps its W)
# the run's scalars: every field of RunState with a ``saved_as`` key (breakdem/engine/run_state.py)
HOST_SCALARS = tuple(f for f in fields(RunState) if "saved_as" in f.metadata)
FORMAT = 3  # 2: pending_surface_loss moved from the breakage state (per id) to the particles (per slot)
#            3: pair roles and mirror slots (L.role, L.mirror, G.pair_blocks: kernels/pair_blocks.py)


def _scene_signature(sim) -> dict:
    """What 'built the same way' means: compared at load, field by field."""
    return {"materials": [[m.name, m.density, m.young_modulus, m.poisson_ratio] for m in sim.setup.materials],
            "pairs": sorted([list(k) + list(v) for k, v in sim.setup.pairs.items()]),
            "wall_materials": list(sim.setup.wall_materials),
            "bodies": [[b.kind, b.mass] for b in sim.setup.bodies],
            "meshes": len(sim.setup.mesh_surfaces),
            "spheres": len(sim.setup.sphere_surfaces),
            "cell_planes": [list(entry) for entry in sim.setup.cell_planes],
            "precision": sim.precision}


def save_state(sim) -> dict[str, np.ndarray]:
    """Every array and host value needed to continue ``sim`` bit-identically (module docstring)."""
    arrays = {}
    for container in CONTAINERS:
        owner = getattr(sim, container)
        names = [name for name in owner.group.names if f"{container}.{name}" not in DERIVED + SCRATCH]
        arrays.update((f"{container}.{name}", a) for name, a in read(owner, *names).items())
    for name, table in (sim.setup.host_tables or {}).items():
        arrays[f"host_tables.{name}"] = np.asarray(table, dtype=float).copy()
    records = sim.state.sibling_records
    pairs = sorted(records)
    arrays["siblings.pairs"] = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    arrays["siblings.initial_overlap"] = np.array([records[p] for p in pairs], dtype=float)
    arrays["siblings.shielded"] = np.array(sorted(sim.state.shielded_ids), dtype=np.int64)
    host = {f.metadata["saved_as"]: getattr(sim.state, f.name) for f in HOST_SCALARS}
    host.update(format=FORMAT, capacity=int(sim.capacity), list_capacity=int(sim.L.list_capacity),
                max_walls=int(sim.S.max_walls), max_bodies=int(sim.S.max_bodies),
                bodies=[{"kind": b.kind, "mass": b.mass, "reference": [float(c) for c in b.reference]}
                        for b in sim.setup.bodies],
                mesh_reach=None if getattr(sim, "M", None) is None else float(sim.M.reach),
                scene=_scene_signature(sim))
    arrays["host"] = np.frombuffer(json.dumps(host, default=_json_default).encode(), dtype=np.uint8).copy()
    return arrays


def _json_default(value):
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    raise TypeError(f"cannot save {value!r} in the engine state")


def load_state(sim, arrays, source="the state") -> None:
    """Overwrite ``sim`` (built the same way as the saved one) with ``arrays`` from :func:`save_state`.

    Raises ``ValueError`` naming the field (``source`` says where the arrays
    came from, e.g. a checkpoint path) when the state does not fit: another
    scene, precision or wall count.
    """
    arrays = dict(arrays)
    if "host" not in arrays:
        raise ValueError(f"{source}: no 'host' entry: not an engine state from Simulation.save_state")
    host = json.loads(np.asarray(arrays.pop("host")).tobytes().decode())
    if host.get("format") != FORMAT:
        raise ValueError(f"{source}: engine state format {host.get('format')!r}, this engine reads {FORMAT}")
    mine = _scene_signature(sim)
    for key, value in host["scene"].items():
        if json.loads(json.dumps(mine.get(key), default=_json_default)) != value:
            raise ValueError(f"{source}: the simulation was built differently ({key}: saved {value!r}, "
                             f"this one {mine.get(key)!r}); build it like the saved one before load_state")
    if host["max_bodies"] != sim.S.max_bodies:
        raise ValueError(f"{source}: S.max_bodies saved {host['max_bodies']}, this simulation {sim.S.max_bodies}")
    if sim.S.max_walls > host["max_walls"]:
        raise ValueError(f"{source}: S.max_walls saved {host['max_walls']}, this simulation {sim.S.max_walls} "
                         f"(Simulation(max_walls=...) differs, or it has more walls)")
    sim.resize_buffers(int(host["capacity"]), int(host["list_capacity"]), int(host["max_walls"]))
    for key, value in ADDED_LATER.items():
        if key not in arrays:
            group, _, name = key.partition(".")
            field = getattr(getattr(sim, group), name)
            arrays[key] = np.full(array_shape(field), value, dtype=array_dtype(field))
    loaded = {container: {} for container in CONTAINERS}
    for key, value in arrays.items():
        group, _, name = key.partition(".")
        if group not in CONTAINERS or key in DERIVED + SCRATCH:
            continue
        owner = getattr(sim, group)
        if name not in owner.group.names:
            raise ValueError(f"{source}: field {key} is not a field of this engine's {group} container")
        field = getattr(owner, name)
        expected = array_shape(field)
        if tuple(value.shape) != tuple(expected):
            raise ValueError(f"{source}: field {key} has shape {tuple(value.shape)}, this simulation's "
                             f"{tuple(expected)}: it was saved from a simulation of other sizes")
        if key == "L.role" and "L.initial_overlap" in arrays:
            # the sibling flag of kernels/pair_blocks.py where a δ0 is held (states saved before the
            # flag existed have none; setting it again is harmless), over the list's slots: at an odd
            # list capacity the i32 L.role has a padding entry the f64 L.initial_overlap lacks
            # (kernels/field_group.py)

            slots = min(len(value), len(arrays["L.initial_overlap"]))
            sibling = np.zeros(len(value), dtype=bool)
            sibling[:slots] = np.asarray(arrays["L.initial_overlap"])[:slots] != 0.0
            value = np.where(sibling, value | SIBLING_FLAG, value)
        loaded[group][name] = value
    for group, values in loaded.items():
        write(getattr(sim, group), values)
    missing = [f"{c}.{n}" for c in CONTAINERS for n in getattr(sim, c).group.names
               if f"{c}.{n}" not in arrays and f"{c}.{n}" not in DERIVED + SCRATCH]
    if missing:
        raise ValueError(f"{source}: field(s) {', '.join(missing[:5])} missing from the saved state")
    for f in HOST_SCALARS:
        if f.metadata["saved_as"] in host:
            setattr(sim.state, f.name, host[f.metadata["saved_as"]])
    sim.state.setup_pending = bool(sim.state.setup_pending)
    for body, saved in zip(sim.setup.bodies, host["bodies"]):
        body.reference = np.array(saved["reference"], dtype=float)
    tables = {k.split(".", 1)[1]: v.copy() for k, v in arrays.items() if k.startswith("host_tables.")}
    if tables:
        sim.setup.host_tables = tables
    pairs = np.asarray(arrays.get("siblings.pairs", np.zeros((0, 2), np.int64))).reshape(-1, 2)
    values = np.asarray(arrays.get("siblings.initial_overlap", np.zeros(0)))
    sim.state.sibling_records = {(int(a), int(b)): float(v) for (a, b), v in zip(pairs.tolist(), values)}
    sim.state.shielded_ids = {int(k) for k in np.asarray(arrays.get("siblings.shielded", [])).tolist()}
    sim.write_cell_order()  # (DERIVED: from the loaded grid levels)
    _restore_surface_tables(sim, host.get("mesh_reach"))


def _restore_surface_tables(sim, reach):
    """Mesh/sphere tables for the rebuilt scene, with the saved broad-phase reach (it orders the candidates)."""

    surfaces = sim.setup.mesh_surfaces
    current = getattr(sim, "M", None)
    if reach is None:
        return   # saved before its first set-up: the loaded one makes them at its own
    if not surfaces:
        sim.M = mesh_walls(sim, 0.0)   # spheres only or nothing: no reach involved
    elif current is None or current.reach != reach or current.num_meshes != len(surfaces):

        if current is not None:
            sim.keep_alive(current)   # kernels compiled for it keep its fields (breakdem.engine.surfaces)
        meshes, first, slots = zip(*surfaces)
        sim.M = MeshWalls(meshes, first, slots, reach=reach, spheres=sim.setup.sphere_surfaces)


def set_body_state(sim, handle, position=None, velocity=None) -> None:
    """Move a body to ``position`` [m] (its reference point) and/or give it ``velocity`` [m/s], between steps.

    The half-step velocity is set too and a set-up is requested before the
    next step (it recomputes the half-step velocities and the first forces).
    """

    b = handle.index if isinstance(handle, Body) else handle.body.index
    if not (0 <= b < len(sim.setup.bodies)):
        raise ValueError(f"set_body_state: no body {b} (the simulation has {len(sim.setup.bodies)})")
    if position is not None:
        sim.S.displacement[b] = (as_vec3(position, "position") - sim.setup.bodies[b].reference).tolist()
    if velocity is not None:
        v = as_vec3(velocity, "velocity")
        if sim.setup.bodies[b].kind == "fixed" and np.any(v != 0.0):
            raise ValueError("set_body_state: a fixed body has zero velocity")
        sim.S.velocity[b] = v.tolist()
        sim.S.velocity_half[b] = v.tolist()
    sim.mark_particles_changed()
