"""Sieve series and size classes.

Sizes in m.  A size class is the material between two consecutive sieves;
its representative size is the geometric mean of the two (Tavares 2022,
Sec. 2.3 and 3.1).
"""

from __future__ import annotations

import math

import numpy as np

from breakdem.model._checks import positive

ROOT2 = math.sqrt(2.0)          # √2 series
FOURTH_ROOT2 = 2.0 ** 0.25      # ⁴√2 series


def representative_size(upper, lower):
    """Representative size of a size class, the geometric mean √(upper · lower) [m]."""
    up = positive(upper, "upper")
    low = positive(lower, "lower")
    if (low > up).any():
        raise ValueError("lower sieve must not exceed upper sieve")
    return np.sqrt(up * low)


def geometric_series(top, bottom, ratio):
    """Sieve apertures ``top, top/ratio, top/ratio², …`` down to the last one ≥ ``bottom`` [m].

    The bottom is included when it lies within 1e-9 (relative) of a term.
    """
    top_size = float(top)
    bottom_size = float(bottom)
    r = float(ratio)
    if not (top_size > 0 and bottom_size > 0 and math.isfinite(top_size)):
        raise ValueError(f"top and bottom sizes must be positive, got {top!r}, {bottom!r}")
    if bottom_size > top_size:
        raise ValueError(f"bottom size {bottom!r} exceeds top size {top!r}")
    if not r > 1.0:
        raise ValueError(f"ratio of a sieve series must be > 1, got {ratio!r}")
    count = math.floor(math.log(top_size / bottom_size) / math.log(r) + 1e-9) + 1
    return top_size / r ** np.arange(count)


def root2_series(top, bottom):
    """The √2 sieve series from ``top`` down to ``bottom`` [m]."""
    return geometric_series(top, bottom, ROOT2)


def fourth_root2_series(top, bottom):
    """The ⁴√2 sieve series from ``top`` down to ``bottom`` [m]."""
    return geometric_series(top, bottom, FOURTH_ROOT2)


class SizeClasses:
    """Size classes between the sieves of a series, plus the pan.

    ``sieves``: apertures s_0 > s_1 > … > s_m [m].  Class i (0 ≤ i < m) holds
    the material passing s_i and retained on s_{i+1}; class m, the pan (a
    sink), holds what passes s_m.  So there are ``len(sieves)`` classes and
    a weight vector has one entry per sieve.
    """

    def __init__(self, sieves):
        s = positive(sieves, "sieves").ravel()
        if s.size < 1:
            raise ValueError("sieves: need at least one sieve")
        if np.any(np.diff(s) >= 0):
            raise ValueError(f"sieves must decrease strictly (coarsest first), got {list(s)}")
        self.sieves = s

    def __len__(self) -> int:
        return self.sieves.size

    @property
    def representative_sizes(self) -> np.ndarray:
        """Geometric mean size of each class between sieves (m of them; the pan has none) [m]."""
        return np.sqrt(self.sieves[:-1] * self.sieves[1:])

    def class_of(self, size):
        """Index of the class holding particles of ``size`` [m]: s_{i+1} < size ≤ s_i; the pan below s_m."""
        d = positive(size, "size")
        if (d > self.sieves[0]).any():
            raise ValueError(f"size above the top sieve ({self.sieves[0]!r} m)")
        ascending = self.sieves[::-1]
        passed = len(self) - np.searchsorted(ascending, d, side="left")   # sieves with s ≥ size
        return passed - 1
