"""The headless run loop: output at set intervals, stop conditions, checkpoints, resume, Ctrl-C.

:func:`run_scene` loads a scene, builds the simulation
(:mod:`breakdem.build`) and steps it in chunks between the next output,
table, checkpoint or stop time; :func:`resume_run` continues an interrupted
run from its folder's last checkpoint and gives the same result as an
uninterrupted run (same kernels on the same restored state; checked
bit-for-bit on the CPU by the tests).

Phases of a run: a poured bed first settles for ``settle_time_s`` (no
striker yet); then the striker, if any, starts just above the particles
with its impact speed.  An impact begins when the particles push the
striker up (force_z > 0) and ends with its rebound (velocity_z > 0).  For
repeated impacts the striker is then parked at rest above the particles
and, once they are at rest, launched again.

Progress: a one-line bar on a terminal (simulated time, steps per second,
particles, breakage events, estimated time left); plain log lines every
few seconds otherwise.  Ctrl-C (SIGINT) stops at the end of the current
chunk of steps, writes a snapshot, the tables and a checkpoint, and
returns with ``interrupted=True``; a second Ctrl-C aborts at once.
"""

from __future__ import annotations

import json
import math
import pathlib
import signal
import sys
import time as wallclock
from dataclasses import asdict, dataclass, field

import numpy as np

from breakdem.build import RunSetupError, build_simulation   # noqa: F401 (RunSetupError re-exported)
from breakdem.output import RunOutput, run_record
from breakdem.scene import load_scene, scene_from_dict
from breakdem.scene.placement import PlacementError

CHECKPOINT = "checkpoints/checkpoint.npz"
RUN_STATE = "checkpoints/runner.json"
# Chunks of at most this many steps between checks when no interval asks for more often:
# stop conditions and Ctrl-C are seen at least this often.
MAX_CHUNK_STEPS = 2000
# A parked striker waits this many particle diameters above the highest particle.
PARK_DIAMETERS = 10.0


@dataclass
class RunResult:
    directory: pathlib.Path
    time: float
    steps: int
    stop_reason: str
    interrupted: bool
    impacts: int = 0


@dataclass
class LoopState:
    """What the loop knows besides the simulation (saved with each checkpoint)."""

    phase: str = "start"              # start -> settle -> main
    next_snapshot: float = 0.0
    next_table: float = 0.0
    next_checkpoint: float = 0.0
    impacts_done: int = 0
    in_impact: bool = False
    striker_parked: bool = False
    rest_since: float | None = None   # time from which everything has been slower than rest_speed
    events: int = 0
    striker_log: list = field(default_factory=list)
    last_snapshot_time: float | None = None   # of the last scheduled snapshot (the resume cut)


class _Interrupt:
    """SIGINT sets a flag the loop checks between chunks; a second SIGINT aborts."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def __enter__(self):
        try:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        except ValueError:        # not the main thread: no handler, Ctrl-C aborts
            self._previous = None
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False


class _Progress:
    def __init__(self, enabled: bool, end_time: float):
        self.enabled = enabled
        self.tty = enabled and sys.stderr.isatty()
        self.end_time = end_time
        self.start = wallclock.monotonic()
        self.last = 0.0
        self.start_steps = None

    def update(self, sim, events: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = wallclock.monotonic()
        if self.start_steps is None:      # count from the first chunk: kernel compilation excluded
            self.start_steps, self.start = sim.step_count, now
        if not final and now - self.last < (0.2 if self.tty else 5.0):
            return
        self.last = now
        elapsed = max(now - self.start, 1e-9)
        rate = (sim.step_count - self.start_steps) / elapsed
        fraction = min(sim.time / self.end_time, 1.0) if self.end_time > 0 else 0.0
        eta = elapsed * (1 - fraction) / fraction if fraction > 0 else float("nan")
        text = (f"t = {sim.time:.4g} / {self.end_time:.4g} s  {sim.step_count} steps  {rate:.0f} steps/s  "
                f"{sim.num_particles} particles  {events} breakage events  ETA {eta:.0f} s")
        if self.tty:
            width = 20
            done = int(width * fraction)
            sys.stderr.write("\r[" + "#" * done + "." * (width - done) + "] " + text + "\033[K")
            if final:
                sys.stderr.write("\n")
        else:
            sys.stderr.write(text + "\n")
        sys.stderr.flush()


class Runner:
    """One run of a built scene into an output folder."""

    def __init__(self, built, output: RunOutput, state: LoopState | None = None):
        self.built = built
        self.sim = built.sim
        self.scene = built.scene
        self.output = output
        self.state = state or LoopState()
        stop = self.scene.stop
        ends = [t for t in (stop.duration, stop.max_duration) if t is not None]
        if not (stop.until_rest or stop.until_striker_rebound) and stop.duration is not None:
            ends = [stop.duration]
        self.end_time = min(ends)

    # -- schedule ------------------------------------------------------------
    def _intervals(self):
        out = self.scene.output
        snapshot = out.snapshot_interval if out.snapshot_interval > 0 else math.inf
        table = out.table_interval if out.table_interval > 0 else snapshot
        checkpoint = out.checkpoint_interval if out.checkpoint_interval > 0 else math.inf
        return snapshot, table, checkpoint

    def _settle_time(self) -> float:
        return max([getattr(p, "settle_time", 0.0) for p in self.scene.particles] + [0.0])

    def _advance(self, n):
        """n steps; with breakage, through its checks, and its new events into the log."""
        breakage = self.built.breakage
        if breakage is None:
            self.sim.step(n)
            return
        start = len(breakage.event_log)
        breakage.step(n)
        rows = breakage.event_rows(start)
        if rows:
            self.output.record_events(rows)
            self.state.events += len(rows)

    # -- records -------------------------------------------------------------
    def _particles_with_mass(self):
        return self.sim.particles()

    def snapshot(self):
        """VTK snapshot, energy row and product size distribution (the costlier records)."""
        sim = self.sim
        if sim.time == getattr(self, "_last_snapshot_time", None):
            return          # already written at this time (a final snapshot on a scheduled one)
        self._last_snapshot_time = sim.time
        p = self._particles_with_mass()
        self.output.snapshot(sim.time, p, self.built.surfaces())
        breakage = self.built.breakage
        if breakage is None:
            self.output.record_size_distribution(sim.time, 2 * p["radius"], p["mass"])
            self.output.record_mass(sim.time, math.fsum(p["mass"]))
        else:       # mass-equivalent sizes, plus the unresolved fines
            _, diameters, masses = breakage.sizes()
            self.output.record_size_distribution(sim.time, diameters, masses, fines=breakage.fines_at_sizes())
            self.output.record_mass(sim.time, math.fsum(masses), breakage.fines.total_mass,
                                    math.fsum(breakage.surface_mass_lost().values()))
        energy = sim.energy()
        if breakage is not None:   # outside "total": the energy the fractures consumed so far
            energy = dict(energy, released_at_replacement=breakage.elastic_energy_released())
        if self.built.striker_handle is not None:
            body = sim.body(self.built.striker_handle)
            v = body["velocity"]
            energy = dict(energy, striker_kinetic=0.5 * body["mass"] * float(v @ v))
        self.output.record_energy(sim.time, energy)

    def table_row(self):
        """A row of the striker table (cheap: every table interval)."""
        sim = self.sim
        if sim.time == getattr(self, "_last_table_time", None):
            return
        self._last_table_time = sim.time
        if self.built.striker_handle is not None:
            body = sim.body(self.built.striker_handle)
            v = body["velocity"]
            self.output.record_striker(sim.time, body["position"][2], v[2], body["force"][2])

    def checkpoint(self):
        """Engine, breakage and loop state in one file (atomic), and a readable copy of the loop's."""
        from breakdem import checkpoint
        from breakdem.output.atomic import write_text_atomic

        directory = self.output.directory
        record = {"loop": asdict(self.state), "time": self.sim.time, "step_count": self.sim.step_count,
                  "striker_launched": self.built.striker_handle is not None}
        checkpoint.save(directory / CHECKPOINT, self.sim, breakage=self.built.breakage, record=record)
        write_text_atomic(directory / RUN_STATE, json.dumps(record, indent=1))

    # -- conditions ----------------------------------------------------------
    def _particles_at_rest(self) -> bool:
        """True once every particle has stayed slower than rest_speed for the rest window.

        A bouncing particle is slow near the top of each bounce, for 2 v_rest / g; the window
        (the longer of four times that and five table intervals) tells a bounce from rest.
        """
        stop, st = self.scene.stop, self.state
        v = self.sim.particles()["velocity"]
        slow = len(v) == 0 or float(np.max(np.linalg.norm(v, axis=1))) < stop.rest_speed
        if not slow:
            st.rest_since = None
            return False
        if st.rest_since is None:
            st.rest_since = self.sim.time
        g = float(np.linalg.norm(self.scene.simulation.gravity))
        check_interval = min(self._intervals()[1], MAX_CHUNK_STEPS * self.sim.dt)
        window = max(4.0 * 2.0 * stop.rest_speed / g if g > 0 else 0.0, 5.0 * check_interval)
        return self.sim.time - st.rest_since >= window

    def _watch_striker(self) -> str | None:
        """Follow impacts and rebounds; return a stop reason or None."""
        st, stop = self.state, self.scene.stop
        striker = self.scene.striker()
        if self.built.striker_handle is None or striker is None:
            if stop.until_rest and self.sim.step_count > 0 and self._particles_at_rest():
                return "everything at rest"
            return None
        body = self.sim.body(self.built.striker_handle)
        if st.striker_parked:
            if st.impacts_done < striker.impacts and self._particles_at_rest():
                self.built.launch_striker()
                st.striker_parked = False
                st.rest_since = None
            elif st.impacts_done >= striker.impacts and stop.until_rest and self._particles_at_rest():
                return f"striker rebounded {st.impacts_done} time(s) and everything is at rest"
            return None
        if body["force"][2] > 0.0:
            st.in_impact = True
        elif st.in_impact and body["velocity"][2] > 0.0:
            st.in_impact = False
            st.impacts_done += 1
            if st.impacts_done >= striker.impacts and stop.until_striker_rebound:
                return f"striker rebounded ({st.impacts_done} impact(s))"
            diameter = float(np.min(2 * self.sim.particles()["radius"]))
            self.built.park_striker(PARK_DIAMETERS * diameter)
            st.striker_parked = True
        return None

    # -- loop ----------------------------------------------------------------
    def run(self, progress: bool = True, interrupt_at_time: float | None = None) -> RunResult:
        """Run to the end; ``interrupt_at_time`` behaves as a Ctrl-C at that time (for tests)."""
        sim, st = self.sim, self.state
        snap_dt, table_dt, ckpt_dt = self._intervals()
        settle = self._settle_time()
        if st.phase == "start":
            if settle <= 0.0 and self.scene.striker() is not None:
                self.built.launch_striker()
            st.phase = "settle" if settle > 0.0 else "main"
            self.snapshot()
            st.last_snapshot_time = sim.time
            self.table_row()
            self.output.ensure_tables()
            st.next_snapshot, st.next_table = snap_dt, table_dt
            st.next_checkpoint = ckpt_dt
        bar = _Progress(progress, self.end_time)
        reason = None
        interrupted = False
        with _Interrupt() as interrupt:
            while reason is None:
                targets = [st.next_snapshot, st.next_table, st.next_checkpoint, self.end_time]
                if st.phase == "settle":
                    targets.append(settle)
                target = min(targets)
                n = int(round((target - sim.time) / sim.dt))
                n = min(max(n, 1), MAX_CHUNK_STEPS)
                max_steps = self.scene.stop.max_steps
                if max_steps is not None:
                    n = min(n, max_steps - sim.step_count)
                self._advance(n)
                half = 0.5 * sim.dt
                if st.phase == "settle" and sim.time >= settle - half:
                    st.phase = "main"
                    if self.scene.striker() is not None:
                        self.built.launch_striker()
                if sim.time >= st.next_table - half:
                    self.table_row()
                    st.next_table += table_dt
                if st.phase == "main":
                    reason = self._watch_striker()      # after every chunk of steps
                if sim.time >= self.end_time - half:
                    reason = reason or f"reached t = {self.end_time:g} s"
                if max_steps is not None and sim.step_count >= max_steps:
                    reason = reason or f"reached max_steps = {max_steps}"
                if sim.time >= st.next_snapshot - half and reason is None:
                    self.snapshot()
                    st.last_snapshot_time = sim.time
                    st.next_snapshot += snap_dt
                if interrupt_at_time is not None and sim.time >= interrupt_at_time - half:
                    interrupt.requested = True
                if interrupt.requested and reason is None:
                    interrupted, reason = True, "interrupted"
                if sim.time >= st.next_checkpoint - half or interrupted:
                    self.checkpoint()
                    while st.next_checkpoint <= sim.time + half:
                        st.next_checkpoint += ckpt_dt
                bar.update(sim, st.events)
        self.snapshot()
        if not interrupted:
            self.table_row()
        bar.update(sim, st.events, final=True)
        return RunResult(self.output.directory, sim.time, sim.step_count, reason, interrupted,
                         st.impacts_done)


def _output_directory(scene, out) -> pathlib.Path:
    if out is not None:
        return pathlib.Path(out)
    if scene.output.directory:
        return pathlib.Path(scene.output.directory)
    return pathlib.Path("runs") / scene.name


def _print_references(progress: bool) -> None:
    from breakdem.output.run_info import REFERENCES

    if progress:
        sys.stderr.write("breakdem: " + "; ".join(REFERENCES[k] for k in ("contact", "drop_weight")) + "\n")


def run_scene(path, out=None, arch=None, overrides=(), small=False, progress=True,
              interrupt_at_time=None) -> RunResult:
    """Load, build and run a scene file; write its output folder (see breakdem.output.writer)."""
    scene = load_scene(path, overrides, small=small)
    return run_loaded_scene(scene, pathlib.Path(path).resolve().parent, out=out, arch=arch,
                            progress=progress, interrupt_at_time=interrupt_at_time)


def run_loaded_scene(scene, scene_dir, out=None, arch=None, progress=True, interrupt_at_time=None):
    directory = _output_directory(scene, out)
    stale = directory / CHECKPOINT
    if stale.is_file():
        stale.unlink()          # a new run in a used folder: never resume from an older run
    try:
        built = build_simulation(scene, arch=arch)
    except PlacementError as exc:
        raise RunSetupError(str(exc)) from exc
    from breakdem import backend

    output = RunOutput(directory, sieves_m=_sieves(scene, built), vtk_enabled=scene.output.vtk)
    record = run_record(scene, backend=arch or scene.simulation.backend,
                        taichi_arch=backend.taichi_arch_name(), precision=scene.simulation.precision,
                        seed=scene.simulation.seed,
                        extra={"scene_dir": str(pathlib.Path(scene_dir).resolve()), "arch_argument": arch})
    output.write_run_json(record)
    _print_references(progress)
    return Runner(built, output).run(progress=progress, interrupt_at_time=interrupt_at_time)


def _sieves(scene, built) -> tuple:
    if scene.output.sieves:
        return scene.output.sieves
    if len(built.placed) == 0:
        return ()
    top = 2 * float(np.max(built.placed.radius))
    # a root-2 series from the first sieve above the largest particle down to 1/32 of it
    return tuple(top * math.sqrt(2) * 2 ** (-k / 2) for k in range(12))


def resume_run(directory, progress=True, interrupt_at_time=None) -> RunResult:
    """Continue the interrupted run in ``directory`` from its last checkpoint.

    The checkpoint holds the engine, the breakage state (when the scene has
    breakage) and the loop state of one moment; the output folder is cut
    back to that moment (tables and series: rows after the checkpoint time;
    snapshot series and tables: after the last scheduled snapshot, which
    drops the extra snapshot an interrupted run writes as it stops), so the
    finished folder equals that of an uninterrupted run (CPU, same seed).
    """
    from breakdem import checkpoint

    directory = pathlib.Path(directory)
    try:
        record = json.loads((directory / "run.json").read_text())
        arrays = checkpoint.read(directory / CHECKPOINT)
    except FileNotFoundError as exc:
        raise RunSetupError(f"{directory} has no checkpoint to resume from ({exc.filename} missing; "
                            "set output.checkpoint_interval_s, or interrupt with Ctrl-C)") from exc
    saved = checkpoint.read_record(arrays)
    if saved is None:           # a checkpoint from before the loop state went into it
        saved = json.loads((directory / RUN_STATE).read_text())
    from breakdem.output.run_info import scene_from_jsonable

    scene = scene_from_dict(scene_from_jsonable(record["scene"]), record["scene_file"],
                            pathlib.Path(record["scene_dir"]))
    built = build_simulation(scene, arch=record.get("arch_argument"))
    if saved["striker_launched"]:
        built.launch_striker()
    try:
        checkpoint.load_into(built.sim, directory / CHECKPOINT, breakage=built.breakage, arrays=arrays)
    except ValueError as exc:
        raise RunSetupError(str(exc)) from exc
    state = LoopState(**saved["loop"])
    output = RunOutput(directory, sieves_m=_sieves(scene, built), resume_time=saved["time"],
                       snapshot_resume_time=state.last_snapshot_time, vtk_enabled=scene.output.vtk)
    _print_references(progress)
    runner = Runner(built, output, state)
    runner._last_snapshot_time = state.last_snapshot_time
    return runner.run(progress=progress, interrupt_at_time=interrupt_at_time)
