"""Run folders without Taichi: status.json, the writer's lock, reuse rules, file modes, temporary files."""

import json
import os
import stat
import subprocess
import sys

import pytest

from breakdem.output import atomic, run_folder
from breakdem.output.tables import CsvTable


RUN_JSON = json.dumps({"scene": {}, "versions": {"breakdem": "0.1.0"}})


def _mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


def test_status_round_trip_and_unknown_states(tmp_path):
    run_folder.write_status(tmp_path, run_folder.COMPLETE, time_s=1e-3, steps=10, stop_reason="reached t")
    status = run_folder.read_status(tmp_path)
    assert status["state"] == "complete" and status["steps"] == 10 and status["time_s"] == 1e-3
    assert "a complete run at t = 0.001 s (reached t)" == run_folder.describe(tmp_path)
    with pytest.raises(ValueError, match="run state must be one of"):
        run_folder.write_status(tmp_path, "finished")
    (tmp_path / run_folder.STATUS).write_text('{"state": "finished"}')
    assert run_folder.read_status(tmp_path) is None
    (tmp_path / run_folder.STATUS).write_text("{not json")
    assert run_folder.read_status(tmp_path) is None


def test_files_get_the_mode_the_umask_allows(tmp_path):
    """mkstemp makes 0600 files; what the run writes follows the umask like any new file."""
    old = os.umask(0o022)
    try:
        atomic.write_text_atomic(tmp_path / "a.txt", "x")
        CsvTable.open(tmp_path / "t.csv", ("time_s",)).append([[0.0]])
        assert _mode(tmp_path / "a.txt") == 0o644
        assert _mode(tmp_path / "t.csv") == 0o644
        os.umask(0o077)
        atomic.write_text_atomic(tmp_path / "b.txt", "x")
        assert _mode(tmp_path / "b.txt") == 0o600
    finally:
        os.umask(old)


def test_a_new_run_needs_an_empty_folder_or_overwrite(tmp_path):
    run_folder.prepare_new_run_folder(tmp_path / "absent")           # absent: fine
    (tmp_path / "empty").mkdir()
    run_folder.prepare_new_run_folder(tmp_path / "empty")            # empty: fine

    used = tmp_path / "used"
    (used / "particles").mkdir(parents=True)
    (used / "particles" / "particles_000000.vtu").write_text("old")
    (used / "striker.csv").write_text("time_s\n")
    (used / "run.json").write_text(RUN_JSON)
    (used / "my_notes.txt").write_text("kept")
    run_folder.write_status(used, run_folder.COMPLETE, time_s=3e-3, stop_reason="striker rebounded")
    with pytest.raises(run_folder.FolderNotFree) as refused:
        run_folder.prepare_new_run_folder(used)
    message = str(refused.value)
    assert "a complete run at t = 0.003 s (striker rebounded)" in message
    assert "--overwrite" in message and "--resume" in message
    assert (used / "striker.csv").is_file()                           # refused: nothing touched

    run_folder.prepare_new_run_folder(used, overwrite=True)
    assert [p.name for p in used.iterdir()] == ["my_notes.txt"]     # what the run wrote, no more


def test_a_folder_that_is_not_a_run_is_never_cleared(tmp_path):
    (tmp_path / "notes.txt").write_text("my thesis")
    (tmp_path / "run.json").write_text('{"job": "another tool\'s"}')
    (tmp_path / "status.json").write_text('{"state": "complete"}')
    for overwrite in (False, True):
        with pytest.raises(run_folder.FolderNotFree, match="holds no breakdem run"):
            run_folder.prepare_new_run_folder(tmp_path, overwrite=overwrite)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "run.json", "status.json"]
    (tmp_path / "file").write_text("")
    with pytest.raises(run_folder.FolderNotFree, match="not a folder"):
        run_folder.prepare_new_run_folder(tmp_path / "file")


def test_a_lock_file_and_temporary_files_alone_leave_a_folder_free(tmp_path):
    """What a run killed before its first file leaves (the lock file, a temporary file) does not
    make the folder 'used'."""
    with run_folder.RunLock(tmp_path):
        pass
    (tmp_path / ".run.k3j4.tmp.json").write_text("half")
    run_folder.prepare_new_run_folder(tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == [run_folder.LOCK]


LOCK_HOLDER = """
import sys, time
from breakdem.output.run_folder import RunLock
with RunLock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def test_a_folder_another_process_writes_is_refused_and_freed_when_it_dies(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", LOCK_HOLDER, str(tmp_path)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(run_folder.FolderInUse, match="another breakdem process is writing"):
            with run_folder.RunLock(tmp_path):
                pass
    finally:
        holder.kill()
        holder.wait()
    with run_folder.RunLock(tmp_path):                 # a killed holder leaves no lock behind
        pass


def test_temporary_files_of_a_killed_writer_are_found_and_removed(tmp_path):
    (tmp_path / "walls").mkdir()
    left = [tmp_path / "walls" / ".walls_000089.abc123.tmp.vtu", tmp_path / ".particles.x1y2.tmp.pvd"]
    for path in left:
        path.write_text("half")
    kept = [tmp_path / "walls" / "walls_000089.vtu", tmp_path / "particles.pvd"]
    for path in kept:
        path.write_text("whole")
    # the names the writer really makes match the pattern removed
    made = atomic.temporary_name(tmp_path / "walls" / "walls_000090.vtu")
    assert made.match(atomic.TEMPORARY_GLOB)
    made.unlink()
    assert sorted(run_folder.remove_temporary_files(tmp_path)) == sorted(left)
    assert all(p.is_file() for p in kept) and not any(p.exists() for p in left)


def test_run_json_status_is_plain_json(tmp_path):
    run_folder.write_status(tmp_path, run_folder.FAILED, error="SimulationUnstable: x", traceback="...")
    record = json.loads((tmp_path / "status.json").read_text())
    assert record["state"] == "failed" and record["error"].startswith("SimulationUnstable") and record["updated"]
