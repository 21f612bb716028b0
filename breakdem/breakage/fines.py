"""Unresolved fines: mass below the DEM's resolution, kept with its size distribution.

Fragments below the smallest simulated size are "unresolved fines: kept as
mass (with their size distribution), added to the product size
distribution, never lost" (docs/model.md, "In the DEM"; Tavares
2022, Sec. 5.2: the EDEM implementation adds them to the resolved spheres'
size distribution when the simulation ends).  A :class:`FinesAccumulator`
holds mass per size class of a sieve series
(:class:`breakdem.model.sieves.SizeClasses`: class i passes sieve s_i and is
retained on s_{i+1}, the last class is the pan) and takes

- the fines of broken parents (:meth:`family_fines`, :meth:`add_family_fines`): the carry lump at
  the cut size, and the rest distributed as the progeny distribution B
  below the cut (Tavares 2022, Eqs. 16-18);
- surface-breakage products (:meth:`add_surface_products`), distributed by
  Eq. 19, A(d) = (d/dA)^λ below dA;
- any mass at a size, or with a cumulative distribution.

Every addition keeps the mass exact: the last class of a distributed mass
(the pan) receives the exact remainder, so ``total_mass`` is the sum of what
was added, to round-off of the sum itself.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from breakdem.model.sieves import SizeClasses
from breakdem.model.surface_breakage import surface_products_cdf

# Mass of a distribution allowed above the top sieve, as a fraction (round-off of the
# distribution at its top size); more is an error: the series does not reach that size.
ABOVE_TOP_TOLERANCE = 1e-9


class FinesAccumulator:
    """Mass [kg] per size class of the sieve series ``sieves`` [m] (coarsest first, then the pan)."""

    def __init__(self, sieves):
        self.classes = SizeClasses(sieves)
        self.masses = np.zeros(len(self.classes))

    @property
    def sieves(self) -> np.ndarray:
        return self.classes.sieves

    @property
    def total_mass(self) -> float:
        return math.fsum(self.masses)

    def _check_mass(self, mass, name="mass") -> np.ndarray:
        m = np.asarray(mass, dtype=float)
        if not np.all(np.isfinite(m)) or np.any(m < 0.0):
            raise ValueError(f"{name} must be ≥ 0 and finite [kg], got {mass!r}")
        return m

    def add_at_size(self, mass, diameter) -> None:
        """Add ``mass`` [kg] of particles of ``diameter`` [m] (arrays broadcast together)."""
        m, d = np.broadcast_arrays(self._check_mass(mass), np.asarray(diameter, dtype=float))
        if m.size == 0:
            return
        if np.any(d > self.sieves[0]):
            raise ValueError(f"diameter {d.max()!r} m is above the top sieve "
                             f"({self.sieves[0]!r} m) of the fines series: extend the series")
        np.add.at(self.masses, self.classes.class_of(np.maximum(d.ravel(), 1e-300)), m.ravel())

    def add_distribution(self, mass, passing: Callable[[np.ndarray], np.ndarray]) -> None:
        """Add ``mass`` [kg] distributed by ``passing(D)``: the fraction of it finer than D [m].

        Class i receives mass·[P(s_i) − P(s_{i+1})]; the pan the exact
        remainder.  P(s_0) must be 1 (within 1e-9): the series must reach
        the top of the distribution.
        """
        m = float(self._check_mass(mass))
        if m == 0.0:
            return
        p = np.asarray(passing(self.sieves), dtype=float)
        if p.shape != self.sieves.shape or not np.all(np.isfinite(p)):
            raise ValueError("passing(D) must return one finite fraction per sieve")
        if 1.0 - p[0] > ABOVE_TOP_TOLERANCE:
            raise ValueError(f"{1.0 - p[0]:.3g} of the mass is coarser than the top sieve "
                             f"({self.sieves[0]!r} m): extend the fines series")
        shares = m * np.maximum(-np.diff(np.minimum(p, 1.0)), 0.0)
        self.masses[:-1] += shares
        self.masses[-1] += max(m - math.fsum(shares), 0.0)

    def add_family_fines(self, family, cumulative_passing) -> None:
        """Add the fines of one broken parent (:meth:`family_fines`; ``cumulative_passing`` B(x) of
        that parent alone)."""
        self.masses += self.family_fines(
            [family], lambda x: np.asarray(cumulative_passing(x[0]), dtype=float)[None])[0]

    def family_fines(self, families, cumulative_passing) -> np.ndarray:
        """The fines of broken parents per size class [kg], one row per family (nothing is added).

        ``families``: :class:`breakdem.breakage.progeny.FragmentSizes` or
        scaled table families (anything with ``parent_diameter``,
        ``cut_diameter``, ``fines_lump_diameters``, ``fines_lump_masses``,
        ``fines_below_cut``); ``cumulative_passing(x)`` B of every parent at
        once, x relative sizes D/d of shape (families, sizes), row p those of
        family p (include Eq. 18 where the material has D*, e.g.
        :func:`breakdem.breakage.progeny.material_distributions` with the t10
        each family was built for, ``ScaledFamily.t10_family`` for a table
        family).  A family's lumps go to the classes of their sizes; the part
        below its cut is distributed as B(D/d)/B(x_cut) below the cut, its
        pan taking the exact remainder.
        """
        rows = np.zeros((len(families), len(self.classes)))
        if not families:
            return rows
        for row, family in zip(rows, families):
            lump_masses = self._check_mass(family.fines_lump_masses, "fines_lump_masses")
            lump_sizes = np.asarray(family.fines_lump_diameters, dtype=float)
            if lump_masses.size:
                if np.any(lump_sizes > self.sieves[0]):
                    raise ValueError(f"diameter {lump_sizes.max()!r} m is above the top sieve "
                                     f"({self.sieves[0]!r} m) of the fines series: extend the series")
                np.add.at(row, self.classes.class_of(np.maximum(lump_sizes, 1e-300)), lump_masses)
        below = self._check_mass([float(f.fines_below_cut) for f in families], "fines_below_cut")
        d = np.array([float(f.parent_diameter) for f in families])
        cut = np.array([float(f.cut_diameter) for f in families])
        relative = np.concatenate([(cut / d)[:, None], self.sieves[None, :] / d[:, None]], axis=1)
        values = np.asarray(cumulative_passing(relative), dtype=float)
        if values.shape != relative.shape or not np.all(np.isfinite(values)):
            raise ValueError("cumulative_passing(x) must return one finite fraction per x")
        at_cut = values[:, 0]
        for p in np.flatnonzero(below > 0.0):
            if not at_cut[p] > 0.0:     # round-off mass with no distribution below the cut
                rows[p, self.classes.class_of(np.array([cut[p]]))[0]] += below[p]
                continue
            passing = np.minimum(values[p, 1:] / at_cut[p], 1.0)
            if 1.0 - passing[0] > ABOVE_TOP_TOLERANCE:
                raise ValueError(f"{1.0 - passing[0]:.3g} of the mass is coarser than the top sieve "
                                 f"({self.sieves[0]!r} m): extend the fines series")
            shares = below[p] * np.maximum(-np.diff(passing), 0.0)
            rows[p, :-1] += shares
            rows[p, -1] += max(below[p] - math.fsum(shares), 0.0)
        return rows

    def add_surface_products(self, mass, dA, lambda_) -> None:
        """Add ``mass`` [kg] of surface-breakage products (Tavares 2022, Eq. 19; dA [m])."""
        self.add_distribution(mass, lambda D: surface_products_cdf(D, dA, lambda_))

    def merge(self, other: "FinesAccumulator") -> None:
        """Add the classes of another accumulator on the same sieve series."""
        if other.sieves.shape != self.sieves.shape or np.any(other.sieves != self.sieves):
            raise ValueError("fines accumulators must share the sieve series to merge")
        self.masses += other.masses

    def product_size_distribution(self, resolved_diameters=(), resolved_masses=()):
        """Cumulative mass fraction finer than each sieve: resolved particles + these fines.

        ``resolved_diameters`` [m] and ``resolved_masses`` [kg] of the
        particles still in the DEM.  Returns ``(sieves, passing)``; a
        particle of size D passes a sieve a when D ≤ a.
        """
        product = FinesAccumulator(self.sieves)
        product.masses = self.masses.copy()
        product.add_at_size(resolved_masses, resolved_diameters)
        total = product.total_mass
        if total == 0.0:
            raise ValueError("no mass to build a size distribution from")
        passing = np.cumsum(product.masses[::-1])[::-1] / total
        return self.sieves.copy(), passing
