"""Argument checks shared by the model functions: clear errors naming the argument."""

from __future__ import annotations

import numpy as np


def as_array(value, name: str) -> np.ndarray:
    """``value`` as a float array, or a ValueError naming ``name``."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or an array of numbers, got {value!r}") from None
    if np.isnan(array).any():
        raise ValueError(f"{name} must not contain NaN")
    return array


def positive(value, name: str, *, allow_inf: bool = False) -> np.ndarray:
    """``value`` (> 0) as a float array."""
    array = as_array(value, name)
    if (array <= 0).any() or (not allow_inf and np.isinf(array).any()):
        raise ValueError(f"{name} must be > 0{'' if allow_inf else ' and finite'}, got {value!r}")
    return array


def non_negative(value, name: str, *, allow_inf: bool = False) -> np.ndarray:
    """``value`` (≥ 0) as a float array."""
    array = as_array(value, name)
    if (array < 0).any() or (not allow_inf and np.isinf(array).any()):
        raise ValueError(f"{name} must be ≥ 0{'' if allow_inf else ' and finite'}, got {value!r}")
    return array


def fraction(value, name: str) -> np.ndarray:
    """``value`` in [0, 1] as a float array."""
    array = as_array(value, name)
    if ((array < 0) | (array > 1)).any():
        raise ValueError(f"{name} must lie in [0, 1] (a fraction, not %), got {value!r}")
    return array
