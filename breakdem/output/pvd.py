"""ParaView ``.pvd`` collections: one per series, listing each snapshot file with its time.

The collection is rewritten atomically after every snapshot, so ParaView
can open a run while it is still going (File > Reload Files picks up new
steps) and always reads a complete file.  Times are simulated seconds.
"""

from __future__ import annotations

import pathlib
import xml.etree.ElementTree as ET

from breakdem.output.atomic import write_text_atomic


class PvdCollection:
    """The ``.pvd`` file of one series; file names inside it are relative to its folder."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.entries: list[tuple[float, str]] = []   # (time_s, relative file name)
        if self.path.is_file():
            self.entries = read_pvd(self.path)

    def add(self, time: float, file) -> None:
        """Add a snapshot (already written) and rewrite the collection."""
        relative = pathlib.Path(file).resolve().relative_to(self.path.parent.resolve()).as_posix()
        self.entries.append((float(time), relative))
        self.write()

    def truncate_after(self, time: float) -> None:
        """Drop entries later than ``time`` (a resumed run rewrites them)."""
        self.entries = [(t, f) for t, f in self.entries if t <= time]
        self.write()

    def write(self) -> None:
        root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
        collection = ET.SubElement(root, "Collection")
        for time, name in self.entries:
            # repr() of a float round-trips exactly: times are read back as written
            ET.SubElement(collection, "DataSet", timestep=repr(time), group="", part="0", file=name)
        ET.indent(root)
        write_text_atomic(self.path, '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode")
                          + "\n")


def read_pvd(path) -> list[tuple[float, str]]:
    """The (time, file) entries of a ``.pvd`` file, in file order."""
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]
