"""What the engine hands out and raises: body and wall handles, its errors, the 3-vector check.

A leaf module: the engine's parts (:mod:`.simulation`, :mod:`.state`,
:mod:`.surfaces`) all use these, and it imports none of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class SimulationUnstable(RuntimeError):
    """The run left the range where the integration is valid (see message for what to change)."""


class CapacityError(RuntimeError):
    """A buffer was too small and could not be grown automatically."""


@dataclass(frozen=True)
class Body:
    """Handle of a wall body (returned by ``add_body``)."""
    index: int


@dataclass(frozen=True)
class Wall:
    """Handle of one surface (``add_plane``); ``body`` is the body it moves with."""
    index: int
    body: Body


@dataclass(frozen=True)
class Box:
    """Handle of the six planes of ``add_box`` (all on one body)."""
    walls: tuple
    body: Body


@dataclass(frozen=True)
class CellPlanes:
    """Handle of ``add_cell_planes``: one wall, one body per isolation cell (bodies consecutive)."""
    wall: int
    first_body: int
    cells: int


def as_vec3(value, name):
    """``value`` as a float array of shape (3,); a ValueError naming ``name`` if it is not 3 finite numbers."""
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return a
