"""Progeny families prepared ahead for a grid of t10, in units of the parent diameter.

Building a family (sizes, then placement) costs milliseconds to seconds
(``benchmarks/results_progeny.md``), too much to do for every broken
particle of a large run.  As in the published spherical implementation
(Tavares 2022, Sec. 3.2: "families of spherical progeny have been created
for a variety of values of t10"), a :class:`ProgenyFamilyTable` builds one
family per t10 of a grid once per material, in relative units (sizes and
centre offsets divided by the parent diameter d, masses by the parent
mass), and each broken parent gets a scaled copy.

The table holds the deterministic ("floor") families of
:func:`~breakdem.breakage.progeny.fragment_sizes`: each within one sphere of
B, but finer than B on average, so a batch built from them does not
reproduce Eq. 23 (``benchmarks/analysis_batch_eq23.md``: +0.26 of the
product at 0.84 d for Table 4's granulite).  ``DemBreakage`` therefore uses
the table only with ``rounding = "floor"``; its default draws unbiased sizes
per parent and places them on the fly.

Lookup: the family of the **nearest** grid t10 (ties: the lower one).  Its
t10 differs from the requested one by at most half the grid spacing, plus
the discreteness bound of the family itself (0 ≤ F(d/10) − t10_grid <
largest sphere of the bin above d/10, :mod:`breakdem.breakage.progeny`).

The minimum resolved size is absolute (a scene setting), so x_min = d_min/d
varies from parent to parent.  Because the families are filled coarse to
fine (:func:`~breakdem.breakage.progeny.fragment_sizes`), the family for a
coarser cut-off is exactly the table's family truncated at a bin edge.  The
table therefore stores each family down to its finest relative cut-off
``min_relative_size`` (or the cap), and a parent keeps the bins whose lower
edge is ≥ d_min/d: no fragment is smaller than d_min, and the cut lies at
most one bin (a factor 10^(1/N), 12 % for N = 20) above d_min.  A parent with
d_min/d below the table's cut-off gets the table's cut (coarser; the rest
is fines) and ``cut_raised`` says so.  Truncating keeps the placement valid
(inside the parent, fewer overlaps).

Size-dependent fine end (Eq. 18): for a material with D* the distribution
below D* depends on the absolute parent size.  The table is built with Eq. 17
only, which is exact for the resolved fragments as long as D* lies at or
below the cut diameter (always the case when d_min ≥ D*).  When a parent's cut
falls below D*, :meth:`ProgenyFamilyTable.scaled` builds that parent's
family on the fly with Eq. 18 (``built_on_the_fly``).  The fines are always
distributed with the parent's own B (Eq. 18 included) by
:meth:`breakdem.breakage.fines.FinesAccumulator.add_family_fines`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from breakdem.breakage.placement import (DEFAULT_CANDIDATES, DEFAULT_RELAXATION_ITERATIONS,
                                         allowed_radius, place_fragments, sibling_overlaps)
from breakdem.breakage.progeny import (DEFAULT_BINS_PER_DECADE, CumulativePassing,
                                       fragment_sizes, material_distribution)

EDGE_TOLERANCE = 1e-12   # relative: an edge equal to x_min up to round-off counts as ≥ x_min


@dataclass(frozen=True)
class ProgenyFamily:
    """One family in relative units (diameters and offsets over d, masses over m).

    ``t10`` (fraction) it was built for, ``diameters`` descending,
    ``offsets`` (N, 3) centre offsets from the parent centre, ``bin_index``,
    ``edges`` (1 = x_0 > … > cut), ``carry`` per edge (mass fraction carried
    out of each bin), ``cap_reached``, ``sibling_pairs``/``sibling_overlaps``
    (relative; invariant under scaling and rotation, so stored once).
    """

    t10: float
    diameters: np.ndarray
    offsets: np.ndarray
    bin_index: np.ndarray
    edges: np.ndarray
    carry: np.ndarray
    cap_reached: bool
    sibling_pairs: np.ndarray
    sibling_overlaps: np.ndarray

    @property
    def count(self) -> int:
        return int(self.diameters.size)

    @property
    def cut(self) -> float:
        return float(self.edges[-1])

    def truncated(self, min_relative_size: float, max_fragments: int | None = None) \
            -> "ProgenyFamily":
        """The family for a coarser cut-off: bins whose lower edge is ≥ ``min_relative_size``.

        With ``max_fragments``, further bins are dropped from the fine end
        until at most that many fragments remain (the cap rule of
        :func:`~breakdem.breakage.progeny.fragment_sizes`).
        """
        keep_edges = max(int(np.sum(self.edges >= min_relative_size * (1.0 - EDGE_TOLERANCE))), 1)
        last_bin = keep_edges - 1
        if max_fragments is not None:
            # fragments per bin, coarse to fine: the last bin whose cumulative count fits
            counts = np.cumsum(np.bincount(self.bin_index, minlength=self.edges.size))
            fitting = np.flatnonzero(counts[:last_bin + 1] <= max_fragments)
            last_bin = int(fitting[-1]) if fitting.size else 0
        capped_here = last_bin < keep_edges - 1
        keep = self.bin_index <= last_bin
        kept = int(np.sum(keep))        # fragments are sorted coarse to fine: a prefix
        pair_kept = np.all(self.sibling_pairs < kept, axis=1)
        return ProgenyFamily(self.t10, self.diameters[keep], self.offsets[keep],
                             self.bin_index[keep], self.edges[:last_bin + 1],
                             self.carry[:last_bin + 1],
                             capped_here or (self.cap_reached and last_bin == self.edges.size - 1),
                             self.sibling_pairs[pair_kept], self.sibling_overlaps[pair_kept])


def build_family(cumulative_passing: CumulativePassing, t10: float, min_relative_size: float,
                 max_fragments: int, *, bins_per_decade: int = DEFAULT_BINS_PER_DECADE,
                 rng: np.random.Generator | None = None, jitter: bool = False,
                 candidates: int = DEFAULT_CANDIDATES,
                 relaxation_iterations: int = DEFAULT_RELAXATION_ITERATIONS) -> ProgenyFamily:
    """Sizes (:func:`fragment_sizes` for d = 1, m = 1) and placement of one relative family.

    ``jitter``: sizes jittered inside their bins with ``rng`` (otherwise bin
    geometric means); ``rng`` also seeds the placement.
    """
    generator = np.random.default_rng(0) if rng is None else rng
    sizes = fragment_sizes(1.0, 1.0, cumulative_passing, min_relative_size, max_fragments,
                           bins_per_decade=bins_per_decade, rng=generator if jitter else None)
    offsets = place_fragments(sizes.diameters / 2.0, 0.5, rng=generator, candidates=candidates,
                              relaxation_iterations=relaxation_iterations)
    pairs, overlaps = sibling_overlaps(offsets, sizes.diameters / 2.0)
    return ProgenyFamily(float(t10), sizes.diameters, offsets, sizes.bin_index, sizes.edges,
                         sizes.carry, sizes.cap_reached, pairs, overlaps)


@dataclass(frozen=True)
class ScaledFamily:
    """A family scaled to one broken parent (SI units), ready for the engine.

    ``offsets`` (N, 3) [m] from the parent centre, ``diameters``/``radii``
    [m], ``masses`` [kg] = m·(D/d)³, ``fines_mass`` [kg] = m − Σ masses (exact
    remainder), ``fines_lump_diameters``/``fines_lump_masses`` and
    ``fines_below_cut`` [kg] (see :mod:`breakdem.breakage.progeny`),
    ``sibling_pairs`` (P, 2) and ``sibling_overlaps`` (P,) [m]: initial
    overlaps δ0 the engine must neutralise (:mod:`breakdem.breakage.placement`),
    ``t10_requested``/``t10_family``, ``cut_diameter`` [m], ``cut_raised``
    (the table's cut-off was coarser than d_min/d), ``built_on_the_fly``,
    ``cap_reached`` (the cap, not d_min, set the cut).
    """

    parent_diameter: float
    parent_mass: float
    t10_requested: float
    t10_family: float
    offsets: np.ndarray
    diameters: np.ndarray
    masses: np.ndarray
    fines_mass: float
    fines_lump_diameters: np.ndarray
    fines_lump_masses: np.ndarray
    fines_below_cut: float
    cut_diameter: float
    cut_raised: bool
    built_on_the_fly: bool
    cap_reached: bool
    sibling_pairs: np.ndarray
    sibling_overlaps: np.ndarray

    @property
    def radii(self) -> np.ndarray:
        return self.diameters / 2.0

    @property
    def count(self) -> int:
        return int(self.diameters.size)


def _t10_grid(t10_grid) -> np.ndarray:
    grid = np.asarray(t10_grid, dtype=float).ravel()
    if grid.size < 1 or not np.all(np.isfinite(grid)) or np.any(grid <= 0) or np.any(grid > 1):
        raise ValueError("t10_grid must be fractions in (0, 1] (not %), e.g. np.linspace(0.01, 0.6, 60)")
    if np.any(np.diff(grid) <= 0):
        raise ValueError("t10_grid must increase strictly")
    return grid


class ProgenyFamilyTable:
    """Families on a grid of t10 for one material and finest relative cut-off (module docstring).

    ``distribution(t10)`` → B(x) in relative sizes (Eq. 17; e.g.
    ``lambda t: material_distribution(material, t)``), ``t10_grid``
    fractions, ``min_relative_size`` the finest cut-off x_min the table
    stores, ``max_fragments`` the cap per family, ``seed`` (one
    ``SeedSequence`` child per family: same seed → same table).
    ``distribution_for_parent(t10, d)`` and ``size_dependent_below`` [m]
    (D*): for the Eq. 18 fallback; :meth:`for_material` sets them.
    """

    def __init__(self, distribution: Callable[[float], CumulativePassing], t10_grid,
                 min_relative_size: float, max_fragments: int, *,
                 bins_per_decade: int = DEFAULT_BINS_PER_DECADE, seed: int = 0,
                 jitter: bool = False, candidates: int = DEFAULT_CANDIDATES,
                 relaxation_iterations: int = DEFAULT_RELAXATION_ITERATIONS,
                 distribution_for_parent: Callable[[float, float], CumulativePassing] | None = None,
                 size_dependent_below: float = 0.0):
        self.t10_grid = _t10_grid(t10_grid)
        self.min_relative_size = float(min_relative_size)
        if not 0.0 < self.min_relative_size < 1.0:
            raise ValueError(f"min_relative_size must lie in (0, 1), got {min_relative_size!r}")
        self.max_fragments = max_fragments
        self.options = dict(bins_per_decade=bins_per_decade, jitter=jitter, candidates=candidates,
                            relaxation_iterations=relaxation_iterations)
        self.distribution_for_parent = distribution_for_parent
        self.size_dependent_below = float(size_dependent_below)
        self.seed = seed
        children = np.random.SeedSequence(seed).spawn(self.t10_grid.size)
        self.families = [
            build_family(distribution(float(t)), float(t), self.min_relative_size, max_fragments,
                         rng=np.random.default_rng(child), **self.options)
            for t, child in zip(self.t10_grid, children)]

    @classmethod
    def for_material(cls, material, t10_grid, min_relative_size, max_fragments, **options):
        """Table for a :class:`breakdem.materials.Material` (its Eq. 16 parameters, Eq. 18 fallback)."""
        return cls(lambda t: material_distribution(material, t), t10_grid, min_relative_size,
                   max_fragments,
                   distribution_for_parent=lambda t, d: material_distribution(material, t, d),
                   size_dependent_below=material.D_star or 0.0, **options)

    def nearest_index(self, t10) -> int:
        """Index of the grid t10 nearest to ``t10`` (ties: the lower one)."""
        t = float(t10)
        if not 0.0 <= t <= 1.0:
            raise ValueError(f"t10 must be a fraction in [0, 1] (not %), got {t10!r}")
        return int(np.argmin(np.abs(self.t10_grid - t)))

    def family(self, t10) -> ProgenyFamily:
        """The relative family of the grid t10 nearest to ``t10``."""
        return self.families[self.nearest_index(t10)]

    @property
    def lookup_error_bound(self) -> float:
        """Largest |t10_grid − t10| for t10 within the grid: half the widest spacing."""
        return 0.5 * float(np.max(np.diff(self.t10_grid))) if self.t10_grid.size > 1 else math.inf

    def scaled(self, t10, parent_diameter, parent_mass, min_diameter, *, margin=0.0,
               rotation=None, max_fragments: int | None = None) -> ScaledFamily:
        """The family for one parent: nearest grid t10, cut at d_min, scaled to d and m.

        ``parent_diameter`` d [m], ``parent_mass`` m [kg], ``min_diameter``
        d_min [m], ``margin`` [m]: fragments stay inside R − margin (centres
        pulled radially inward where needed), ``rotation`` an optional 3×3
        rotation matrix applied to the offsets (e.g.
        ``scipy.spatial.transform.Rotation.random(random_state=rng).as_matrix()``),
        ``max_fragments`` a cap below the table's (finest bins become fines).
        """
        d = float(parent_diameter)
        m = float(parent_mass)
        d_min = float(min_diameter)
        for name, value in (("parent_diameter", d), ("parent_mass", m), ("min_diameter", d_min)):
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be > 0 and finite, got {value!r}")
        index = self.nearest_index(t10)
        requested = d_min / d
        relative = max(requested, self.min_relative_size)
        family = self.families[index].truncated(relative, max_fragments)
        on_the_fly = self.size_dependent_below > family.cut * d * (1.0 + EDGE_TOLERANCE)
        if on_the_fly:
            if self.distribution_for_parent is None:
                raise ValueError("the parent's cut lies below the size-dependent part of the "
                                 "distribution (D*) and the table has no distribution_for_parent")
            generator = np.random.default_rng([self.seed, index])
            cap = self.max_fragments if max_fragments is None else min(max_fragments,
                                                                       self.max_fragments)
            family = build_family(self.distribution_for_parent(float(self.t10_grid[index]), d),
                                  float(self.t10_grid[index]), relative, cap,
                                  rng=generator, **self.options)
        diameters = family.diameters * d
        masses = m * family.diameters ** 3
        fines = m - math.fsum(masses)
        offsets = family.offsets * d
        if rotation is not None:
            matrix = np.asarray(rotation, dtype=float)
            if matrix.shape != (3, 3) or not np.allclose(matrix @ matrix.T, np.eye(3), atol=1e-12):
                raise ValueError("rotation must be a 3×3 rotation matrix")
            offsets = offsets @ matrix.T
        pairs, overlaps = family.sibling_pairs, family.sibling_overlaps * d
        if margin:
            allowed = allowed_radius(diameters / 2.0, d / 2.0, margin)
            norm = np.linalg.norm(offsets, axis=1)
            outside = norm > allowed
            if outside.any():     # centres pulled inward: the sibling overlaps change
                offsets[outside] *= (allowed[outside] / norm[outside])[:, None]
                pairs, overlaps = sibling_overlaps(offsets, diameters / 2.0)
        lump = min(m * float(family.carry[-1]), max(fines, 0.0))
        return ScaledFamily(
            parent_diameter=d, parent_mass=m, t10_requested=float(t10),
            t10_family=float(self.t10_grid[index]), offsets=offsets, diameters=diameters,
            masses=masses, fines_mass=fines,
            fines_lump_diameters=np.array([family.cut * d]) if lump > 0 else np.zeros(0),
            fines_lump_masses=np.array([lump]) if lump > 0 else np.zeros(0),
            fines_below_cut=max(fines - lump, 0.0), cut_diameter=family.cut * d,
            cut_raised=requested < self.min_relative_size * (1.0 - EDGE_TOLERANCE),
            built_on_the_fly=on_the_fly, cap_reached=family.cap_reached, sibling_pairs=pairs,
            sibling_overlaps=overlaps)
