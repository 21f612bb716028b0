"""Files that are complete when they appear: write to a temporary name, then rename.

``os.replace`` is atomic on POSIX and Windows when source and target are in
the same folder, so a reader (ParaView polling a ``.pvd``) or an
interrupted run sees either the old file or the new one, never half of one.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import tempfile


def temporary_name(path: pathlib.Path) -> pathlib.Path:
    """A unique temporary name next to ``path`` keeping its suffix (meshio picks the format by it)."""
    path = pathlib.Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    return pathlib.Path(name)


def _fsync_file(path: pathlib.Path) -> None:
    with open(path, "rb") as handle:
        os.fsync(handle.fileno())


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path to write ``path`` through; renamed onto ``path`` on success.

    On an exception the temporary file is removed and ``path`` is untouched.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    try:
        yield tmp
        _fsync_file(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes_atomic(path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
