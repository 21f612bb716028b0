"""CSV tables appended row by row, safe against interruption.

Each append writes whole lines in one ``write`` call, then flushes and
fsyncs, so after a crash the file holds every row appended before it; a
line cut off by a kill mid-write has no final newline and is removed when
the table is reopened (:meth:`CsvTable.open`).  A resumed run also drops
rows later than the checkpoint it restarts from.

Tables of a run (column names carry units):

- ``striker.csv``: time_s, position_z_m, velocity_z_m_s, force_z_N
- ``energy.csv``: time_s and one column per energy term [J] (``Simulation.energy``; with
  breakage also ``released_at_replacement_J``, the elastic energy of the replaced parents'
  contacts so far, not part of ``total_J``)
- ``size_distribution.csv``: time_s, then the cumulative mass fraction
  passing each sieve (``passing_<size>_mm``)
- ``mass.csv``: time_s, resolved_mass_kg (live particles), body_fines_mass_kg
  (unresolved progeny of body breakage), surface_fines_mass_kg (Eq. 15),
  total_mass_kg: the mass balance, constant to round-off
- ``breakage_events.csv``: the breakage event log (columns in EVENT_COLUMNS)
- ``feed_outcomes.csv``: one row per feed particle, broken or not (OUTCOME_COLUMNS), rewritten whole
- a campaign's ``tests.csv``: one row per test (TEST_COLUMNS: the test's size class and nominal
  energy, then its particle's outcome), and ``campaign_products.csv``: the product of each
  (size class, energy) series, fraction passing each sieve (PRODUCT_COLUMNS, then the sieves),
  and ``test_products.csv``: each test's own product (test, then the sieves); all rewritten whole
"""

from __future__ import annotations

import csv
import io
import os
import pathlib

import numpy as np

from breakdem.output.atomic import write_text_atomic

EVENT_COLUMNS = ("time_s", "particle_id", "parent_id", "generation", "diameter_m",
                 "specific_energy_J_kg", "fracture_energy_J_kg", "outcome", "t10",
                 "progeny_count", "fines_mass_kg")
OUTCOME_COLUMNS = ("particle_id", "outcome", "stressing_events", "last_specific_energy_J_kg",
                   "fracture_energy_J_kg", "damage", "sampled_fracture_energy_J_kg", "diameter_m", "time_s",
                   "t10", "progeny_count", "fines_mass_kg", "surface_mass_lost_kg")
TEST_COLUMNS = ("test", "size_class", "sieve_upper_mm", "sieve_lower_mm", "specific_energy_J_kg", "replicate",
                "broken_at_impact") + OUTCOME_COLUMNS
PRODUCT_COLUMNS = ("size_class", "sieve_upper_mm", "sieve_lower_mm", "specific_energy_J_kg", "tests", "broken",
                   "feed_mass_kg")
MASS_COLUMNS = ("time_s", "resolved_mass_kg", "body_fines_mass_kg", "surface_fines_mass_kg", "total_mass_kg")
STRIKER_COLUMNS = ("time_s", "position_z_m", "velocity_z_m_s", "force_z_N")


class CsvTable:
    """A CSV file with a fixed header, appended in whole lines (each append fsynced unless
    ``durable`` is False: :mod:`breakdem.output.atomic`)."""

    def __init__(self, path, columns, durable=True):
        self.path = pathlib.Path(path)
        self.columns = tuple(columns)
        self.durable = durable

    @classmethod
    def open(cls, path, columns, resume_time: float | None = None, durable=True) -> "CsvTable":
        """Create the table, or reopen it: drop a cut-off last line and, when resuming, later rows."""
        table = cls(path, columns, durable)
        if not table.path.is_file() or resume_time is None:
            table.path.parent.mkdir(parents=True, exist_ok=True)
            table._write_all([])
            return table
        text = table.path.read_text(encoding="utf-8")
        if not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]   # a line cut by an interruption
        rows = list(csv.reader(io.StringIO(text)))
        header, body = (rows[0], rows[1:]) if rows else (list(columns), [])
        if tuple(header) != table.columns:
            raise ValueError(f"{table.path}: columns {header} differ from {list(columns)}")
        kept = [r for r in body if float(r[0]) <= resume_time]
        table._write_all(kept)
        return table

    def _write_all(self, rows) -> None:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        writer.writerows(rows)
        write_text_atomic(self.path, buffer.getvalue(), self.durable)

    def append(self, rows) -> None:
        """Append rows (sequences in column order, or dicts by column name)."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        for row in rows:
            if isinstance(row, dict):
                missing = set(self.columns) - set(row)
                if missing:
                    raise KeyError(f"{self.path.name}: row lacks {sorted(missing)}")
                row = [row[c] for c in self.columns]
            if len(row) != len(self.columns):
                raise ValueError(f"{self.path.name}: row has {len(row)} values, "
                                 f"expected {len(self.columns)}")
            writer.writerow([_cell(v) for v in row])
        text = buffer.getvalue()
        if not text:
            return
        with open(self.path, "a", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            if self.durable:
                os.fsync(handle.fileno())


def write_whole(path, columns, rows, durable=True) -> None:
    """Write a whole table atomically (a table rewritten at every checkpoint rather than appended):
    ``rows`` dicts by column name."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows([_cell(row[c]) for c in columns] for row in rows)
    write_text_atomic(path, buffer.getvalue(), durable)


def read_header(path) -> tuple[str, ...]:
    """The column names of a table file (empty when the file has no complete first line)."""
    with open(path, encoding="utf-8", newline="") as handle:
        line = handle.readline()
    if not line.endswith("\n"):
        return ()
    return tuple(next(csv.reader([line])))


def sieve_columns(sieves_m) -> tuple[str, ...]:
    """Column names of the size-distribution table for sieves given in m."""
    return ("time_s",) + tuple(f"passing_{s * 1e3:.10g}_mm" for s in sieves_m)   # (10 digits: the sieves back)


def passing_fractions(diameters_m, masses_kg, sieves_m, fines=None) -> list[float]:
    """Cumulative mass fraction passing each sieve.

    A sphere passes a sieve when its diameter is smaller than the aperture.
    ``fines`` is an optional (diameters, masses) pair of unresolved fine
    fragments (kept as mass, never lost), counted with the particles.
    """
    import numpy as np

    d = np.asarray(diameters_m, float)
    m = np.asarray(masses_kg, float)
    if fines is not None:
        d = np.concatenate([d, np.asarray(fines[0], float)])
        m = np.concatenate([m, np.asarray(fines[1], float)])
    total = m.sum()
    if total <= 0.0:
        return [float("nan")] * len(sieves_m)
    return [float(m[d < s].sum() / total) for s in sieves_m]


def _cell(value):
    """A CSV cell: floats (numpy ones included) as the shortest repr that round-trips."""
    if isinstance(value, (float, np.floating)):
        return repr(float(value))  # numpy 2 reprs np.float64 as 'np.float64(…)'
    if isinstance(value, np.integer):
        return int(value)
    return value
