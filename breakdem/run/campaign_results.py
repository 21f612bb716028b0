"""A campaign's results: one row per test and the product of each (size class, energy) series.

``tests.csv`` joins each test of the grid (:mod:`breakdem.scene.campaign`)
with the outcome of its particle (``DemBreakage.feed_outcomes``: measured
eEk, fracture energy, broken or not, t10, progeny, fines) and the impact at
which it broke (the count of striker launches up to its breakage; 1 for an
impact test).  ``campaign_products.csv`` has, per (size class, energy), the
fraction of the tested mass passing each sieve: resolved fragments, body
fines (Eqs. 16-18) and surface products (Eq. 19) of that series' cells.
"""

from __future__ import annotations

import bisect
import math

import numpy as np


def test_rows(built, launch_times) -> list[dict]:
    """Per test in cell order: the grid's columns, then its particle's outcome (tables.TEST_COLUMNS)."""
    grid, campaign = built.grid, built.scene.campaign
    outcomes = {row["particle_id"]: row for row in built.breakage.feed_outcomes()}
    rows = []
    for c, pid in enumerate(built.feed_ids):
        outcome = outcomes[int(pid)]
        impact = ""
        if outcome["outcome"] == "body_breakage":
            impact = 1 if campaign.test == "impact" else bisect.bisect_right(launch_times, outcome["time_s"])
        rows.append(dict(outcome, test=c, size_class=int(grid.size_class[c]),
                         sieve_upper_mm=grid.sieves[c, 0] * 1e3, sieve_lower_mm=grid.sieves[c, 1] * 1e3,
                         specific_energy_J_kg=float(grid.specific_energy[c]), replicate=int(grid.replicate[c]),
                         broken_at_impact=impact))
    return rows


def passing_of(masses) -> np.ndarray:
    """Fraction passing each sieve from masses per class (pan last), rows of ``masses``."""
    masses = np.atleast_2d(masses)
    return np.cumsum(masses[:, ::-1], axis=1)[:, ::-1] / masses.sum(axis=1, keepdims=True)


def product_rows(built, tests) -> tuple[np.ndarray, list[dict], np.ndarray]:
    """(sieves [m], rows, per-test passing (C, sieves)): per (size class, energy) series, its tests'
    product passing each sieve (the mass of all its tests together); per test, its own product."""
    grid = built.grid
    breakage = built.breakage
    masses = breakage.product_masses_by_cell(len(grid))
    feed_mass = built.feed_mass
    rows = []
    for size_class in np.unique(grid.size_class):
        for energy_index in np.unique(grid.energy_index):
            cells = np.flatnonzero((grid.size_class == size_class) & (grid.energy_index == energy_index))
            rows.append(dict(size_class=int(size_class), sieve_upper_mm=grid.sieves[cells[0], 0] * 1e3,
                             sieve_lower_mm=grid.sieves[cells[0], 1] * 1e3,
                             specific_energy_J_kg=float(grid.specific_energy[cells[0]]), tests=len(cells),
                             broken=sum(tests[c]["outcome"] == "body_breakage" for c in cells),
                             feed_mass_kg=math.fsum(feed_mass[cells]),
                             passing=list(passing_of(masses[cells].sum(axis=0))[0])))
    return breakage.fines.sieves, rows, passing_of(masses)
