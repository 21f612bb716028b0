"""Write breakdem/data/hertz_damping_for_restitution.csv: the damping ratio β that gives
restitution e, for the unclipped (LIGGGHTS) and the clipped Hertz law, at the nodes of
``breakdem.contact.restitution.table_nodes`` (solved: a few minutes).

    python scripts/tabulate_damping.py
"""

import csv
import pathlib

from breakdem.contact import restitution

OUT = pathlib.Path(__file__).resolve().parents[1] / "breakdem" / "data" / restitution.TABLE_FILE

if __name__ == "__main__":
    rows = restitution.tabulate(restitution.table_nodes())
    with open(OUT, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=restitution.TABLE_COLUMNS, lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) for k, v in row.items()})
    print(f"{OUT}: {len(rows)} rows")
