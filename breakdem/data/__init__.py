"""Package data: the paper's tables as CSV files, each row with its source.

Files (all transcribed from Tavares 2022, KONA Powder and Particle Journal 39,
62-83; the ``source`` column of every row names the table):

- ``tavares2022_table1_size_effect.csv``: Table 1, Eq. 10 parameters (E∞ in
  J/kg, d0 in mm, φ) and specific gravity of 24 materials.  An empty cell is
  the paper's "Na: not available".
- ``tavares2022_table2_incomplete_beta.csv``: Table 2, the default αn, βn of
  Eq. 16 (40 materials, iron ores excluded).
- ``tavares2022_table3_non_normalizable.csv``: Table 3, D* (mm) and η of
  Eq. 18 for 5 materials.
- ``tavares2022_table4_t10.csv``: Table 4, A (%), b' and the printed A·b'
  (%) of Eq. 20 for 26 materials.
- ``tavares2022_fig17_pedra_sul_granulite.toml``: the Fig. 17 case.

And one computed table: ``hertz_damping_for_restitution.csv``, the damping
ratio β that gives restitution e with the damped Hertz law (unclipped and
clipped; :mod:`breakdem.contact.restitution`, written by
``scripts/tabulate_damping.py``).

The ``name`` column is breakdem's material name; rows of different tables
with the same name describe the same material (see :mod:`breakdem.materials`
for how they are joined).  The columns ``material`` and ``locality`` keep the
paper's wording.
"""

from __future__ import annotations

import csv
import importlib.resources
import io
import tomllib

TABLE_FILES = {
    1: "tavares2022_table1_size_effect.csv",
    2: "tavares2022_table2_incomplete_beta.csv",
    3: "tavares2022_table3_non_normalizable.csv",
    4: "tavares2022_table4_t10.csv",
}
FIG17_FILE = "tavares2022_fig17_pedra_sul_granulite.toml"


def read_text(filename: str) -> str:
    """The text of a data file of this package."""
    return importlib.resources.files(__name__).joinpath(filename).read_text(encoding="utf-8")


def read_table(table: int) -> list[dict[str, str]]:
    """The rows of Table ``table`` (1-4) as dicts of strings, in the paper's order."""
    if table not in TABLE_FILES:
        raise ValueError(f"table must be one of {sorted(TABLE_FILES)}, got {table!r}")
    return list(csv.DictReader(io.StringIO(read_text(TABLE_FILES[table]))))


def read_fig17_case() -> dict:
    """The Fig. 17 case file as a dict (``case`` and ``material`` tables)."""
    return tomllib.loads(read_text(FIG17_FILE))
