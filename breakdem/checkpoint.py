"""Checkpoints of a run: every engine field, the host-side step state and the breakage state.

A checkpoint holds the complete state the kernels work on (particles with
their half-step velocities, neighbour grid and Verlet list with the
tangential contact history, wall bodies and wall-contact history, contact
tables, run control), so a simulation restored from it continues exactly
as the original would have (same kernels on the same numbers: bit-identical
on the CPU).  What the scene defines (materials, pairs, walls) is rebuilt
from the scene first, in the same order, then overwritten by the saved
fields.

One ``.npz`` file, written atomically (write then rename), holds

- ``<container>.<field>`` and ``host``: the engine;
- ``breakage/<name>``: the :class:`breakdem.breakage_in_dem.DemBreakage`
  state when the run has breakage (:mod:`breakdem.breakage_state`);
- ``record``: the caller's own record as JSON (the runner's loop state), so
  that engine, breakage and loop state always come from the same moment.

This reaches into :class:`breakdem.simulation.Simulation`'s containers
(each a ``FieldGroup`` that lists its fields); it belongs in the engine as
``Simulation.save_state``/``load_state`` once the engine offers them.
"""

from __future__ import annotations

import io
import json

import numpy as np

from breakdem.output.atomic import write_bytes_atomic

CONTAINERS = ("P", "G", "L", "S", "H", "T", "C")
HOST_SCALARS = ("time", "step_count", "rebuild_count", "_parity", "_dt", "rayleigh_time", "skin_in_use",
                "_n_levels", "capacity")


def state_arrays(sim) -> dict[str, np.ndarray]:
    """Every field of every engine container, as ``"<container>.<field>"`` -> array."""
    sim.dt          # runs a pending set-up (what the next step would do first)
    arrays = {}
    for container in CONTAINERS:
        owner = getattr(sim, container)
        for name in owner.group.names:
            arrays[f"{container}.{name}"] = getattr(owner, name).to_numpy()
    host = {name: getattr(sim, name, None) for name in HOST_SCALARS}
    host["bodies"] = [{"kind": b.kind, "mass": b.mass, "reference": list(map(float, b.reference))}
                      for b in sim._bodies]
    host["list_capacity"] = int(sim.L.list_capacity)
    host["max_walls"] = int(sim.S.max_walls)
    arrays["host"] = np.frombuffer(json.dumps(host, default=float).encode(), dtype=np.uint8)
    return arrays


BREAKAGE_PREFIX = "breakage/"
RECORD = "record"


def save(path, sim, breakage=None, record: dict | None = None) -> None:
    """Write the state of ``sim`` (and of ``breakage``, a DemBreakage, and ``record``, a
    JSON-able dict) to ``path`` (.npz) atomically: one file, complete or absent."""
    arrays = state_arrays(sim)
    if breakage is not None:
        from breakdem.breakage_state import save_state

        arrays.update({BREAKAGE_PREFIX + k: v for k, v in save_state(breakage).items()})
    if record is not None:
        arrays[RECORD] = np.frombuffer(json.dumps(record).encode(), dtype=np.uint8)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    write_bytes_atomic(path, buffer.getvalue())


def read(path) -> dict[str, np.ndarray]:
    """Every array of the checkpoint at ``path``."""
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def read_record(arrays) -> dict | None:
    """The caller's record saved with the checkpoint (None when there is none)."""
    if RECORD not in arrays:
        return None
    return json.loads(arrays[RECORD].tobytes().decode())


def load_into(sim, path, breakage=None, arrays=None) -> None:
    """Overwrite ``sim`` (built from the same scene, same walls) with the state saved at ``path``,
    and ``breakage`` (the DemBreakage built with it) with the saved breakage state.

    ``arrays``: the checkpoint's contents when already read (:func:`read`).
    """
    from breakdem.kernels.neighbors import NeighborSlots

    if arrays is None:
        arrays = read(path)
    saved_breakage = {k[len(BREAKAGE_PREFIX):]: v for k, v in arrays.items() if k.startswith(BREAKAGE_PREFIX)}
    if (breakage is None) != (not saved_breakage):
        raise ValueError(f"checkpoint {path}: " + ("it holds a breakage state but the scene has breakage off"
                                                   if breakage is None else
                                                   "the scene has breakage on but the checkpoint holds no "
                                                   "breakage state"))
    arrays = {k: v for k, v in arrays.items() if not k.startswith(BREAKAGE_PREFIX) and k != RECORD}
    host = json.loads(arrays.pop("host").tobytes().decode())
    sim.dt          # the set-up of the rebuilt scene, then overwritten
    if host["capacity"] != sim.capacity:
        sim._allocate_particle_buffers(int(host["capacity"]), (sim.P, sim.G, sim.L, sim.H))
    while sim.S.max_walls < host["max_walls"]:
        sim._grow_walls()
    if sim.L.list_capacity != host["list_capacity"]:
        old = sim.L
        sim.L = NeighborSlots(int(host["list_capacity"]))
        sim._retired.append(old)
        old.group.destroy()
    for key, value in arrays.items():
        container, name = key.split(".", 1)
        field = getattr(getattr(sim, container), name)
        if tuple(field.shape) + value.shape[len(field.shape):] != value.shape:
            raise ValueError(f"checkpoint {path}: {key} has shape {value.shape}, the simulation "
                             f"{field.shape}: it was made from another scene")
        field.from_numpy(value)
    for name in HOST_SCALARS:
        if name != "capacity":
            setattr(sim, name, host[name])
    for body, saved in zip(sim._bodies, host["bodies"]):
        body.reference = np.array(saved["reference"])
    sim._dirty = False
    if breakage is not None:
        from breakdem.breakage_state import load_state

        load_state(breakage, saved_breakage, source=f"checkpoint {path}")
