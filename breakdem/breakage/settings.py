"""The breakage settings of a scene (SI), checked before a simulation uses them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breakdem.breakage.progeny import DEFAULT_BINS_PER_DECADE
from breakdem.model.fracture_energy import STEEL_POISSON_RATIO, STEEL_YOUNG_MODULUS

REPLACE_AT = {"fracture": 0, "end_of_loading": 1}
FAMILY_SOURCES = ("table", "on_the_fly")
ROUNDINGS = ("unbiased", "floor")


@dataclass
class BreakageSettings:
    """Scene settings of breakage (SI).

    ``min_resolved_diameter`` [m], ``max_progeny_per_parent``, ``max_particles``
    (None: no cap), ``min_event_energy`` [J/kg], ``end_fraction`` of the peak
    ΣF_n that ends an event, ``replace_at`` ("fracture" | "end_of_loading"),
    ``interval`` (unused: every step is a check), ``rounding`` of the progeny
    sizes ("unbiased", default: drawn per parent so that the batch mean is B of
    Eqs. 16-18, see :func:`breakdem.breakage.progeny.unbiased_fragment_sizes`;
    "floor": the deterministic whole-sphere families, finer than B on average),
    ``families`` ("table" | "on_the_fly": where "floor" families come from),
    ``t10_grid`` of the table (fractions; default 40 values from 0.5 % to A),
    ``bins_per_decade`` of the progeny series, ``sieves`` [m] of the fines and
    product distribution (default √2 series from the largest particle down
    to d_min/64), ``test_surface`` (Young's modulus [Pa], Poisson ratio) of
    the device the Eq. 10 parameters were measured with.
    """

    min_resolved_diameter: float
    max_progeny_per_parent: int = 20
    max_particles: int | None = None
    min_event_energy: float = 0.0
    end_fraction: float = 0.1
    replace_at: str = "fracture"
    interval: int = 1
    rounding: str = "unbiased"
    families: str = "table"
    t10_grid: np.ndarray | None = None
    bins_per_decade: int = DEFAULT_BINS_PER_DECADE
    sieves: np.ndarray | None = None
    test_surface: tuple = (STEEL_YOUNG_MODULUS, STEEL_POISSON_RATIO)

    def check(self):
        problems = []
        if not (self.min_resolved_diameter > 0.0 and math.isfinite(self.min_resolved_diameter)):
            problems.append(f"min_resolved_diameter must be > 0 m, got {self.min_resolved_diameter!r}")
        if not (isinstance(self.max_progeny_per_parent, (int, np.integer)) and self.max_progeny_per_parent >= 1):
            problems.append(f"max_progeny_per_parent must be an integer >= 1, got {self.max_progeny_per_parent!r}")
        if self.max_particles is not None and not (self.max_particles >= 1):
            problems.append(f"max_particles must be >= 1 or None, got {self.max_particles!r}")
        if not (self.min_event_energy >= 0.0):
            problems.append(f"min_event_energy must be >= 0 J/kg, got {self.min_event_energy!r}")
        if not (0.0 <= self.end_fraction < 1.0):
            problems.append(f"end_fraction must lie in [0, 1), got {self.end_fraction!r}")
        if self.replace_at not in REPLACE_AT:
            problems.append(f"replace_at must be one of {sorted(REPLACE_AT)}, got {self.replace_at!r}")
        if not (isinstance(self.interval, (int, np.integer)) and self.interval >= 1):
            problems.append(f"interval must be an integer >= 1 (steps), got {self.interval!r}")
        if self.rounding not in ROUNDINGS:
            problems.append(f"rounding must be one of {ROUNDINGS}, got {self.rounding!r}")
        if self.families not in FAMILY_SOURCES:
            problems.append(f"families must be one of {FAMILY_SOURCES}, got {self.families!r}")
        if problems:
            raise ValueError("breakage settings: " + "; ".join(problems))
