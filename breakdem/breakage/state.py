"""Save and restore the state of a :class:`breakdem.breakage.coupling.DemBreakage` (for checkpoints).

What changes during a run with breakage, besides the engine's own fields:

- the per-id event state ``B`` (a :class:`breakdem.kernels.breakage.BreakageState`:
  open events, peak forces, loading work at the last check, event counts,
  surface mass lost per id, the broken list and its counters), every field at
  its allocated id capacity (the pending Eq. 15 losses are per particle, in
  the engine's state: ``P.pending_surface_loss``);
- host values: the event log (``BreakageEvent`` records), the unresolved
  fines per size class (``FinesAccumulator.masses`` on its sieve series, in
  all and per isolation cell),
  ``fines_body_mass`` [kg], ``initial_mass`` [kg].

What the scene defines (settings, per-material parameters ``M``, progeny
family tables, the seed) is rebuilt from the scene by
:func:`breakdem.breakage.coupling.from_scene` and is not saved; the sieve
series is saved only to check that the rebuilt object uses the same one.

:func:`save_state` returns plain numpy arrays (floats kept as float64, the
event log as JSON text whose floats are written by ``repr``, which
round-trips exactly), so a restored object continues bit-identically on
the CPU.  :func:`load_state` writes them back into a DemBreakage built from
the same scene.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from breakdem.breakage.events import BreakageEvent
from breakdem.breakage.fines import FinesAccumulator
from breakdem.kernels.breakage import BreakageState
from breakdem.kernels.field_group import acquire, array_shape, read, release, write

FORMAT = 2  # 2: pending_surface_loss moved from the breakage state (per id) to the particles (per slot)
HOST_VALUES = ("fines_body_mass", "initial_mass")
_TUPLE_FIELDS = ("progeny_ids", "velocity", "angular_velocity")


def _encode(value) -> np.ndarray:
    return np.frombuffer(json.dumps(value).encode(), dtype=np.uint8)


def _decode(array) -> object:
    return json.loads(np.asarray(array, dtype=np.uint8).tobytes().decode())


def save_state(breakage) -> dict[str, np.ndarray]:
    """The state of ``breakage`` as ``{name: array}`` (names without a prefix; see the module)."""
    host = {"format": FORMAT, "id_capacity": None if breakage.B is None else int(breakage.B.id_capacity)}
    for name in HOST_VALUES:
        value = getattr(breakage, name)
        host[name] = float(value) if isinstance(value, (float, np.floating)) else int(value)
    host["event_log"] = [{k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(e).items()}
                         for e in breakage.event_log]
    cells = sorted(breakage.fines_by_cell)
    arrays = {"host": _encode(host),
              "fines.sieves": np.array(breakage.fines.sieves, dtype=np.float64),
              "fines.masses": np.array(breakage.fines.masses, dtype=np.float64),
              "fines.cells": np.array(cells, dtype=np.int64),
              "fines.cell_masses": np.array([breakage.fines_by_cell[c].masses for c in cells],
                                            dtype=np.float64).reshape(len(cells), len(breakage.fines.masses))}
    if breakage.B is not None:
        arrays.update((f"B.{name}", a) for name, a in read(breakage.B, *breakage.B.group.names).items())
    return arrays


def load_state(breakage, arrays, source="checkpoint") -> None:
    """Overwrite ``breakage`` (built from the same scene) with :func:`save_state`'s ``arrays``.

    ``source`` names the file in error messages.  Raises ``ValueError`` when
    the saved state cannot belong to this object (format, sieve series or a
    field's shape differ).
    """

    host = _decode(arrays["host"])
    if host.get("format") != FORMAT:
        raise ValueError(f"{source}: breakage state format {host.get('format')!r}, expected {FORMAT}")
    sieves = np.asarray(arrays["fines.sieves"])
    if sieves.shape != breakage.fines.sieves.shape or np.any(sieves != breakage.fines.sieves):
        raise ValueError(f"{source}: breakage fines sieve series differs from the scene's "
                         "(the checkpoint was made from another scene)")
    breakage.fines.masses = np.array(arrays["fines.masses"], dtype=np.float64)
    breakage.fines_by_cell = {}
    for cell, masses in zip(np.asarray(arrays.get("fines.cells", ())).tolist(),
                            np.asarray(arrays.get("fines.cell_masses", np.zeros((0, 0))))):
        breakage.fines_by_cell[int(cell)] = FinesAccumulator(breakage.fines.sieves)
        breakage.fines_by_cell[int(cell)].masses = np.array(masses, dtype=np.float64)
    for name in HOST_VALUES:
        setattr(breakage, name, host[name])
    breakage.event_log = [BreakageEvent(**{k: (tuple(v) if k in _TUPLE_FIELDS else v) for k, v in e.items()})
                          for e in host["event_log"]]
    if host["id_capacity"] is None:
        if breakage.B is not None:        # saved before the first check: no per-id state yet
            release(breakage.B)
            breakage._held.remove(breakage.B)
            breakage.B = None
        return
    capacity = int(host["id_capacity"])
    if breakage.B is None or breakage.B.id_capacity != capacity:
        new = acquire(BreakageState, capacity)
        if breakage.B is not None:
            release(breakage.B)
            breakage._held.remove(breakage.B)
        breakage._held.append(new)
        breakage.B = new
    values = {}
    for name in breakage.B.group.names:
        key = f"B.{name}"
        if key not in arrays:
            raise ValueError(f"{source}: breakage state lacks {key}")
        field = getattr(breakage.B, name)
        value = np.asarray(arrays[key])
        if array_shape(field) != value.shape:
            raise ValueError(f"{source}: {key} has shape {value.shape}, the breakage state "
                             f"{array_shape(field)}")
        values[name] = value
    write(breakage.B, values)
