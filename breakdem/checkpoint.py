"""Checkpoints of a Simulation: every engine field and the host-side step state, to numpy.

A checkpoint holds the complete state the kernels work on (particles with
their half-step velocities, neighbour grid and Verlet list with the
tangential contact history, wall bodies and wall-contact history, contact
tables, run control), so a simulation restored from it continues exactly
as the original would have (same kernels on the same numbers: bit-identical
on the CPU).  What the scene defines (materials, pairs, walls) is rebuilt
from the scene first, in the same order, then overwritten by the saved
fields.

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


def save(path, sim) -> None:
    """Write the simulation state to ``path`` (.npz) atomically."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **state_arrays(sim))
    write_bytes_atomic(path, buffer.getvalue())


def load_into(sim, path) -> None:
    """Overwrite ``sim`` (built from the same scene, same walls) with the state saved at ``path``."""
    from breakdem.kernels.neighbors import NeighborSlots

    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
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
