"""Resume corners, on the CPU with the bundled single-particle drop weight (small form, it breaks):
a complete run is left untouched; a run stopped right after a periodic checkpoint, one stopped by
SIGTERM and one killed (SIGKILL, sent from outside the process at several moments, writes
included) all resume to the uninterrupted run's files bit for bit; a run that fails leaves its
last good checkpoint and a status saying why; a used output folder is refused unless --overwrite."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from breakdem.run import checkpoint
from breakdem.output import read_pvd
from breakdem.output.run_folder import read_status
from support.paths import REPO

ROOT = REPO
SCENE = ROOT / "scenes" / "drop_weight_single.toml"
PRECISION = os.environ.get("BREAKDEM_TEST_PRECISION", "f64")
# 30 snapshots (a kill often lands in a write) and a checkpoint every 1e-4 s (0.6 ms in all)
OVERRIDES = [f'simulation.precision="{PRECISION}"', "output.snapshot_interval_s=2e-5",
             "output.checkpoint_interval_s=1e-4",
             "output.checkpoint_wall_interval_s=0"]
CLI = "import sys; from breakdem.cli import main; sys.exit(main(sys.argv[1:]))"
# files that hold when and how a run was made, not what it computed
BOOKKEEPING = {"run.json", "status.json", ".lock", "checkpoints/runner.json"}
# CPU only (resume determinism is a CPU promise): not marked `taichi`, so the Vulkan pass skips it


@pytest.fixture(scope="module")
def whole(tmp_path_factory, ti_arch):
    """The uninterrupted run every resumed one is compared with."""
    from breakdem.run.runner import run_scene

    if ti_arch != "cpu":
        pytest.skip("resume determinism is checked on the CPU (the scenes' backend)")
    directory = tmp_path_factory.mktemp("whole")
    result = run_scene(SCENE, out=directory, small=True, progress=False, overrides=OVERRIDES)
    assert not result.interrupted and read_status(directory)["state"] == "complete"
    return directory


def _files(directory):
    directory = pathlib.Path(directory)
    return {p.relative_to(directory).as_posix(): p for p in sorted(directory.rglob("*")) if p.is_file()}


def assert_same_run(a, b, checkpoints=True):
    """Every output file byte for byte, and the last checkpoint array for array (npz archives
    carry their write time, so they are compared by content); ``checkpoints=False``: every file
    but the checkpoints (runs that checkpointed at other moments)."""
    files_a, files_b = _files(a), _files(b)
    assert sorted(files_a) == sorted(files_b)
    assert not [name for name in files_a if ".tmp" in name]
    for name in files_a:
        if name in BOOKKEEPING or (not checkpoints and name.startswith("checkpoints/")):
            continue
        if name.endswith(".npz"):
            arrays_a, arrays_b = checkpoint.read(files_a[name]), checkpoint.read(files_b[name])
            assert sorted(arrays_a) == sorted(arrays_b), name
            for key in arrays_a:
                np.testing.assert_array_equal(arrays_a[key], arrays_b[key], err_msg=f"{name}: {key}")
        else:
            assert files_a[name].read_bytes() == files_b[name].read_bytes(), name
    scene_a, scene_b = (json.loads((pathlib.Path(d) / "run.json").read_text())["scene"] for d in (a, b))
    if not checkpoints:
        for scene in (scene_a, scene_b):
            scene["output"].pop("checkpoint_wall_interval_s", None)
    assert scene_a == scene_b


def test_resuming_a_complete_run_changes_nothing(whole, capsys):
    from breakdem.cli import main
    from breakdem.run.runner import resume_run

    before = {name: (p.read_bytes(), p.stat().st_mtime_ns) for name, p in _files(whole).items()}
    result = resume_run(whole, progress=False)
    assert result.already_complete and result.stop_reason == read_status(whole)["stop_reason"]
    assert main(["run", "--resume", str(whole), "--quiet"]) == 0
    assert "the run is complete" in capsys.readouterr().out
    after = {name: (p.read_bytes(), p.stat().st_mtime_ns) for name, p in _files(whole).items()}
    assert after == before


class _Killed(BaseException):
    """Stands for a kill: nothing after it runs (BaseException: the runner's error handling is skipped)."""


def test_a_run_stopped_after_a_periodic_checkpoint_resumes_bit_identical(whole, tmp_path, monkeypatch):
    """The loop state saved with a periodic checkpoint is the one the uninterrupted run goes on
    with (its next checkpoint time included), so the resumed run steps in the same chunks."""
    from breakdem.run import runner

    saved = runner.Runner.checkpoint

    def checkpoint_then_die(self):
        saved(self)
        if self.sim.time > 0.0:          # the first periodic one (t = 1e-4 s), not the start's
            raise _Killed

    monkeypatch.setattr(runner.Runner, "checkpoint", checkpoint_then_die)
    with pytest.raises(_Killed):
        runner.run_scene(SCENE, out=tmp_path, small=True, progress=False, overrides=OVERRIDES)
    monkeypatch.setattr(runner.Runner, "checkpoint", saved)
    assert read_status(tmp_path)["state"] == "running"      # as a killed run leaves it
    resumed = runner.resume_run(tmp_path, progress=False)
    assert not resumed.interrupted and read_status(tmp_path)["state"] == "complete"
    assert_same_run(whole, tmp_path)


def test_wall_clock_checkpoints_leave_the_run_unchanged_and_resume_bit_identical(whole, tmp_path, monkeypatch):
    """Checkpoints by the wall clock (here after every chunk of steps) come at the end of chunks the
    schedule makes anyway: the run's files are the uninterrupted run's, and a run killed right after
    one of them (not a periodic one) resumes to the same files."""
    from breakdem.run import runner

    saved = runner.Runner.checkpoint
    times = []

    def checkpoint_then_die(self):
        saved(self)
        times.append(self.sim.time)
        if len(times) == 4:
            raise _Killed

    monkeypatch.setattr(runner.Runner, "checkpoint", checkpoint_then_die)
    overrides = OVERRIDES[:-1] + ["output.checkpoint_wall_interval_s=1e-9"]
    with pytest.raises(_Killed):
        runner.run_scene(SCENE, out=tmp_path, small=True, progress=False, overrides=overrides)
    monkeypatch.setattr(runner.Runner, "checkpoint", saved)
    # the start's, then one after every chunk (chunks end at the snapshot times, 2e-5 s apart)
    assert times[0] == 0.0 and 0.0 < times[1] < times[2] < times[3] < 1e-4
    resumed = runner.resume_run(tmp_path, progress=False)
    assert not resumed.interrupted and read_status(tmp_path)["state"] == "complete"
    assert_same_run(whole, tmp_path, checkpoints=False)


def test_a_failed_run_says_why_keeps_its_checkpoint_and_resumes_once_the_cause_is_gone(
        whole, tmp_path, monkeypatch):
    from breakdem.run import runner

    advance = runner.Runner._advance

    def failing(self, n):
        if self.sim.time > 3.3e-4:
            raise RuntimeError("disk on fire")
        advance(self, n)

    monkeypatch.setattr(runner.Runner, "_advance", failing)
    with pytest.raises(runner.RunFailed) as failed:
        runner.run_scene(SCENE, out=tmp_path, small=True, progress=False, overrides=OVERRIDES)
    assert "RuntimeError: disk on fire" in str(failed.value) and "--resume" in str(failed.value)
    status = read_status(tmp_path)
    assert status["state"] == "failed" and status["error"] == "RuntimeError: disk on fire"
    assert "disk on fire" in status["traceback"] and status["time_s"] > 3.3e-4
    assert status["checkpoint"] == runner.CHECKPOINT
    last_good = checkpoint.read_record(checkpoint.read(tmp_path / runner.CHECKPOINT))
    assert last_good["time"] <= 3.3e-4 < checkpoint.read_record(
        checkpoint.read(tmp_path / status["failure_state"]))["time"]
    assert failed.value.resumable
    monkeypatch.setattr(runner.Runner, "_advance", advance)
    runner.resume_run(tmp_path, progress=False)       # (it removes the state at the failure too)
    assert_same_run(whole, tmp_path)


# the child resets SIGINT to Python's default first: a process started in the background of a
# shell without job control (a CI runner's, say) inherits SIGINT ignored, and breakdem keeps an
# ignored signal ignored; a terminal delivers it
TERMINAL_CLI = ("import signal; signal.signal(signal.SIGINT, signal.default_int_handler); " + CLI)


def _start(*args):
    return subprocess.Popen([sys.executable, "-c", TERMINAL_CLI, *map(str, args), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_snapshots(process, directory, count, timeout=300):
    """Wait until the run's particle series lists ``count`` snapshots (or the run ends)."""
    pvd = pathlib.Path(directory) / "particles.pvd"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        try:
            if pvd.is_file() and len(read_pvd(pvd)) >= count:
                return
        except Exception:   # noqa: BLE001 (a .pvd is replaced atomically; retry on any read error)
            pass
        time.sleep(0.005)
    raise AssertionError(f"the run ended or stalled before {count} snapshots: {process.communicate()}")


def _set_args():
    return [a for o in OVERRIDES for a in ("--set", o)]


def test_sigterm_stops_like_ctrl_c_and_the_run_resumes_bit_identical(whole, tmp_path):
    from breakdem.run.runner import resume_run

    process = _start("run", SCENE, "--small", "--out", tmp_path, *_set_args())
    _wait_for_snapshots(process, tmp_path, 12)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=300)
    assert process.returncode == 128 + signal.SIGTERM, stderr[-3000:]
    assert "breakdem run --resume" in stderr and "Traceback" not in stderr
    assert read_status(tmp_path)["state"] == "interrupted"
    resume_run(tmp_path, progress=False)
    assert_same_run(whole, tmp_path)


def test_a_run_killed_at_any_moment_resumes_bit_identical(whole, tmp_path):
    """SIGKILL from outside, twice (early and mid-run; with a snapshot every 20 µs of simulated
    time the process is often inside a write), each time resumed by a new process."""
    from breakdem.run.runner import resume_run

    command = ["run", SCENE, "--small", "--out", tmp_path, *_set_args()]
    for count in (3, 16):
        process = _start(*command)
        _wait_for_snapshots(process, tmp_path, count)
        process.kill()
        process.wait(timeout=60)
        assert process.returncode == -signal.SIGKILL
        assert read_status(tmp_path)["state"] == "running"
        command = ["run", "--resume", tmp_path]
    resume_run(tmp_path, progress=False)
    assert read_status(tmp_path)["state"] == "complete"
    assert_same_run(whole, tmp_path)


def test_a_used_output_folder_is_refused_unless_overwrite(whole, tmp_path):
    from breakdem.run.runner import RunSetupError, run_scene

    used = tmp_path / "used"
    used.mkdir()
    for name, _ in _files(whole).items():
        target = used / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes((whole / name).read_bytes())
    (used / "particles" / "particles_999999.vtu").write_text("a snapshot of an older run")
    with pytest.raises(RunSetupError, match="holds a complete run.*--overwrite"):
        run_scene(SCENE, out=used, small=True, progress=False, overrides=OVERRIDES)
    assert (used / "particles" / "particles_999999.vtu").is_file()     # refused: untouched
    result = run_scene(SCENE, out=used, small=True, progress=False, overrides=OVERRIDES + ["stop.max_steps=2"],
                       overwrite=True)
    assert result.steps == 2 and read_status(used)["state"] == "complete"
    assert not (used / "particles" / "particles_999999.vtu").exists()
    assert len(read_pvd(used / "particles.pvd")) == 2     # the new run's start and stop snapshots only
    assert [t for t, _ in read_pvd(used / "walls.pvd")] == [t for t, _ in read_pvd(used / "particles.pvd")]
    assert sorted(p.name for p in (used / "particles").iterdir()) == ["particles_000000.vtu",
                                                                      "particles_000001.vtu"]


def test_ctrl_c_while_starting_up_exits_130_without_a_traceback(tmp_path):
    """SIGINT during the imports and scene loading, or during the build and kernel compilation:
    the exit status of an interruption and one line, not a KeyboardInterrupt traceback, and no
    run written (a long run, so the signal cannot come after its end)."""
    long_run = ["--set", "stop.max_duration_s=1.0", "--set", "stop.until_striker_rebound=false",
                "--set", "stop.until_rest=true"]
    for delay in (0.5, 2.0):
        out = tmp_path / f"run_{delay}"
        process = _start("run", SCENE, "--out", out, *long_run)
        time.sleep(delay)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=300)
        assert process.returncode == 130, stderr[-3000:]
        assert "Traceback" not in stderr and "interrupted" in stderr
        if not (out / "run.json").exists():          # stopped before the run began writing
            assert "breakdem: interrupted" in stderr and not out.exists()


def test_resume_takes_no_options_that_would_change_the_run(whole, capsys):
    from breakdem.cli import main

    for extra in (["--set", "stop.duration_s=1"], ["--small"], ["--overwrite"], [str(SCENE)]):
        assert main(["run", "--resume", str(whole), "--quiet", *extra]) == 2
        assert "continues the run as it was set up" in capsys.readouterr().err
