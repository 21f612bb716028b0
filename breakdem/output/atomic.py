"""Files that are complete when they appear: write to a temporary name, then rename.

``os.replace`` is atomic on POSIX and Windows when source and target are in
the same folder, so a reader (ParaView polling a ``.pvd``) or an
interrupted run sees either the old file or the new one, never half of one.

Durability against a crash of the machine (not of the process: what a
process wrote is the system's once the call returns) needs an ``fsync``,
which costs milliseconds per file.  ``durable=False`` leaves it out; such a
file is made durable later with :func:`make_durable` (a run does that for
everything it wrote before each checkpoint: the state a resume goes back to).
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import tempfile

# what temporary_name makes: a writer killed before its rename leaves such a file
TEMPORARY_GLOB = ".*.tmp*"


def file_mode() -> int:
    """The mode a new file gets under the process's umask (0644 under the usual 022).

    ``tempfile.mkstemp`` creates its file 0600 and the rename keeps that mode,
    which would hide the output from the group (and from a ParaView server
    running as another user); the files are set to this mode before the rename.
    """
    return 0o666 & ~_umask()


def _umask() -> int:
    """The process's umask: from /proc on Linux (reading it with os.umask means setting it for a
    moment, in which a file another thread creates would get the wrong mode)."""
    try:
        for line in pathlib.Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def temporary_name(path: pathlib.Path) -> pathlib.Path:
    """A unique temporary name next to ``path`` keeping its suffix (meshio picks the format by it)."""
    path = pathlib.Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    return pathlib.Path(name)


def _fsync_file(path: pathlib.Path) -> None:
    with open(path, "rb") as handle:
        os.fsync(handle.fileno())


def make_durable(paths) -> None:
    """fsync the files ``paths`` (those that exist) and the folders that hold them (their renames)."""
    folders = set()
    for path in sorted(set(map(pathlib.Path, paths))):
        if path.is_file():
            _fsync_file(path)
            folders.add(path.parent)
    for folder in sorted(folders):
        with contextlib.suppress(OSError):   # (not every platform opens a folder for fsync)
            descriptor = os.open(folder, os.O_RDONLY)
            try:
                os.fsync(descriptor)
            finally:
                os.close(descriptor)


@contextlib.contextmanager
def atomic_path(path, durable=True):
    """Yield a temporary path to write ``path`` through; renamed onto ``path`` on success
    (fsynced first unless ``durable`` is False: module docstring).

    On an exception the temporary file is removed and ``path`` is untouched.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    try:
        yield tmp
        if durable:
            _fsync_file(tmp)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_text_atomic(path, text: str, durable=True) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_path`)."""
    with atomic_path(path, durable) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes_atomic(path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
