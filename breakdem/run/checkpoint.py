"""Checkpoints of a run: the engine state, the breakage state and the caller's record, in one file.

A checkpoint holds everything a run needs to continue exactly as the
original would have (same kernels on the same numbers: bit-identical on the
CPU):

- the engine: :meth:`breakdem.engine.simulation.Simulation.save_state` (particles
  with their half-step velocities, neighbour list with the tangential and
  sibling-ratchet history, bodies, wall-contact history, pending sibling
  records, run control and host scalars; keys ``<container>.<field>``,
  ``host``, ...), restored by ``Simulation.load_state`` on a Simulation
  rebuilt from the same scene (materials, pairs, walls in the same order);
- ``breakage/<name>``: the :class:`breakdem.breakage.coupling.DemBreakage`
  state when the run has breakage (:mod:`breakdem.breakage.state`);
- ``record``: the caller's own record as JSON (the runner's loop state), so
  that engine, breakage and loop state always come from the same moment.

The file is written atomically (write then rename): complete or absent.
"""

from __future__ import annotations

import io
import json

import numpy as np

from breakdem.output.atomic import write_bytes_atomic

BREAKAGE_PREFIX = "breakage/"
RECORD = "record"


def state_arrays(sim, breakage=None, record: dict | None = None) -> dict[str, np.ndarray]:
    """The checkpoint's contents: engine state, breakage state (prefixed), record."""
    arrays = dict(sim.save_state())
    if breakage is not None:
        arrays.update({BREAKAGE_PREFIX + k: v for k, v in breakage.save_state().items()})
    if record is not None:
        arrays[RECORD] = np.frombuffer(json.dumps(record).encode(), dtype=np.uint8)
    return arrays


def save(path, sim, breakage=None, record: dict | None = None) -> None:
    """Write the state of ``sim`` (and of ``breakage``, a DemBreakage, and ``record``, a
    JSON-able dict) to ``path`` (.npz) atomically: one file, complete or absent."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **state_arrays(sim, breakage, record))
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
    Raises ``ValueError`` naming the checkpoint and the field when the state
    does not fit (another scene; breakage on in one and off in the other).
    """
    if arrays is None:
        arrays = read(path)
    source = f"checkpoint {path}"
    saved_breakage = {k[len(BREAKAGE_PREFIX):]: v for k, v in arrays.items() if k.startswith(BREAKAGE_PREFIX)}
    if (breakage is None) != (not saved_breakage):
        raise ValueError(f"{source}: " + ("it holds a breakage state but the scene has breakage off"
                                          if breakage is None else
                                          "the scene has breakage on but the checkpoint holds no breakage state"))
    engine = {k: v for k, v in arrays.items() if not k.startswith(BREAKAGE_PREFIX) and k != RECORD}
    sim.load_state(engine, source=source)
    if breakage is not None:
        breakage.load_state(saved_breakage, source=source)
