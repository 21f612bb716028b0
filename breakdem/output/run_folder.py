"""The state of a run folder: ``status.json``, the lock held while a run writes, and reuse rules.

``status.json`` says what became of the run, so that nobody has to guess it
from the files:

- ``running``: a process is writing the folder (or was killed while it did:
  then no process holds the folder's lock, and ``--resume`` continues from
  the last checkpoint);
- ``interrupted``: stopped by Ctrl-C or SIGTERM, with a checkpoint at the
  stop time (``--resume`` continues);
- ``failed``: the run stopped on an error; ``error`` says which and why,
  ``traceback`` has the details, ``checkpoint`` is the last good state
  (``--resume`` continues from it once the cause is removed) and
  ``failure_state`` the engine state at the failure (for inspection);
- ``complete``: the run reached its stop condition (``stop_reason``); a
  resume leaves it untouched.

Every field besides ``state`` is informative (simulated ``time_s``,
``steps``, wall-clock ``updated``).  The lock (``.lock``, an advisory
``flock``) keeps two processes from writing one folder: a second run or
resume into a folder in use is refused.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import pathlib
import shutil

from breakdem.output.atomic import TEMPORARY_GLOB, write_text_atomic

STATUS = "status.json"
LOCK = ".lock"
RUNNING, INTERRUPTED, FAILED, COMPLETE = "running", "interrupted", "failed", "complete"
STATES = (RUNNING, INTERRUPTED, FAILED, COMPLETE)


class FolderInUse(RuntimeError):
    """Another process holds the run folder's lock."""


class FolderNotFree(ValueError):
    """A new run was asked to write into a folder that already holds files."""


def write_status(directory, state: str, **info) -> None:
    """Write ``status.json`` (atomically): ``state`` (one of STATES) and JSON-able ``info``."""
    if state not in STATES:
        raise ValueError(f"run state must be one of {STATES}, got {state!r}")
    record = {"state": state, **info,
              "updated": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    write_text_atomic(pathlib.Path(directory) / STATUS, json.dumps(record, indent=1) + "\n")


def read_status(directory) -> dict | None:
    """The folder's ``status.json`` as a dict, or None when there is none (or it is unreadable)."""
    path = pathlib.Path(directory) / STATUS
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (FileNotFoundError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("state") in STATES else None


def remove_temporary_files(directory) -> list[pathlib.Path]:
    """Delete the temporary files a killed writer left (``.name.*.tmp.ext``) in the folder and in
    the run's sub-folders (RUN_FOLDERS); return them."""
    directory = pathlib.Path(directory)
    found = list(directory.glob(TEMPORARY_GLOB))
    for name in RUN_FOLDERS:
        if (directory / name).is_dir():
            found += (directory / name).rglob(TEMPORARY_GLOB)
    removed = []
    for path in sorted(found):
        if path.is_file():
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
                removed.append(path)
    return removed


def describe(directory) -> str:
    """One line on what a run folder holds (for messages)."""
    status = read_status(directory)
    if status is None:
        return "a run of unknown state (no status.json)"
    where = f" at t = {status['time_s']:.6g} s" if isinstance(status.get("time_s"), (int, float)) else ""
    reason = f" ({status['stop_reason']})" if status.get("stop_reason") else ""
    return f"a {status['state']} run{where}{reason}"


# What a run writes into its folder (breakdem.output.writer, the runner, breakdem report): what
# --overwrite clears.  run.json goes last, so a clear cut short still shows a run folder.
RUN_FOLDERS = ("particles", "walls", "striker", "checkpoints", "report")
RUN_FILES = ("particles.pvd", "walls.pvd", "striker.pvd", "striker.csv", "energy.csv",
             "size_distribution.csv", "mass.csv", "breakage_events.csv", "feed_outcomes.csv",
             "tests.csv", "campaign_products.csv", "test_products.csv", "test_products_first_impact.csv",
             STATUS, "run.json")


def holds_a_run(directory) -> bool:
    """True when ``directory`` has a breakdem ``run.json`` (a scene and breakdem's version in it)."""
    try:
        record = json.loads((pathlib.Path(directory) / "run.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(record, dict) and "scene" in record and "breakdem" in (record.get("versions") or {})


def _contents(directory: pathlib.Path) -> list[pathlib.Path]:
    """The entries of a folder, less the lock file and a killed writer's temporary files."""
    return [entry for entry in directory.iterdir()
            if entry.name != LOCK and not entry.match(TEMPORARY_GLOB)]


def check_new_run_folder(directory, overwrite: bool = False) -> None:
    """Raise :class:`FolderNotFree` (what is there, what to do) unless a new run may write
    ``directory``: absent or empty, or a run folder with ``overwrite`` given.  Touches nothing."""
    directory = pathlib.Path(directory)
    if directory.exists() and not directory.is_dir():
        raise FolderNotFree(f"--out {directory}: exists and is not a folder")
    if not directory.exists() or not _contents(directory):
        return
    if not holds_a_run(directory):
        raise FolderNotFree(f"--out {directory}: the folder is not empty and holds no breakdem run "
                            "(no run.json of breakdem's); choose another --out (--overwrite clears only "
                            "run folders)")
    if not overwrite:
        raise FolderNotFree(f"--out {directory}: the folder holds {describe(directory)}; "
                            f"give --overwrite to replace it, `breakdem run --resume {directory}` to "
                            "continue it, or another --out")


def prepare_new_run_folder(directory, overwrite: bool = False) -> None:
    """:func:`check_new_run_folder`, then (``overwrite``) delete what a run wrote there: the
    entries of RUN_FOLDERS and RUN_FILES, and temporary files; anything else stays.  Call it
    holding the folder's :class:`RunLock`."""
    directory = pathlib.Path(directory)
    check_new_run_folder(directory, overwrite)
    remove_temporary_files(directory)
    for name in RUN_FOLDERS + RUN_FILES:
        entry = directory / name
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        elif entry.exists() or entry.is_symlink():
            entry.unlink()


class RunLock:
    """An exclusive advisory lock on a run folder for as long as one process writes it.

    The lock file stays (an empty ``.lock``); the lock itself dies with the
    process, so a killed run never leaves its folder locked.  On a system
    without ``fcntl`` the lock is a no-op.
    """

    def __init__(self, directory):
        self.path = pathlib.Path(directory) / LOCK
        self._handle = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:        # not POSIX: no advisory locks
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(self.path, "a+")
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            raise FolderInUse(f"{self.path.parent}: another breakdem process is writing this folder "
                              "(wait for it to finish, stop it, or choose another --out)") from None
        self._handle = handle
        return self

    def __exit__(self, *exc):
        if self._handle is not None:
            self._handle.close()     # closing releases the flock
            self._handle = None
        return False

