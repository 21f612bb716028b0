"""ParaView ``.pvd`` collections: one per series, listing each snapshot file with its time.

The collection is rewritten atomically as snapshots are added (at most once
per ``rewrite_interval_s`` of wall-clock time, and whenever it is flushed), so
ParaView can open a run while it is still going (File > Reload Files picks up
new steps) and always reads a complete file.  Times are simulated seconds.
"""

from __future__ import annotations

import os
import pathlib
import time as wallclock
import xml.etree.ElementTree as ET
from xml.sax.saxutils import quoteattr

from breakdem.output.atomic import write_text_atomic


class PvdCollection:
    """The ``.pvd`` file of one series; file names inside it are relative to its folder.

    ``durable=False``: rewrites are not fsynced (:mod:`breakdem.output.atomic`; the run makes
    them durable before each checkpoint).  ``rewrite_interval_s`` > 0: :meth:`add` rewrites the
    file only when that much wall-clock time passed since the last rewrite; :meth:`flush`
    writes what is left (the run flushes before each checkpoint, at the end and on a failure).
    """

    def __init__(self, path, durable=True, rewrite_interval_s=0.0):
        self.path = pathlib.Path(path)
        self.durable = durable
        self.rewrite_interval_s = float(rewrite_interval_s)
        self.entries: list[tuple[float, str]] = []   # (time_s, relative file name)
        if self.path.is_file():
            self.entries = read_pvd(self.path)
        self._lines = {}   # entry -> its DataSet line (each formatted once)
        self._written_at = -float("inf")    # wall clock of the last rewrite
        self._pending = False               # entries added since

    def add(self, time: float, file) -> None:
        """Add a snapshot (already written); rewrite the collection (see ``rewrite_interval_s``)."""
        relative = pathlib.Path(os.path.relpath(file, self.path.parent)).as_posix()
        if relative.startswith("../"):
            raise ValueError(f"{file} is not inside the folder of {self.path}")
        self.entries.append((float(time), relative))
        self._pending = True
        if wallclock.monotonic() - self._written_at >= self.rewrite_interval_s:
            self.write()

    def flush(self) -> None:
        """Rewrite the collection if entries were added since its last rewrite."""
        if self._pending:
            self.write()

    def truncate_after(self, time: float) -> None:
        """Drop entries later than ``time`` (a resumed run rewrites them)."""
        self.entries = [(t, f) for t, f in self.entries if t <= time]
        self.write()

    def write(self) -> None:
        # the text ElementTree would write (indented, self-closing DataSet elements), formatted
        # directly: the collection is rewritten after every snapshot
        # repr() of a float round-trips exactly: times are read back as written
        lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">']
        if self.entries:
            lines.append("  <Collection>")
            for entry in self.entries:
                if entry not in self._lines:
                    time, name = entry
                    self._lines[entry] = (f'    <DataSet timestep={quoteattr(repr(time))} group="" part="0" '
                                          f'file={quoteattr(name)} />')
                lines.append(self._lines[entry])
            lines.append("  </Collection>")
        else:
            lines.append("  <Collection />")
        lines.append("</VTKFile>")
        write_text_atomic(self.path, "\n".join(lines) + "\n", self.durable)
        self._written_at = wallclock.monotonic()
        self._pending = False


def read_pvd(path) -> list[tuple[float, str]]:
    """The (time, file) entries of a ``.pvd`` file, in file order."""
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]
