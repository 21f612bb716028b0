"""Every bundled scene runs headless (small form) and writes VTK, .pvd, CSV and run.json;
Ctrl-C stops cleanly; interrupt-and-resume gives the uninterrupted result; a bad scene runs nothing."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time

import meshio
import numpy as np
import pytest

from breakdem.output import read_pvd
from breakdem.scene import load_scene
from breakdem.scene.placement import place_particles
from support.paths import REPO

ROOT = REPO
SCENES = sorted((ROOT / "scenes").glob("*.toml"))
ARRAYS = {"radius_m", "diameter_m", "velocity_m_s", "angular_velocity_rad_s", "fracture_energy_J_kg",
          "damage", "generation", "parent_id", "family", "material", "id"}
# `breakdem run ...` as a user types it (python -c keeps it independent of the PATH)
CLI = "import sys; from breakdem.cli import main; sys.exit(main(['run'] + sys.argv[1:]))"
# In-process runs use the session's backend and precision (re-initialising Taichi with others
# would invalidate the fields of other tests): the ti_arch fixture's, BREAKDEM_TEST_PRECISION's.
PRECISION = os.environ.get("BREAKDEM_TEST_PRECISION", "f64")
SESSION = [f'simulation.precision="{PRECISION}"']
# On a GPU backend (CI: Vulkan on Mesa's software driver, minutes per scene) the runner is run
# on the scene without breakage and on the drop weight, whose small form breaks: the kernels of
# the other scenes (beds, targets, repeated impacts) are tested on every backend by the engine
# and breakage tests
GPU_SCENES = ("hertz_two_spheres", "drop_weight_single")
GPU_SKIP = "the runner on a GPU backend is tested with the scenes of GPU_SCENES"


def _rows(path):
    with open(path) as handle:
        return list(csv.DictReader(handle))




@pytest.mark.taichi
@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_bundled_scene_runs_and_writes_its_output(path, tmp_path, ti_arch):
    from breakdem.run.runner import run_scene

    if ti_arch != "cpu" and path.stem not in GPU_SCENES:
        pytest.skip(GPU_SKIP)

    result = run_scene(path, out=tmp_path, arch=ti_arch, small=True, progress=False, overrides=SESSION)
    scene = load_scene(path, small=True)
    assert not result.interrupted and result.steps > 0
    entries = read_pvd(tmp_path / "particles.pvd")
    times = [t for t, _ in entries]
    assert len(entries) >= 2 and times == sorted(times) and times[0] == 0.0
    assert times[-1] == pytest.approx(result.time, rel=1e-12)
    count = len(place_particles(scene))
    events = _rows(tmp_path / "breakage_events.csv")
    assert scene.breakage.enabled or not events
    if scene.breakage.enabled:
        # every breakage scene's small form breaks something (its [small] comment says what), so
        # CI covers the replacement; resolved + fines stay the initial mass to round-off
        assert events, f"{path.stem}: the small form broke nothing"
        assert_mass_conserved(tmp_path, body_fines=True)
    for t, name in entries:
        mesh = meshio.read(tmp_path / name)
        assert ARRAYS <= set(mesh.point_data)
        # each body-breakage event replaces one particle by its resolved progeny
        assert len(mesh.points) == count + sum(int(e["progeny_count"]) - 1 for e in events
                                               if float(e["time_s"]) <= t)
        np.testing.assert_array_equal(mesh.point_data["diameter_m"], 2 * mesh.point_data["radius_m"])
    if scene.geometry:
        assert read_pvd(tmp_path / "walls.pvd") or scene.striker() is not None
    if scene.striker() is not None:
        rows = _rows(tmp_path / "striker.csv")
        assert len(rows) >= 2 and float(rows[0]["velocity_z_m_s"]) < 0.0      # starts moving down
        assert read_pvd(tmp_path / "striker.pvd")
    energy = _rows(tmp_path / "energy.csv")
    assert len(energy) >= 2 and "kinetic_translational_J" in energy[0]
    assert (tmp_path / "breakage_events.csv").read_text().startswith("time_s,particle_id")
    sizes = _rows(tmp_path / "size_distribution.csv")
    assert sizes and all(0.0 <= float(v) <= 1.0 for k, v in sizes[0].items() if k != "time_s")
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["seed"] == scene.simulation.seed and record["precision"] == PRECISION
    assert {"breakdem", "taichi", "numpy", "meshio"} <= set(record["versions"])
    assert record["scene"]["scene"]["name"] == scene.name and record["references"]
    assert not list(tmp_path.rglob(".*.tmp*"))      # every file renamed into place
    if path.stem == "hertz_two_spheres":
        _check_elastic_rebound(tmp_path)


def _check_elastic_rebound(run_dir):
    """Chung & Ooi test 1 as a scene: e = 1 (no damping), so each sphere leaves at 10 m/s reversed.
    Velocity Verlet conserves the energy of an elastic contact to O(dt²): with dt_safety 0.05 the
    rebound speed is within 1e-3 relative (the engine's own tests bound the drift more tightly)."""
    last = meshio.read(run_dir / read_pvd(run_dir / "particles.pvd")[-1][1])
    order = np.argsort(last.points[:, 0])
    vx = last.point_data["velocity_m_s"][order, 0]
    assert vx == pytest.approx([-10.0, 10.0], rel=1e-3)


@pytest.mark.taichi
def test_drop_weight_speed_at_impact_is_the_free_fall_speed(tmp_path, ti_arch):
    """The striker starts just above the particle and arrives with sqrt(2 g h) (Eq. 2)."""
    from breakdem.run.runner import run_scene

    if ti_arch != "cpu":
        pytest.skip(GPU_SKIP + " (gravity on every backend: tests/engine/test_dem_energy.py, tests/engine/test_drop_weight_mesh.py)")

    run_scene(ROOT / "scenes" / "drop_weight_single.toml", out=tmp_path, small=True, progress=False,
              arch=ti_arch,
              overrides=["stop.max_duration_s=1e-4", "output.table_interval_s=0"] + SESSION)
    rows = _rows(tmp_path / "striker.csv")
    scene = load_scene(ROOT / "scenes" / "drop_weight_single.toml")
    placed = place_particles(scene)
    mp = float(placed.mass({"granulite": 2700.0, "steel": 7850.0})[0])
    h = scene.striker().impact_energy * mp / (5.0 * 9.81)          # Eq. 2
    top = placed.position[0, 2] + placed.radius[0]
    # before contact the striker is in free fall: v² = v0² + 2 g (z0 − z); at the particle top
    # that is 2 g h exactly (the start speed is chosen so); check at the first row (z0) and on the
    # way down to 1e-9 relative (Verlet integrates constant acceleration exactly, round-off only)
    z0, v0 = float(rows[0]["position_z_m"]), float(rows[0]["velocity_z_m_s"])
    assert v0 ** 2 + 2 * 9.81 * (z0 - top) == pytest.approx(2 * 9.81 * h, rel=1e-9)
    for row in rows[1:]:
        if float(row["force_z_N"]) == 0.0:
            z, v = float(row["position_z_m"]), float(row["velocity_z_m_s"])
            assert v ** 2 == pytest.approx(v0 ** 2 + 2 * 9.81 * (z0 - z), rel=1e-9)


CPU_ONLY = "resume determinism and the command line are checked on the CPU (the scenes' backend)"


@pytest.mark.taichi
def test_interrupt_and_resume_matches_the_uninterrupted_run(tmp_path, ti_arch):
    """CPU, fixed seed: a run interrupted at t = 0.4 ms, after the particle broke at
    0.31 ms, and resumed from its folder's checkpoint ends bit-identical to the
    uninterrupted run (same kernels on the same restored engine and breakage state; more
    events across an interruption: tests/run/test_resume_breakage.py)."""
    from breakdem.run.runner import resume_run, run_scene

    if ti_arch != "cpu":
        pytest.skip(CPU_ONLY)
    scene = ROOT / "scenes" / "drop_weight_single.toml"
    whole = run_scene(scene, out=tmp_path / "whole", small=True, progress=False, overrides=SESSION)
    part = run_scene(scene, out=tmp_path / "part", small=True, progress=False, interrupt_at_time=4e-4,
                     overrides=SESSION)
    assert part.interrupted and part.time < whole.time
    # everything the resumed run knows comes from the folder: run.json and the checkpoint
    resumed = resume_run(tmp_path / "part", progress=False)
    assert not resumed.interrupted and resumed.stop_reason == whole.stop_reason
    assert (resumed.steps, resumed.time) == (whole.steps, whole.time)
    events = _rows(tmp_path / "whole" / "breakage_events.csv")
    assert events and float(events[0]["time_s"]) < part.time     # broken before the cut
    for table in ("striker.csv", "energy.csv", "size_distribution.csv", "mass.csv", "breakage_events.csv"):
        assert (tmp_path / "part" / table).read_text() == (tmp_path / "whole" / table).read_text(), table
    a, b = read_pvd(tmp_path / "whole" / "particles.pvd"), read_pvd(tmp_path / "part" / "particles.pvd")
    assert [t for t, _ in a] == [t for t, _ in b]
    last_a = meshio.read(tmp_path / "whole" / a[-1][1])
    last_b = meshio.read(tmp_path / "part" / b[-1][1])
    assert len(last_a.points) == 1 + sum(int(e["progeny_count"]) - 1 for e in events)
    np.testing.assert_array_equal(last_a.points, last_b.points)
    for name, values in last_a.point_data.items():
        np.testing.assert_array_equal(values, last_b.point_data[name], err_msg=name)


@pytest.mark.taichi
def test_ctrl_c_stops_cleanly_and_the_output_is_complete(tmp_path, ti_arch):
    if ti_arch != "cpu":
        pytest.skip(CPU_ONLY)
    out = tmp_path / "run"
    process = subprocess.Popen(
        # SIGINT as a terminal delivers it (an ignored SIGINT, inherited from a shell without job
        # control, stays ignored)
        [sys.executable, "-c", "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); " + CLI,
         str(ROOT / "scenes" / "drop_weight_single.toml"), "--out", str(out),
         "--set", "stop.max_duration_s=1.0", "--set", "stop.until_striker_rebound=false",
         "--set", "stop.until_rest=true", "--set", "output.snapshot_interval_s=2e-5", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:      # wait until the run is stepping (a few snapshots)
        if (out / "particles.pvd").is_file() and len(read_pvd(out / "particles.pvd")) >= 3:
            break
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 130, stderr[-2000:]
    assert "breakdem run --resume" in stderr
    entries = read_pvd(out / "particles.pvd")
    for _, name in entries:                 # every listed snapshot is complete (1 particle or fragments)
        mesh = meshio.read(out / name)
        assert len(mesh.points) >= 1 and ARRAYS <= set(mesh.point_data)
    for table in ("striker.csv", "energy.csv"):
        assert (out / table).read_text().endswith("\n")
    assert (out / "checkpoints" / "checkpoint.npz").is_file()
    assert not list(out.rglob(".*.tmp*"))


def test_a_bad_scene_runs_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "scenes" / "drop_weight_single.toml").read_text().replace(
        "radius_m = 0.01445", "radius_m = -0.01445"))
    code = ("import sys; from breakdem.cli import main; rc = main(['run'] + sys.argv[1:]); "
            "assert 'taichi' not in sys.modules, 'taichi was imported'; sys.exit(rc)")
    result = subprocess.run([sys.executable, "-c", code, str(bad), "--out", str(tmp_path / "out")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert "bad.toml: particles[0].radius_m: expected a number > 0 [m], got -0.01445" in result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.taichi
def test_breakage_on_runs_the_tavares_model_in_the_dem(tmp_path, ti_arch):
    """The bundled drop weight has breakage on (γ = 3.5 assumed in the scene): the run goes
    through breakdem.breakage.coupling; at 200 J/kg, seed 1, the particle breaks during the impact
    (a logged event with eEk ≥ E, its fragments in the last snapshot, fines in the size
    distribution).  At 36 J/kg it does not (P = 8.6 %, Eq. 7): the striker rebounds, the
    surface-breakage fines (Eqs. 15, 19) appear."""
    from breakdem.run.runner import run_scene
    from breakdem.scene import SceneError

    if ti_arch != "cpu":
        pytest.skip(GPU_SKIP + " (breakage kernels on every backend: tests/breakage/test_breakage_*.py)")

    scene = ROOT / "scenes" / "drop_weight_single.toml"
    with pytest.raises(SceneError, match="gamma"):     # the library row has no γ (Eq. 12): refused
        run_scene(scene, out=tmp_path / "a", small=True, overrides=SESSION + ["materials[0].breakage={}"],
                  progress=False)
    assert not (tmp_path / "a").exists()
    broken = run_scene(scene, out=tmp_path / "b", small=True, progress=False, overrides=SESSION)
    events = _rows(broken.directory / "breakage_events.csv")
    first = events[0]
    assert (first["outcome"], first["particle_id"], first["generation"]) == ("body_breakage", "0", "0")
    assert float(first["specific_energy_J_kg"]) >= float(first["fracture_energy_J_kg"])
    assert 1e-4 < float(first["time_s"]) < 6e-4          # during the impact (contact from ~0.1 ms)
    last = meshio.read(broken.directory / read_pvd(broken.directory / "particles.pvd")[-1][1])
    assert len(last.points) == 1 + sum(int(e["progeny_count"]) - 1 for e in events)
    assert 0 not in set(last.point_data["id"]) and min(last.point_data["generation"]) >= 1
    sizes = _rows(broken.directory / "size_distribution.csv")
    finest = list(sizes[0])[-1]
    assert float(sizes[0][finest]) == 0.0 and float(sizes[-1][finest]) > 0.0      # fines
    assert_mass_conserved(broken.directory, body_fines=True)
    # the feed's outcome: the one particle, broken by the event of the log
    (outcome,) = _rows(broken.directory / "feed_outcomes.csv")
    assert (outcome["particle_id"], outcome["outcome"]) == ("0", "body_breakage")
    for key, column in (("time_s", "time_s"), ("specific_energy_J_kg", "last_specific_energy_J_kg"),
                        ("fracture_energy_J_kg", "fracture_energy_J_kg"), ("t10", "t10"),
                        ("progeny_count", "progeny_count")):
        assert float(outcome[column]) == float(first[key]), key
    whole = run_scene(scene, out=tmp_path / "c", small=True, progress=False,
                      overrides=SESSION + ["geometry[1].impact_energy_J_kg=36.0", "stop.max_duration_s=2e-3"])
    assert whole.impacts == 1 and not _rows(whole.directory / "breakage_events.csv")
    # a survivor has its row too: the impact's eEk, the damage it did (Eqs. 11-12), E before and after
    (survivor,) = _rows(whole.directory / "feed_outcomes.csv")
    assert survivor["outcome"] == "unbroken" and int(survivor["stressing_events"]) >= 1
    E, damage = float(survivor["fracture_energy_J_kg"]), float(survivor["damage"])
    assert 0.0 < damage < 1.0 and float(survivor["last_specific_energy_J_kg"]) > 0.0
    assert float(survivor["sampled_fracture_energy_J_kg"]) == pytest.approx(E / (1.0 - damage), rel=1e-12)
    assert float(survivor["surface_mass_lost_kg"]) > 0.0
    sizes = _rows(whole.directory / "size_distribution.csv")
    assert float(sizes[0][finest]) == 0.0 and float(sizes[-1][finest]) > 0.0      # surface breakage
    assert assert_mass_conserved(whole.directory, surface_fines=True)[1] == 0.0     # no body breakage


def test_a_particle_broken_into_fines_only_ends_the_drop_weight(tmp_path, ti_arch):
    """With every fragment below the resolved size the particle leaves only fines: the run ends at
    the break (not at max_duration_s, the striker falling on with nothing under it) and says why."""
    from breakdem.run.runner import run_scene

    if ti_arch != "cpu":
        pytest.skip(GPU_SKIP)
    scene = ROOT / "scenes" / "drop_weight_single.toml"
    result = run_scene(scene, out=tmp_path / "fines", small=True, progress=False,
                       overrides=SESSION + ["breakage.min_resolved_size_mm=100.0", "stop.max_duration_s=0.05"])
    events = _rows(result.directory / "breakage_events.csv")
    assert len(events) == 1 and events[0]["progeny_count"] == "0"
    assert "no particle left" in result.stop_reason, result.stop_reason
    assert result.time - float(events[0]["time_s"]) < 1e-4, (result.time, events[0]["time_s"])
    assert_mass_conserved(result.directory, body_fines=True)


def assert_mass_conserved(directory, body_fines=False, surface_fines=False):
    """mass.csv: resolved + body fines + surface fines stays the initial mass to round-off (the
    total column to 1e-13 relative: a few ulps per fsum over at most hundreds of masses; the
    three columns' sum in every row to 1e-12 of the initial total); the fines named are > 0.
    Returns the last row's (resolved, body fines, surface fines) [kg]."""
    rows = _rows(directory / "mass.csv")
    total = np.array([float(r["total_mass_kg"]) for r in rows])
    parts = np.array([[float(r[k]) for k in ("resolved_mass_kg", "body_fines_mass_kg", "surface_fines_mass_kg")]
                      for r in rows])
    assert len(rows) >= 2 and np.all(np.abs(total / total[0] - 1.0) <= 1e-13), total
    balance = np.array([math.fsum(row) for row in parts]) / total[0] - 1.0
    assert np.all(np.abs(balance) <= 1e-12), balance
    if body_fines:
        assert parts[-1, 1] > 0.0, parts[-1]
    if surface_fines:
        assert parts[-1, 2] > 0.0, parts[-1]
    return parts[-1]


class _ScriptedStrikers:
    """Strikers whose state a test sets (no Taichi): per cell z, v_z and F_z."""

    def __init__(self, cells):
        self.cells = cells
        self.handle = "strikers"
        self.z, self.velocity, self.force = np.ones(cells), np.zeros(cells), np.zeros(cells)

    def state(self, sim):
        return {"z": self.z.copy(), "velocity": self.velocity.copy(), "force": self.force.copy(),
                "kinetic": np.zeros(self.cells)}


def _scripted_runner(scene, cells, impacts):
    """A Runner on scripted striker and particle states: returns (runner, sim, strikers, calls)."""
    from types import SimpleNamespace

    from breakdem.run.runner import LoopState, Runner

    calls = []
    sim = SimpleNamespace(time=0.0, step_count=1, dt=1e-5, particle_speed=1.0)
    sim.particles = lambda: {"velocity": np.tile([0.0, 0.0, sim.particle_speed], (cells, 1)),
                             "radius": np.full(cells, 0.01), "cell": np.arange(cells)}
    sim.particles_per_cell = lambda count: np.bincount(sim.particles()["cell"], minlength=count)[:count]
    strikers = _ScriptedStrikers(cells)
    built = SimpleNamespace(sim=sim, scene=scene, strikers=strikers, striker_handle="strikers", impacts=impacts,
                            grid=None,
                            launch_striker=lambda cells=None: calls.append(("launch", sim.time)),
                            park_striker=lambda which, height, particles=None: calls.append(
                                ("park", sim.time, list(which))))
    runner = Runner(built, output=None, state=LoopState(phase="main"))
    runner._launch_strikers()
    return runner, sim, strikers, calls


def test_repeated_impact_control_parks_and_relaunches_the_striker():
    """The run-loop logic of repeated impacts on scripted striker/particle states (no Taichi):
    impact (force up) -> rebound (moving up, no force) -> parked -> particles at rest for the rest
    window -> relaunched; after the last rebound the run stops."""
    scene = load_scene(ROOT / "scenes" / "repeated_impacts.toml",
                       overrides=["geometry[1].impacts=2", "stop.until_rest=false",
                                  "stop.until_striker_rebound=true", "output.table_interval_s=1e-3"])
    runner, sim, strikers, calls = _scripted_runner(scene, cells=1, impacts=2)

    def at(t, force, velocity, speed=1.0):
        sim.time, sim.particle_speed = t, speed
        strikers.force[:], strikers.velocity[:] = force, velocity
        return runner._watch_striker()

    assert at(0.001, 0.0, -0.8) is None                  # falling, no contact
    assert at(0.002, 500.0, -0.5) is None and runner.state.cell_in_impact == [True]
    assert at(0.003, 10.0, 0.3) is None                   # moving up but still in contact
    assert at(0.004, 0.0, 0.6) is None and calls[1:] == [("park", 0.004, [0])]
    assert at(0.005, 0.0, 0.0, speed=0.5) is None          # particle still moving: wait
    # the rest window: the longer of 8 v_rest / g (8.2 ms) and 5 table intervals (5 ms)
    window = max(8 * scene.stop.rest_speed / 9.81, 5 * 1e-3)
    assert at(0.006, 0.0, 0.0, speed=1e-3) is None         # slow from now on ...
    assert at(0.006 + 0.5 * window, 0.0, 0.0, speed=1e-3) is None and len(calls) == 2
    assert at(0.006 + window, 0.0, 0.0, speed=1e-3) is None   # ... for the whole window: launch
    assert calls[-1] == ("launch", 0.006 + window) and not runner.state.striker_parked
    assert runner.state.launch_times == [0.0, 0.006 + window]
    assert at(0.02, 400.0, -0.4) is None
    assert at(0.021, 0.0, 0.5) == "striker rebounded (2 impact(s))"


def test_campaign_strikers_rebound_one_by_one_and_the_run_stops_after_the_last():
    """Per-cell impacts (no Taichi): each striker is parked at its own rebound; the run stops when
    every one has rebounded; a striker with nothing under it (face at the anvil) counts as done."""
    scene = load_scene(ROOT / "scenes" / "drop_weight_campaign.toml", small=True)
    runner, sim, strikers, calls = _scripted_runner(scene, cells=3, impacts=1)

    def at(t, force, velocity, z=(1.0, 1.0, 1.0)):
        sim.time = t
        strikers.force[:], strikers.velocity[:], strikers.z[:] = force, velocity, z
        return runner._watch_striker()

    assert at(0.001, [0, 0, 0], [-1, -1, -1]) is None
    assert at(0.002, [50, 60, 70], [-0.5, -0.5, -0.5]) is None
    assert at(0.003, [0, 10, 0], [0.2, 0.1, -0.3]) is None and calls[1:] == [("park", 0.003, [0])]
    assert runner.state.cell_impacts == [1, 0, 0] and runner.state.impacts_done == 0
    assert at(0.004, [0, 0, 0], [0.2, 0.3, -0.5]) is None and calls[-1] == ("park", 0.004, [1])
    # the third striker's particle is gone from under it: its face reaches the anvil
    assert at(0.005, [0, 0, 0], [0.2, 0.3, -0.6], z=(1.0, 1.0, 0.0)) == \
        "every striker rebounded (1 impact(s) per test)"
    assert runner.state.cell_impacts == [1, 1, 1]
