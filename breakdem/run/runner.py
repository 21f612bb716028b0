"""The headless run loop: output at set intervals, stop conditions, checkpoints, resume, Ctrl-C.

:func:`run_scene` loads a scene, builds the simulation
(:mod:`breakdem.run.build`) and steps it in chunks between the next output,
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
few seconds otherwise.  Ctrl-C (SIGINT) or SIGTERM stops at the end of the
current chunk of steps, writes a snapshot, the tables and a checkpoint, and
returns with ``interrupted=True``; a second one aborts at once.

The folder: a new run needs an empty one (or ``overwrite``), holds its lock
while it writes, and records its outcome in ``status.json``
(:mod:`breakdem.output.run_folder`); a checkpoint is written at the start, so
a run killed or failed at any moment can be resumed.
"""

from __future__ import annotations

import contextlib
import json
import math
import pathlib
import signal
import sys
import time as wallclock
import traceback
from dataclasses import asdict, dataclass, field

import numpy as np

from breakdem.engine import backend
from breakdem.engine.simulation import SimulationUnstable
from breakdem.output import RunOutput, run_record
from breakdem.output.atomic import write_text_atomic
from breakdem.output.writer import PVD_REWRITE_INTERVAL_S
from breakdem.output.run_folder import (
    COMPLETE,
    FAILED,
    INTERRUPTED,
    RUNNING,
    STATUS,
    FolderNotFree,
    RunLock,
    check_new_run_folder,
    prepare_new_run_folder,
    read_status,
    remove_temporary_files,
    write_status,
)
from breakdem.output.run_info import REFERENCES, scene_from_jsonable
from breakdem.run import campaign_results, checkpoint
from breakdem.run.build import RunSetupError, build_simulation  # noqa: F401 (RunSetupError re-exported)
from breakdem.scene import load_scene, scene_from_dict

CHECKPOINT = "checkpoints/checkpoint.npz"
RUN_STATE = "checkpoints/runner.json"
FAILURE_STATE = "checkpoints/at_failure.npz"   # the state where a failed run stopped (not resumed from)
# The engine's advice names its own settings; these are the scene's keys for them.
SCENE_ADVICE = ("; in the scene: a smaller simulation.dt_safety (or simulation.dt_s), lower impact "
                "energies or speeds, particles that do not overlap at the start, or a larger [domain]")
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
    already_complete: bool = False   # resume_run of a complete run: nothing was done
    stop_signal: int | None = None   # the signal that interrupted the run (SIGINT, SIGTERM)


@dataclass
class LoopState:
    """What the loop knows besides the simulation (saved with each checkpoint)."""

    phase: str = "start"              # start -> settle -> main
    next_snapshot: float = 0.0
    next_table: float = 0.0
    next_checkpoint: float = 0.0
    impacts_done: int = 0             # impacts every striker has completed (the fewest over the cells)
    cell_impacts: list = field(default_factory=list)    # per cell: impacts completed
    cell_in_impact: list = field(default_factory=list)  # per cell: its striker is being pushed up
    cell_parked: list = field(default_factory=list)     # per cell: its striker is held still
    cell_broken: list = field(default_factory=list)     # per cell of a campaign: its particle broke (no more impacts)
    launch_times: list = field(default_factory=list)    # simulated times [s] the strikers were launched
    rest_since: float | None = None   # time from which everything has been slower than rest_speed
    events: int = 0
    striker_log: list = field(default_factory=list)
    last_snapshot_time: float | None = None   # of the last scheduled snapshot (the resume cut)

    @property
    def striker_parked(self) -> bool:
        """Every striker held still (between repeated impacts, or after the last)."""
        return bool(self.cell_parked) and all(self.cell_parked)


class _Interrupt:
    """Ctrl-C (SIGINT) or SIGTERM sets a flag the loop checks between chunks; a second one aborts.

    SIGTERM is what a batch scheduler or ``kill`` sends before it kills: the
    run stops as on Ctrl-C, with a checkpoint to resume from.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.requested = False
        self.signal = None       # the number of the signal that asked for the stop
        self._previous = {}

    def __enter__(self):
        for signum in self.SIGNALS:
            try:
                if signal.getsignal(signum) == signal.SIG_IGN:
                    continue      # ignored by whoever started us (a background job): keep it so
                self._previous[signum] = signal.signal(signum, self._handle)
            except ValueError:    # not the main thread: no handler, a signal acts as usual
                pass
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested, self.signal = True, signum

    def stop_if_requested(self):
        """Between the phases before stepping: a stop asked for now ends the run before it writes."""
        if self.requested:
            raise KeyboardInterrupt

    def __exit__(self, *exc):
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous = {}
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
            self.start_steps, self.start, self.start_time = sim.step_count, now, sim.time
            self.last = now
            if not final:
                return                    # nothing measured yet: no rate, no ETA
        if not final and now - self.last < (0.2 if self.tty else 5.0):
            return
        self.last = now
        elapsed = now - self.start
        steps = sim.step_count - self.start_steps
        rate = f"{steps / elapsed:.0f} steps/s" if elapsed > 0 and steps > 0 else "- steps/s"
        fraction = min(sim.time / self.end_time, 1.0) if self.end_time > 0 else 0.0
        covered = sim.time - self.start_time
        if final or fraction >= 1.0:
            eta = ""
        elif covered > 0 and elapsed > 0:
            eta = f"  ETA {elapsed * (self.end_time - sim.time) / covered:.0f} s"
        else:
            eta = "  ETA -"
        text = (f"t = {sim.time:.4g} / {self.end_time:.4g} s  {sim.step_count} steps  {rate}  "
                f"{sim.num_particles} particles  {events} breakage events{eta}")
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
        with sim.host_view():
            self._snapshot_records()

    def _snapshot_records(self):
        sim = self.sim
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
            energy = dict(energy, striker_kinetic=math.fsum(self.built.strikers.state(sim)["kinetic"]))
        self.output.record_energy(sim.time, energy)

    def table_row(self):
        """A row of the striker table (cheap: every table interval)."""
        sim = self.sim
        if sim.time == getattr(self, "_last_table_time", None):
            return
        self._last_table_time = sim.time
        strikers = self.built.strikers
        if strikers is not None and strikers.handle is not None and strikers.cells == 1:
            # (a campaign's strikers are summed up per test in tests.csv instead)
            state = strikers.state(sim)
            self.output.record_striker(sim.time, state["z"][0], state["velocity"][0], state["force"][0])

    def checkpoint(self):
        """Engine, breakage and loop state in one file (atomic), and a readable copy of the loop's."""

        directory = self.output.directory
        self._write_feed_outcomes()
        self.output.make_durable()   # what the checkpoint's moment has written, before the checkpoint
        record = {"loop": asdict(self.state), "time": self.sim.time, "step_count": self.sim.step_count,
                  "striker_launched": self.built.striker_handle is not None}
        checkpoint.save(directory / CHECKPOINT, self.sim, breakage=self.built.breakage, record=record)
        write_text_atomic(directory / RUN_STATE, json.dumps(record, indent=1))

    def _write_feed_outcomes(self):
        """With breakage: every feed particle's outcome so far (``feed_outcomes.csv``, rewritten whole);
        in a campaign also its tests and products (:mod:`breakdem.run.campaign_results`)."""
        if self.built.breakage is None:
            return
        self.output.write_feed_outcomes(self.built.breakage.feed_outcomes())
        if self.built.grid is not None:
            tests = campaign_results.test_rows(self.built, self.state.launch_times)
            sieves, products, per_test = campaign_results.product_rows(self.built, tests)
            self.output.write_campaign(tests, products, sieves, per_test)

    def _has_strikers(self) -> bool:
        campaign = self.scene.campaign
        return self.scene.striker() is not None or (campaign is not None and campaign.test == "drop_weight")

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

    def _launch_strikers(self, cells=None):
        """Start (or restart) the strikers of ``cells`` (default every one; the others stay parked)
        and note the time (the impacts of tests.csv)."""
        self.built.launch_striker(cells)
        count = self.built.strikers.cells
        st = self.state
        if not st.cell_impacts:
            st.cell_impacts = [0] * count
        if not st.cell_parked:
            st.cell_parked = [True] * count
        if not st.cell_broken:
            st.cell_broken = [False] * count
        st.cell_in_impact = [False] * count
        for c in range(count) if cells is None else cells:
            st.cell_parked[c] = False
        st.launch_times.append(self.sim.time)
        st.rest_since = None

    def _next_campaign_impact(self) -> bool:
        """Between the impacts of a campaign: every striker has rebounded; the tests whose particle
        broke are done, each survivor is put back where it started, at rest (as the operator does:
        no waiting for the cells to come to rest) and its striker launched again.  False when no
        test has an impact left."""
        st, impacts = self.state, self.built.impacts
        alive = np.zeros(self.built.strikers.cells, dtype=bool)
        alive[np.isin(self.built.feed_ids, self.sim.particles()["id"])] = True
        st.cell_broken = [bool(b) or not a for b, a in zip(st.cell_broken, alive)]
        survivors = [c for c in range(len(alive)) if not st.cell_broken[c] and st.cell_impacts[c] < impacts]
        if not survivors:
            return False
        if len(st.launch_times) == 1:      # the products as the first impact left them (the report's check)
            masses = self.built.breakage.product_masses_by_cell(len(alive))
            self.output.write_test_products(self.built.breakage.fines.sieves, campaign_results.passing_of(masses),
                                            first_impact=True)
        self.built.place_survivors(survivors)
        self._launch_strikers(survivors)
        return True

    def _impacts_done(self) -> int:
        """Impacts completed by every test still being tested (a campaign's broken tests are done)."""
        st = self.state
        going = [n for n, broken in zip(st.cell_impacts, st.cell_broken or [False] * len(st.cell_impacts))
                 if not broken]
        return min(going) if going else self.built.impacts

    def _watch_striker(self) -> str | None:
        """Follow each striker's impact and rebound; return a stop reason or None.

        An impact of a cell begins when its particles push its striker up
        (F_z > 0) and ends with its rebound (v_z > 0).  A rebounded striker is
        parked (held still above its cell); once every striker is parked, the
        next impact starts: in an ordinary scene (one cell) when every particle
        is at rest, in a campaign (one cell per test) at once, on the survivors
        put back where they started (:meth:`_next_campaign_impact`), until each
        test has had its impacts or broken.
        """
        st, stop = self.state, self.scene.stop
        if self.built.striker_handle is None:
            if stop.until_rest and self.sim.step_count > 0 and self._particles_at_rest():
                return "everything at rest"
            return None
        impacts = self.built.impacts
        if st.striker_parked:
            if self.built.grid is not None:
                if st.impacts_done < impacts and not self._next_campaign_impact():
                    st.impacts_done = impacts
                    return f"every striker rebounded ({impacts} impact(s) per test, or until broken)"
                return None
            if st.impacts_done < impacts and self._particles_at_rest():
                self._launch_strikers()
            elif st.impacts_done >= impacts and stop.until_rest and self._particles_at_rest():
                return f"striker rebounded {st.impacts_done} time(s) and everything is at rest"
            return None
        state = self.built.strikers.state(self.sim)
        cells = self.built.strikers.cells
        occupied = self.sim.particles_per_cell(cells) > 0
        rebounded = []
        for c in range(cells):
            if st.cell_parked[c]:
                continue
            if state["force"][c] > 0.0:
                st.cell_in_impact[c] = True
            # the impact ends with the rebound, or when nothing is left under the striker: its cell
            # has no particle (all fines) or its face reached the anvil (z = 0)
            elif (st.cell_in_impact[c] and state["velocity"][c] > 0.0) or not occupied[c] or state["z"][c] <= 0.0:
                st.cell_in_impact[c] = False
                st.cell_impacts[c] += 1
                rebounded.append(c)
        if not rebounded:
            return None
        st.impacts_done = self._impacts_done()
        if st.impacts_done >= impacts and stop.until_striker_rebound and len(st.cell_impacts) == 1:
            return f"striker rebounded ({st.impacts_done} impact(s))"
        for c in rebounded:
            st.cell_parked[c] = True
        if st.impacts_done >= impacts and stop.until_striker_rebound and all(st.cell_parked):
            return f"every striker rebounded ({st.impacts_done} impact(s) per test)"
        particles = self.sim.particles()
        diameter = float(np.min(2 * particles["radius"]))
        self.built.park_striker(rebounded, PARK_DIAMETERS * diameter, particles)
        return None

    # -- loop ----------------------------------------------------------------
    def run(self, progress: bool = True, interrupt_at_time: float | None = None,
            interrupt: "_Interrupt | None" = None) -> RunResult:
        """Run to the end; ``interrupt_at_time`` behaves as a Ctrl-C at that time (for tests).

        ``interrupt``: the signal flag, when the caller installed it before the build (a
        Ctrl-C during compilation then stops the run at its first check); else one is
        installed here.  The outcome goes to ``status.json`` (:mod:`breakdem.output.run_folder`).
        An error while stepping or writing stops the run with :class:`RunFailed`; the
        folder keeps its last good checkpoint, and the engine state at the failure is saved
        beside it.
        """
        with contextlib.ExitStack() as stack:
            if interrupt is None:
                interrupt = stack.enter_context(_Interrupt())
            try:
                result = self._loop(progress, interrupt_at_time, interrupt)
            except Exception as exc:    # (a second Ctrl-C, KeyboardInterrupt, is not caught:
                raise self._failed(exc) from exc   # the folder stays resumable from its checkpoint)
        result.stop_signal = interrupt.signal if result.interrupted else None
        write_status(self.output.directory, INTERRUPTED if result.interrupted else COMPLETE,
                     time_s=result.time, steps=result.steps, stop_reason=result.stop_reason,
                     impacts=result.impacts, checkpoint=CHECKPOINT)
        return result

    def _failed(self, exc: Exception) -> "RunFailed":
        """Record a failed run (status.json first, then the state at the failure) and return the
        error to raise; nothing here may hide the original error."""
        directory = self.output.directory
        resumable = (directory / CHECKPOINT).is_file()
        error = f"{type(exc).__name__}: {exc}"
        scene_caused = isinstance(exc, SimulationUnstable)
        if scene_caused:
            error += SCENE_ADVICE
        status = dict(time_s=self.sim.time, steps=self.sim.step_count, error=error,
                      traceback="".join(traceback.format_exception(exc)),
                      checkpoint=CHECKPOINT if resumable else None)
        with contextlib.suppress(Exception):
            write_status(directory, FAILED, **status)
        with contextlib.suppress(Exception):   # the series list every snapshot written
            self.output.flush()
        with contextlib.suppress(Exception):   # the state may be what failed: best effort

            checkpoint.save(directory / FAILURE_STATE, self.sim, breakage=self.built.breakage,
                            record={"loop": asdict(self.state), "time": self.sim.time,
                                    "step_count": self.sim.step_count})
            write_status(directory, FAILED, **status, failure_state=FAILURE_STATE)
        return RunFailed(directory, error, self.sim.time, resumable and not scene_caused)

    def _loop(self, progress, interrupt_at_time, interrupt) -> RunResult:
        sim, st = self.sim, self.state
        snap_dt, table_dt, ckpt_dt = self._intervals()
        settle = self._settle_time()
        if st.phase == "start":
            if settle <= 0.0 and self._has_strikers():
                self._launch_strikers()
            st.phase = "settle" if settle > 0.0 else "main"
            self.snapshot()
            st.last_snapshot_time = sim.time
            self.table_row()
            self.output.ensure_tables()
            st.next_snapshot, st.next_table = snap_dt, table_dt
            st.next_checkpoint = ckpt_dt
            self.checkpoint()       # the start state: a run stopped or failed early resumes from it
        wall_interval = self.scene.output.checkpoint_wall_interval
        last_checkpoint_wall = wallclock.monotonic()
        bar = _Progress(progress, self.end_time)
        reason = None
        interrupted = False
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
                if self._has_strikers():
                    self._launch_strikers()
            if sim.time >= st.next_table - half:
                self.table_row()
                st.next_table += table_dt
            if sim.num_particles == 0:
                reason = "no particle left: every one broke into unresolved fines"
            elif st.phase == "main":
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
            # wall-clock checkpoints come at the end of a chunk the schedule made anyway, so they do
            # not change the chunks: a run steps the same with or without them
            wall_due = wall_interval > 0 and wallclock.monotonic() - last_checkpoint_wall >= wall_interval
            if sim.time >= st.next_checkpoint - half or interrupted or (wall_due and reason is None):
                # the schedule moves on before it is saved: a run resumed from this checkpoint
                # steps in the same chunks as the uninterrupted run (sim.time sums the chunks)
                while st.next_checkpoint <= sim.time + half:
                    st.next_checkpoint += ckpt_dt
                self.checkpoint()
                last_checkpoint_wall = wallclock.monotonic()
            bar.update(sim, st.events)
        self.snapshot()
        if not interrupted:
            self.table_row()
        self._write_feed_outcomes()
        self.output.make_durable()
        bar.update(sim, st.events, final=True)
        return RunResult(self.output.directory, sim.time, sim.step_count, reason, interrupted,
                         st.impacts_done)


class RunFailed(RuntimeError):
    """A run stopped on an error; its folder's status.json says why (``error``, ``traceback``).

    ``resumable``: the error did not come from the scene, so once its cause is removed (disk
    space, memory, a device) ``--resume`` continues from the last checkpoint; an error the
    scene causes would come back on resume: the scene must change and the run start again.
    """

    def __init__(self, directory, error: str, time: float, resumable: bool):
        self.directory, self.error, self.time, self.resumable = pathlib.Path(directory), error, time, resumable
        then = (f"`breakdem run --resume {self.directory}` continues from the last checkpoint "
                "once the cause is removed" if resumable else
                "change the scene and start the run again (--overwrite replaces this one)")
        super().__init__(f"the run failed at t = {time:.6g} s: {error}\n"
                         f"  details: {self.directory / STATUS}; {then}")


def _output_directory(scene, out) -> pathlib.Path:
    if out is not None:
        return pathlib.Path(out)
    if scene.output.directory:
        return pathlib.Path(scene.output.directory)
    return pathlib.Path("runs") / scene.name


def _print_references(progress: bool) -> None:
    if progress:
        sys.stderr.write("breakdem: " + "; ".join(REFERENCES[k] for k in ("contact", "drop_weight")) + "\n")


def run_scene(path, out=None, arch=None, overrides=(), small=False, progress=True,
              interrupt_at_time=None, overwrite=False) -> RunResult:
    """Load, build and run a scene file; write its output folder (see breakdem.output.writer).

    The folder must be absent or empty, or hold a run and ``overwrite`` be set (it is
    then cleared): a new run never mixes its files with another's.
    """
    scene = load_scene(path, overrides, small=small)
    return run_loaded_scene(scene, pathlib.Path(path).resolve().parent, out=out, arch=arch,
                            progress=progress, interrupt_at_time=interrupt_at_time, overwrite=overwrite)


def run_loaded_scene(scene, scene_dir, out=None, arch=None, progress=True, interrupt_at_time=None,
                     overwrite=False):
    directory = _output_directory(scene, out)
    try:
        check_new_run_folder(directory, overwrite=overwrite)   # refused before the build ...
    except FolderNotFree as exc:
        raise RunSetupError(str(exc)) from exc
    with _Interrupt() as interrupt:
        built = build_simulation(scene, arch=arch)

        interrupt.stop_if_requested()       # a Ctrl-C while it compiled: the folder stays as it was
        with RunLock(directory):            # held from the clear to the end of the run
            try:
                prepare_new_run_folder(directory, overwrite=overwrite)  # ... cleared once built
            except FolderNotFree as exc:
                raise RunSetupError(str(exc)) from exc
            output = RunOutput(directory, sieves_m=_sieves(scene, built), vtk_enabled=scene.output.vtk,
                               pvd_rewrite_interval_s=PVD_REWRITE_INTERVAL_S)
            record = run_record(scene, backend=arch or scene.simulation.backend,
                                taichi_arch=backend.taichi_arch_name(), precision=scene.simulation.precision,
                                seed=scene.simulation.seed,
                                extra={"scene_dir": str(pathlib.Path(scene_dir).resolve()),
                                       "arch_argument": arch})
            output.write_run_json(record)
            write_status(directory, RUNNING, time_s=0.0, steps=0)
            _print_references(progress)
            return Runner(built, output).run(progress=progress, interrupt_at_time=interrupt_at_time,
                                             interrupt=interrupt)


def _sieves(scene, built) -> tuple:
    if scene.output.sieves:
        return scene.output.sieves
    if len(built.placed) == 0:
        return ()
    top = 2 * float(np.max(built.placed.radius))
    # a root-2 series from the first sieve above the largest particle down to 1/32 of it
    return tuple(top * math.sqrt(2) * 2 ** (-k / 2) for k in range(12))


def resume_run(directory, progress=True, interrupt_at_time=None) -> RunResult:
    """Continue the run in ``directory`` from its last checkpoint.

    The checkpoint holds the engine, the breakage state (when the scene has
    breakage) and the loop state of one moment; the output folder is cut
    back to that moment (tables and series: rows after the checkpoint time;
    snapshot series and tables: after the last scheduled snapshot, which
    drops the extra snapshot an interrupted run writes as it stops), and the
    temporary files of a killed writer are removed, so the finished folder
    equals that of an uninterrupted run (CPU, same seed).  A complete run
    (status.json) is left untouched: the result says so (``already_complete``).
    """

    directory = pathlib.Path(directory)
    if not directory.is_dir():
        raise RunSetupError(f"--resume {directory}: no such folder")
    with _Interrupt() as interrupt, RunLock(directory):     # the lock before anything is read
        status = read_status(directory)
        if status is not None and status["state"] == COMPLETE:
            return RunResult(directory, float(status.get("time_s", math.nan)), int(status.get("steps", 0)),
                             str(status.get("stop_reason")), False, int(status.get("impacts", 0)),
                             already_complete=True)
        try:
            record = json.loads((directory / "run.json").read_text())
            arrays = checkpoint.read(directory / CHECKPOINT)
        except FileNotFoundError as exc:
            raise RunSetupError(f"{directory} has no checkpoint to resume from ({exc.filename} missing; "
                                "the run stopped before its first one: start it again with --overwrite)"
                                ) from exc
        saved = checkpoint.read_record(arrays)
        if saved is None:           # a checkpoint written without the loop state inside it
            saved = json.loads((directory / RUN_STATE).read_text())

        scene = scene_from_dict(scene_from_jsonable(record["scene"]), record["scene_file"],
                                pathlib.Path(record["scene_dir"]))
        built = build_simulation(scene, arch=record.get("arch_argument"))
        interrupt.stop_if_requested()
        if saved["striker_launched"]:
            built.launch_striker()      # (the bodies, to be overwritten with the saved state)
        try:
            checkpoint.load_into(built.sim, directory / CHECKPOINT, breakage=built.breakage, arrays=arrays)
        except ValueError as exc:
            raise RunSetupError(str(exc)) from exc
        remove_temporary_files(directory)
        (directory / FAILURE_STATE).unlink(missing_ok=True)   # of a failure this resume goes past
        state = LoopState(**saved["loop"])
        interval = scene.output.checkpoint_interval
        while interval > 0 and state.next_checkpoint <= saved["time"] + 0.5 * built.sim.dt:
            state.next_checkpoint += interval   # (a checkpoint saved before its schedule moved on)
        output = RunOutput(directory, sieves_m=_sieves(scene, built), resume_time=saved["time"],
                           snapshot_resume_time=state.last_snapshot_time, vtk_enabled=scene.output.vtk,
                           pvd_rewrite_interval_s=PVD_REWRITE_INTERVAL_S)
        write_status(directory, RUNNING, time_s=built.sim.time, steps=built.sim.step_count,
                     resumed_from=saved["time"])
        _print_references(progress)
        runner = Runner(built, output, state)
        runner._last_snapshot_time = state.last_snapshot_time
        return runner.run(progress=progress, interrupt_at_time=interrupt_at_time, interrupt=interrupt)
