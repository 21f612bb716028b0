"""The "settle" benchmark (benchmarks/settle/SPEC.md): breakdem against LIGGGHTS, side by side.

A box of N = nside³ frictional spheres falls from a jittered lattice (SPEC §1-4).
Two timed windows of 4000 steps (dt = 5e-6 s):

- phase **early**: steps 1-4000 from the initial lattice (SPEC §5);
- phase **dense**: 30000 untimed settling steps, then steps 30001-34000 (SPEC §7).

For every configuration (code x threads/ranks x N x phase) and repeat, runs are
interleaved (repeat -> N -> phase -> code) so that machine noise hits all
configurations alike.  Each run is its own process:

- breakdem: ``bench_settle.py worker`` (f64; the cpu backend with
  ``BREAKDEM_CPU_THREADS`` threads under the ``active`` CPU wait policy unless
  ``--cpu-wait passive``, breakdem/engine/cpu_wait.py: idle cores kept awake between
  the step kernels, the resource use of LIGGGHTS' MPI ranks, which busy-poll;
  or with ``--arch gpu`` / ``cuda`` / ``vulkan`` one GPU, the same kernels,
  breakdem alone: ``--codes breakdem``, as ``benchmarks/gpu_settle.sh`` runs it).
  Compilation is done first on a throwaway simulation of the same size, which
  is then dropped; its containers go back to the engine's pool
  (``kernels/field_group.py``) and the measured simulation reuses them with
  their compiled kernels, starting from the exact SPEC §3 state.  The timed
  window is one continuous stretch of 4000 steps, called as 4 x
  ``sim.step(1000)`` with the end-state figures read after each (as LIGGGHTS'
  thermo output, which its loop time also includes).  A dense run also times
  its steps 1-4000 (an extra early sample, same definition).
- LIGGGHTS: ``benchmarks/settle/liggghts/run.sh`` (with ``in.settle``,
  ``gen_init.py``, ``parse.py``), one run per call; its figures are read from
  the ``results.json`` that ``run.sh`` writes into our output folder.  The
  per-1000-step series is checked against the LIGGGHTS reference runs in
  ``benchmarks/results_liggghts_settle.json``.

Per run: loop time, particle-steps/s, CPU used by other processes during the
timed window (/proc/stat busy jiffies minus the run's own CPU time), steal,
end-state figures and the per-1000-step series, checked against the
acceptance bands of SPEC §5 (early) and §7.4 (dense).

    python benchmarks/bench_settle.py --quick                     # N = 8000, early, 1 repeat (~1 min)
    python benchmarks/bench_settle.py --sizes 20 40 --phases early dense --repeats 3 --dense-repeats 1
    python benchmarks/bench_settle.py --report-only --out runs/settle   # rewrite json/md from the run records
    python benchmarks/bench_settle.py --arch cuda --codes breakdem --sizes 40 --repeats 1 \
        --early-only-sizes 80 160 --results benchmarks/results_settle_gpu   # on a GPU

Output: ``benchmarks/results_settle.json`` and ``benchmarks/results_settle.md``
(``--results`` to change the stem); run records and logs under ``--out``.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
LIGGGHTS_DIR = os.path.join(HERE, "settle", "liggghts")
LIGGGHTS_REFERENCE = os.path.join(HERE, "results_liggghts_settle.json")   # the SPEC's reference runs

# ---------------------------------------------------------------------------
# the scene (SPEC §1-4), SI units
# ---------------------------------------------------------------------------
RADIUS = 1.0e-3            # m
DENSITY = 2650.0           # kg/m³
YOUNG_MODULUS = 5.0e7      # Pa
POISSON_RATIO = 0.25
RESTITUTION = 0.5
FRICTION = 0.5
SPACING = 2.1e-3           # lattice spacing a = 2.1 r [m]
JITTER = 5.0e-5            # jitter half-amplitude J = 0.05 r [m]
SEED = 20240601            # splitmix64 seed (SPEC §3)
DT = 5.0e-6                # s
SKIN = 2.0e-4              # Verlet skin 0.2 r [m], the LIGGGHTS value (SPEC §4)
GRAVITY = 9.81             # m/s², along −z
MASS = 4.0 / 3.0 * math.pi * RADIUS ** 3 * DENSITY
INERTIA = 0.4 * MASS * RADIUS ** 2
TIMED_STEPS = 4000
SETTLE_STEPS = 30000
DIAGNOSTIC_INTERVAL = 1000

# SPEC §3 checks of the initial state
PARTICLE0 = (0.0010025503484179569, 0.0010634088447530527, 0.0010008307466682792)
LATTICE_SUMS = {20: (1.679984405105e+02, 1.680016970101e+02, 1.679964477831e+02),
                40: (2.688009070685e+03, 2.688007480276e+03, 2.688001775968e+03),
                60: (1.360801744782e+04, 1.360799628312e+04, 1.360799508249e+04)}

# SPEC §5: LIGGGHTS at step 4000 (early); SPEC §7.4: 1-rank LIGGGHTS at step 34000 (dense)
EARLY_REFERENCE = {
    8000: dict(contacts_per_particle=1.89325, wall_contacts=564, com_z=0.0198766864, ke=2.956155e-4, ke_rot=2.889e-5),
    64000: dict(contacts_per_particle=0.91809, wall_contacts=1833, com_z=0.0404542765, ke=8.095128e-3,
                ke_rot=1.215e-4),
    216000: dict(contacts_per_particle=0.61387, wall_contacts=3774, com_z=0.0613156656, ke=3.358429e-2,
                 ke_rot=2.751e-4),
}
DENSE_REFERENCE = {
    8000: dict(contacts_per_particle=4.34350, wall_contacts=1232, com_z=0.0170645658, ke=7.231e-8, ke_rot=1.001e-7,
               peak_ke=7.23e-4, ke_20000=1.2e-6),
    64000: dict(contacts_per_particle=4.53528, wall_contacts=4986, com_z=0.0334164972, ke=2.743e-7, ke_rot=4.675e-7,
                peak_ke=2.27e-2, ke_20000=1.0e-5),
}
ARCHS = ("cpu", "gpu", "cuda", "vulkan")  # breakdem's backend names a breakdem run takes (--arch)
# Taichi's names of the CPU archs, and "cpu", which older run records carry
CPU_ARCHS = ("x64", "arm64", "cpu")
FIGURES = ("contacts_per_particle", "wall_contacts", "com_z", "ke", "ke_rot")


def box_edge(nside):
    """Box edge L = nside·a [m], in double precision (SPEC §3)."""
    return nside * SPACING


def splitmix64_uniform(q):
    """u(q) = (splitmix64_q >> 11)·2⁻⁵³ ∈ [0, 1) for output numbers q of splitmix64 seeded with SEED (SPEC §3)."""
    q = np.asarray(q, dtype=np.uint64)
    with np.errstate(over="ignore"):   # the generator works modulo 2⁶⁴ by design
        z = np.uint64(SEED) + (q + np.uint64(1)) * np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def lattice_positions(nside):
    """Initial centres (N, 3) [m], row p = i + nside·(j + nside·k), i (x) fastest (SPEC §3)."""
    if not (isinstance(nside, (int, np.integer)) and nside >= 1):
        raise ValueError(f"nside must be an integer >= 1, got {nside!r}")
    p = np.arange(nside ** 3, dtype=np.int64)
    ijk = np.stack([p % nside, (p // nside) % nside, p // (nside * nside)], axis=1)
    u = splitmix64_uniform(np.stack([3 * p, 3 * p + 1, 3 * p + 2], axis=1))
    return (ijk + 0.5) * SPACING + JITTER * (2.0 * u - 1.0)


def build_simulation(nside, arch="cpu", precision="f64", **options):
    """The settle scene in a :class:`breakdem.engine.simulation.Simulation` (no step taken yet)."""
    from breakdem.engine.simulation import Simulation

    position = lattice_positions(nside)
    edge = box_edge(nside)
    sim = Simulation(arch=arch, precision=precision, gravity=(0.0, 0.0, -GRAVITY), capacity=len(position), dt=DT,
                     skin=SKIN, **options)
    material = sim.add_material("settle spheres", density=DENSITY, young_modulus=YOUNG_MODULUS,
                                poisson_ratio=POISSON_RATIO)
    sim.set_contact(material, material, restitution=RESTITUTION, friction=FRICTION)
    sim.add_particles(position, RADIUS, material)
    sim.add_box((0.0, 0.0, 0.0), (edge, edge, edge), material)
    return sim


def end_state_figures(sim):
    """SPEC §5 figures of the current state: contacts_per_particle (pairs with |x_i − x_j| ≤ 2r, walls excluded),
    wall_contacts (overlap > 0), com_z [m], ke = Σ ½ m|v|² [J], ke_rot = Σ ½ I|ω|² [J] (full-step velocities)."""
    parts = sim.particles()
    x = parts["position"]
    n = len(x)
    contacts = sim.contacts()   # every pair with overlap > 0 and every wall contact; = the SPEC count up to ties
    is_pair = contacts["j"] >= 0
    v, w = parts["velocity"], parts["angular_velocity"]
    inertia = 0.4 * parts["mass"] * parts["radius"] ** 2
    return {"step": int(sim.step_count),
            "contacts_per_particle": 2.0 * np.count_nonzero(is_pair) / n,
            "wall_contacts": int(np.count_nonzero(~is_pair)),
            "com_z": float(x[:, 2].mean()),
            "ke": float(np.sum(0.5 * parts["mass"] * np.sum(v * v, axis=1))),
            "ke_rot": float(np.sum(0.5 * inertia * np.sum(w * w, axis=1)))}


# ---------------------------------------------------------------------------
# CPU accounting (as liggghts/run.sh): busy = user+nice+system+irq+softirq of all CPUs
# ---------------------------------------------------------------------------
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def _proc_stat():
    with open("/proc/stat") as f:
        fields = f.readline().split()
    values = [int(v) for v in fields[1:]]
    return values[0] + values[1] + values[2] + values[5] + values[6], values[7]


def _own_cpu_s():
    """This process's CPU time [s], with the spinning helpers of the active CPU wait policy (breakdem/engine/cpu_wait.py),
    which are the run's own CPU use like LIGGGHTS' MPI busy-polling."""
    from breakdem.engine import cpu_wait

    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime + cpu_wait.helper_cpu_seconds()


class CpuWindow:
    """Wall time, own CPU, other processes' CPU and steal over a stretch of code."""

    def __enter__(self):
        self._busy, self._steal = _proc_stat()
        self._own = _own_cpu_s()
        self._t = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.wall_s = time.perf_counter() - self._t
        busy, steal = _proc_stat()
        self.own_cpu_s = _own_cpu_s() - self._own
        self.foreign_cpu_s = max(0.0, (busy - self._busy) / CLOCK_TICKS - self.own_cpu_s)
        self.steal_s = (steal - self._steal) / CLOCK_TICKS
        ncpu = os.cpu_count() or 1
        self.foreign_cpu_frac = self.foreign_cpu_s / (ncpu * self.wall_s) if self.wall_s > 0 else None
        return False

    def record(self):
        return {"window_s": round(self.wall_s, 4), "own_cpu_s": round(self.own_cpu_s, 3),
                "foreign_cpu_s": round(self.foreign_cpu_s, 3),
                "foreign_cpu_frac": None if self.foreign_cpu_frac is None else round(self.foreign_cpu_frac, 4),
                "steal_s": round(self.steal_s, 3)}


# ---------------------------------------------------------------------------
# breakdem worker (one process per run: the thread count is fixed at Taichi's init)
# ---------------------------------------------------------------------------
def timed_window(sim, steps=TIMED_STEPS, interval=DIAGNOSTIC_INTERVAL):
    """Step ``steps`` steps in chunks of ``interval`` with the figures after each; time all of it.

    Returns (record, thermo rows).  ``loop_time_s`` includes the diagnostics
    (as LIGGGHTS' loop time includes its thermo output); ``diagnostics_s`` is their share.
    """
    rows, diagnostics = [], 0.0
    rebuilds0 = sim.rebuild_count
    list_capacity0 = int(sim.L.list_capacity)
    with CpuWindow() as window:
        done = 0
        while done < steps:
            chunk = min(interval, steps - done)
            sim.step(chunk)
            done += chunk
            t = time.perf_counter()
            rows.append(end_state_figures(sim))
            diagnostics += time.perf_counter() - t
    n = sim.num_particles
    record = {"loop_time_s": window.wall_s, "diagnostics_s": diagnostics, "steps": steps,
              "first_step": rows[-1]["step"] - steps, "last_step": rows[-1]["step"],
              "particle_steps_per_s": n * steps / window.wall_s, "rebuilds": sim.rebuild_count - rebuilds0,
              # a grown Verlet list means new containers, i.e. kernels compiled inside the window
              "list_grew_in_window": int(sim.L.list_capacity) != list_capacity0,
              "timed_window": window.record()}
    return record, rows


def untimed_steps(sim, steps, interval=DIAGNOSTIC_INTERVAL):
    """Step ``steps`` steps with the figures every ``interval`` (wall time measured, not a benchmark figure)."""
    rows = []
    t = time.perf_counter()
    done = 0
    while done < steps:
        chunk = min(interval, steps - done)
        sim.step(chunk)
        done += chunk
        rows.append(end_state_figures(sim))
    return time.perf_counter() - t, rows


def warm_up(nside, steps=20, arch="cpu", precision="f64"):
    """Compile every kernel the run uses on a throwaway simulation of the same size, then drop it.

    Its containers return to the engine's pool, so the measured simulation
    (built afterwards, from the initial state) reuses them and their kernels.
    """
    sim = build_simulation(nside, arch, precision)
    sim.dt                          # the set-up kernels
    end_state_figures(sim)
    sim.step(steps)
    sim.step(steps)                 # a second call: the between-call path (begin_step again)
    end_state_figures(sim)          # the read-out kernels (to_numpy) of the diagnostics
    del sim
    gc.collect()


def engine_field_mib(sim):
    """Memory of the engine's fields [MiB] (every container of breakdem/engine/state.py, padding included).

    On a GPU this is the device memory the simulation needs; Taichi itself reserves a fixed
    fraction of the device (breakdem/engine/backend.py), so the driver's figure says nothing about N.
    """
    from taichi.lang.util import to_numpy_type

    from breakdem.engine.state import CONTAINERS

    total = 0
    for name in CONTAINERS:
        for field in getattr(sim, name).group.fields:
            components = getattr(field, "n", 1) * getattr(field, "m", 1)  # (1 for a scalar, 3 × 1 for a 3-vector)
            total += int(np.prod(field.shape or (1,))) * components * np.dtype(to_numpy_type(field.dtype)).itemsize
    return total / 2 ** 20


def engine_fingerprint():
    """sha1 of the engine sources (kernels/*.py, breakdem/engine/*.py) this run used.

    The engine is developed in the same working tree while benchmarks run: the fingerprint
    tells which runs used the same code.
    """
    import glob
    import hashlib

    digest = hashlib.sha1()
    paths = sorted(glob.glob(os.path.join(REPO, "kernels", "*.py")))
    paths += sorted(glob.glob(os.path.join(REPO, "breakdem", "engine", "*.py")))
    for path in paths:
        with open(path, "rb") as f:
            digest.update(os.path.basename(path).encode() + b"\0" + f.read())
    return digest.hexdigest()[:12]


def breakdem_run(nside, phase, settle_steps=SETTLE_STEPS, steps=TIMED_STEPS, warm=True, arch="cpu"):
    """One breakdem run in this process (Taichi must not be initialised yet with other threads).

    ``arch``: breakdem's backend name (cpu, gpu, cuda, vulkan); the record's ``arch``
    is the one Taichi runs on (x64, cuda, vulkan, ...).
    """
    from breakdem.engine import backend
    from breakdem.engine import cpu_wait

    t0 = time.perf_counter()
    backend.init(arch, "f64")
    t_init = time.perf_counter() - t0
    device = backend.taichi_arch_name()
    threads = backend.cpu_threads() if device in CPU_ARCHS else None
    t0 = time.perf_counter()
    if warm:
        warm_up(nside, arch=arch)
    t_warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim = build_simulation(nside, arch)
    sim.dt                              # runs the set-up (contact table, grid, first forces), not timed
    thermo = [end_state_figures(sim)]   # step 0
    t_setup = time.perf_counter() - t0
    out = {"code": "breakdem", "phase": phase, "n": len(lattice_positions(nside)), "nside": nside,
           "threads": threads, "cpu_wait": cpu_wait.policy(), "arch": device, "precision": "f64", "settle_steps": 0 if phase == "early" else settle_steps,
           "init_s": t_init, "compile_warmup_s": t_warm, "setup_s": t_setup, "engine_sha1": engine_fingerprint()}
    early, rows = timed_window(sim, steps)
    thermo += rows
    if phase == "early":
        out.update(early)
    else:
        wall, rows = untimed_steps(sim, settle_steps - steps)
        thermo += rows
        out["settle_wall_s"] = early["loop_time_s"] + wall   # steps 1..settle_steps, diagnostics every 1000
        out["early_window"] = early
        out["start_of_timed_run"] = {k: thermo[-1][k] for k in FIGURES}
        dense, rows = timed_window(sim, steps)
        thermo += rows
        out.update(dense)
    out.update({k: thermo[-1][k] for k in FIGURES})
    out["thermo"] = thermo
    out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out["engine_field_mib"] = engine_field_mib(sim)
    return out


def worker_main(argv):
    ap = argparse.ArgumentParser(prog="bench_settle.py worker")
    ap.add_argument("--nside", type=int, required=True)
    ap.add_argument("--phase", choices=("early", "dense"), required=True)
    ap.add_argument("--settle", type=int, default=SETTLE_STEPS)
    ap.add_argument("--steps", type=int, default=TIMED_STEPS)
    ap.add_argument("--json", required=True)
    ap.add_argument("--arch", default="cpu", choices=ARCHS)
    a = ap.parse_args(argv)
    result = breakdem_run(a.nside, a.phase, a.settle, a.steps, arch=a.arch)
    with open(a.json, "w") as f:
        json.dump(result, f, indent=1)


# ---------------------------------------------------------------------------
# the driver: interleaved runs of both codes
# ---------------------------------------------------------------------------
def run_breakdem(nside, phase, threads, rep, out, settle, steps, arch="cpu", cpu_wait="active"):
    """One breakdem run in its own process: ``threads`` cpu threads, or (``arch`` not cpu) one GPU;
    ``cpu_wait``: the CPU wait policy (``BREAKDEM_CPU_WAIT``, breakdem/engine/cpu_wait.py)."""
    tag = f"breakdem_{phase}_n{nside}_{f't{threads}' if arch == 'cpu' else arch}_r{rep}"
    path = os.path.join(out, "breakdem", tag + ".json")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    env = dict(os.environ, BREAKDEM_CPU_THREADS=str(threads or 1), BREAKDEM_CPU_WAIT=cpu_wait)
    cmd = [sys.executable, os.path.abspath(__file__), "worker", "--nside", str(nside), "--phase", phase,
           "--settle", str(settle), "--steps", str(steps), "--json", path, "--arch", arch]
    with open(os.path.join(out, "breakdem", tag + ".log"), "w") as log:
        t = time.perf_counter()
        rc = subprocess.call(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=REPO)
        wall = time.perf_counter() - t
    if rc != 0 or not os.path.exists(path):
        print(f"{tag}: FAILED rc={rc} (see {out}/breakdem/{tag}.log)", flush=True)
        return None
    with open(path) as f:
        r = json.load(f)
    r.update(rep=rep, tag=tag, process_wall_s=wall, cmd=" ".join(cmd), date=time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                                       time.gmtime()))
    with open(path, "w") as f:
        json.dump(r, f, indent=1)
    print(f"{tag}: loop {r['loop_time_s']:.3f} s, {r['particle_steps_per_s'] / 1e6:.2f} Mps, foreign CPU "
          f"{r['timed_window']['foreign_cpu_frac']:.1%}, compile+warm-up {r['compile_warmup_s']:.1f} s", flush=True)
    return r


def run_liggghts(nside, phase, ranks, rep, out, settle, steps, liggghts_dir):
    """One LIGGGHTS run through settle/liggghts/run.sh (its logs and results.json go to out/liggghts)."""
    folder = os.path.join(out, "liggghts")
    os.makedirs(folder, exist_ok=True)
    env = dict(os.environ, PHASES=phase, REP_START=str(rep), SETTLE=str(settle), STEPS=str(steps))
    cmd = [os.path.join(liggghts_dir, "run.sh"), "-o", folder, str(rep), str(nside), str(ranks)]
    with open(os.path.join(folder, "driver.log"), "a") as log:
        rc = subprocess.call(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
    run = find_liggghts_run(folder, phase, nside, ranks, rep)
    tag = f"liggghts_{phase}_n{nside}_p{ranks}_r{rep}"
    if rc != 0 or run is None:
        print(f"{tag}: FAILED rc={rc} (see {folder})", flush=True)
        return None
    tw = run.get("timed_window") or {}
    print(f"{tag}: loop {run['loop_time_s']:.3f} s, {run['particle_steps_per_s'] / 1e6:.2f} Mps, foreign CPU "
          f"{tw.get('foreign_cpu_frac', float('nan')):.1%}", flush=True)
    return run


def find_liggghts_run(folder, phase, nside, ranks, rep):
    path = os.path.join(folder, "results.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        doc = json.load(f)
    for r in doc["runs"]:
        if (r["phase"], r["nside"], r["ranks"], r["rep"]) == (phase, nside, ranks, rep):
            return r
    return None


def liggghts_record(r):
    """A LIGGGHTS run of parse.py in this benchmark's per-run schema (figures renamed from its thermo keys)."""
    thermo = [{"step": int(t["Step"]), "contacts_per_particle": t["cpp"], "wall_contacts": int(t["nwc"]),
               "com_z": t["comz"], "ke": t["ket"], "ke_rot": t["erot"]} for t in r["thermo"]]
    rec = {k: r[k] for k in ("phase", "n", "nside", "ranks", "rep", "settle_steps", "steps", "loop_time_s",
                             "particle_steps_per_s", "neigh_builds", "wall_s", "cmd", "date") if k in r}
    rec.update(code="LIGGGHTS", version=r.get("version"), thermo=thermo, timed_window=r.get("timed_window"),
               start_of_timed_run=r.get("start_of_timed_run"), timing_s=r.get("timing_s"))
    rec.update({k: thermo[-1][k] for k in FIGURES})
    if "settle_run" in r:
        rec["settle_loop_time_s"] = r["settle_run"]["loop_time_s"]
    return rec


# ---------------------------------------------------------------------------
# acceptance bands
# ---------------------------------------------------------------------------
def _row(thermo, step):
    return next((t for t in thermo if t["step"] == step), None)


def acceptance(run, reference_series=None):
    """Pass/fail of the SPEC bands for one run: list of (name, value, band, passed).

    Early (SPEC §5): contacts_per_particle and ke within ±3 %, com_z within ±2e-6 m of the LIGGGHTS
    step-4000 figures; the series 'following the same curve' is checked as ke within ±3 % and
    com_z within ±2e-6 m at every 1000th step against the 1-rank LIGGGHTS series (reference_series).
    Dense (SPEC §7.4, 1-rank reference): contacts ±2 %, wall_contacts ±5 %, com_z ±1e-4 m, ke and
    ke_rot within a factor 4, ke < 1e-3 of the collapse peak, the ke peak at step 8000 ± 1000 within
    ±5 % of the reference peak, ke at step 20000 within a factor 2 of the reference.
    """
    n, checks = run["n"], []

    def rel(name, value, ref, tol):
        checks.append((name, value, f"{ref:.6g} ± {tol:.0%}", abs(value / ref - 1.0) <= tol))

    def absolute(name, value, ref, tol):
        checks.append((name, value, f"{ref:.10g} ± {tol:g} m", abs(value - ref) <= tol))

    def factor(name, value, ref, f):
        checks.append((name, value, f"{ref:.4g} ×/÷ {f:g}", ref / f <= value <= ref * f))

    if run["phase"] == "early":
        ref = EARLY_REFERENCE.get(n)
        if ref is None:
            return checks
        rel("contacts_per_particle", run["contacts_per_particle"], ref["contacts_per_particle"], 0.03)
        rel("ke", run["ke"], ref["ke"], 0.03)
        absolute("com_z", run["com_z"], ref["com_z"], 2e-6)
        if reference_series:
            ok_ke, ok_z, worst_ke, worst_z = True, True, 0.0, 0.0
            for t in reference_series:
                mine = _row(run["thermo"], t["step"])
                if mine is None or t["step"] == 0:
                    continue
                dk = abs(mine["ke"] / t["ke"] - 1.0)
                dz = abs(mine["com_z"] - t["com_z"])
                worst_ke, worst_z = max(worst_ke, dk), max(worst_z, dz)
                ok_ke &= dk <= 0.03
                ok_z &= dz <= 2e-6
            checks.append(("series ke (max rel. dev., steps 1000-4000)", worst_ke, "≤ 3 %", ok_ke))
            checks.append(("series com_z (max abs. dev. [m])", worst_z, "≤ 2e-6 m", ok_z))
    else:
        ref = DENSE_REFERENCE.get(n)
        if ref is None:
            return checks
        rel("contacts_per_particle", run["contacts_per_particle"], ref["contacts_per_particle"], 0.02)
        rel("wall_contacts", run["wall_contacts"], ref["wall_contacts"], 0.05)
        absolute("com_z", run["com_z"], ref["com_z"], 1e-4)
        factor("ke", run["ke"], ref["ke"], 4.0)
        factor("ke_rot", run["ke_rot"], ref["ke_rot"], 4.0)
        series = run["thermo"]
        peak = max(series, key=lambda t: t["ke"])
        checks.append(("ke / collapse peak", run["ke"] / peak["ke"], "< 1e-3", run["ke"] / peak["ke"] < 1e-3))
        checks.append(("step of the ke peak", peak["step"], "8000 ± 1000", abs(peak["step"] - 8000) <= 1000))
        rel("peak ke", peak["ke"], ref["peak_ke"], 0.05)
        row = _row(series, 20000)
        if row is not None:
            factor("ke at step 20000", row["ke"], ref["ke_20000"], 2.0)
    return checks


def reference_series(path, phase, n):
    """The 1-rank LIGGGHTS series (repeat 1) of the reference runs in ``path`` (parse.py's results.json)."""
    try:
        with open(path) as f:
            doc = json.load(f)
    except OSError:
        return None
    for r in doc["runs"]:
        if (r["phase"], r["n"], r["ranks"], r["rep"]) == (phase, n, 1, 1):
            return liggghts_record(r)["thermo"]
    return None


# ---------------------------------------------------------------------------
# summary and report
# ---------------------------------------------------------------------------
def configuration(r):
    """(phase, N, code, arch, threads or ranks): one row of the summary.

    arch: ``cpu`` for every CPU run (the records say x64 / arm64, or cpu in older records), the
    GPU backend otherwise (threads 0 there), ``mpi`` for LIGGGHTS.
    """
    width = r.get("threads", r.get("ranks"))
    arch = r.get("arch", "cpu") if r["code"] == "breakdem" else "mpi"
    return (r["phase"], r["n"], r["code"], "cpu" if arch in CPU_ARCHS else arch, width or 0)


def samples(runs):
    """Timed samples per configuration: every run, plus the early window of breakdem dense runs."""
    out = list(runs)
    for r in runs:
        if r["code"] == "breakdem" and r["phase"] == "dense" and "early_window" in r:
            e = dict(r["early_window"], phase="early", n=r["n"], code="breakdem", threads=r["threads"],
                     arch=r.get("arch", "x64"), rep=r["rep"], from_dense_run=True)
            out.append(e)
    return out


def _median_or_none(values):
    return statistics.median(values) if values else None


def summarise(runs):
    groups = {}
    for s in samples(runs):
        groups.setdefault(configuration(s), []).append(s)
    summary = []
    for key in sorted(groups, key=lambda k: (("early", "dense").index(k[0]), k[1], k[2], k[3], k[4])):
        rs = groups[key]
        lt = [s["loop_time_s"] for s in rs]
        med = statistics.median(lt)
        phase, n, code, arch, width = key
        fc = [(s.get("timed_window") or {}).get("foreign_cpu_frac") for s in rs]
        fc = [x for x in fc if x is not None]
        full = [r for r in runs if configuration(r) == key]
        first = min(full, key=lambda r: r["rep"]) if full else None
        s = {"phase": phase, "n": n, "code": code, "arch": arch,
             ("threads" if code == "breakdem" else "ranks"): width or None,
             "samples": len(rs), "loop_time_s": med, "loop_time_min_s": min(lt), "loop_time_max_s": max(lt),
             "particle_steps_per_s": n * TIMED_STEPS / med,
             "particle_steps_per_s_best": n * TIMED_STEPS / min(lt),
             # work per CPU second of the run itself: less sensitive to other jobs than wall time
             # (not free of it: shared caches, host contention); MPI ranks busy-poll, which inflates it
             "particle_steps_per_own_cpu_s": _median_or_none(
                 [n * TIMED_STEPS / s2["timed_window"]["own_cpu_s"] for s2 in rs
                  if (s2.get("timed_window") or {}).get("own_cpu_s")]),
             "foreign_cpu_frac_median": statistics.median(fc) if fc else None,
             "foreign_cpu_frac_max": max(fc) if fc else None}
        if first is not None:
            s.update({k: first[k] for k in FIGURES})
            s["figures_from"] = f"rep {first['rep']}"
            s["figures_identical_across_repeats"] = all(
                all(r[k] == first[k] for k in FIGURES) for r in full)
            s["acceptance"] = [dict(name=c[0], value=c[1], band=c[2], passed=bool(c[3]))
                               for c in acceptance(first, reference_series(LIGGGHTS_REFERENCE, phase, n))]
        if code == "breakdem":
            w = [s2["compile_warmup_s"] for s2 in full if "compile_warmup_s" in s2]
            s["compile_warmup_s_median"] = statistics.median(w) if w else None
            st = [r["settle_wall_s"] for r in full if "settle_wall_s" in r]
            s["settle_wall_s"] = st or None
            s["peak_rss_mib_max"] = max((r["peak_rss_mib"] for r in full), default=None)
            s["engine_field_mib_max"] = max((r["engine_field_mib"] for r in full if "engine_field_mib" in r),
                                            default=None)
            s["diagnostics_s_median"] = statistics.median(x["diagnostics_s"] for x in rs)
        else:
            st = [r["settle_loop_time_s"] for r in full if "settle_loop_time_s" in r]
            s["settle_wall_s"] = st or None
        summary.append(s)
    return summary


def ratios(summary):
    """breakdem / LIGGGHTS throughput per phase and N, for every thread/rank pairing measured."""
    out = []
    for s in summary:
        if s["code"] != "breakdem":
            continue
        for o in summary:
            if o["code"] == "LIGGGHTS" and (o["phase"], o["n"]) == (s["phase"], s["n"]):
                out.append({"phase": s["phase"], "n": s["n"], "breakdem_threads": s["threads"],
                            "breakdem_arch": s["arch"],
                            "liggghts_ranks": o["ranks"],
                            "throughput_ratio": s["particle_steps_per_s"] / o["particle_steps_per_s"]})
    return out


def machine():
    model = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                  if line.startswith("model name")), "?")
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        model = next((line.split(":", 1)[1].strip() for line in lscpu.splitlines()
                      if line.startswith("Model name")), model)
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "-C", REPO, "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", REPO, "status", "--porcelain", "--", "breakdem", "kernels"],
                               capture_output=True, text=True).stdout.strip()
    except OSError:
        commit, dirty = "?", ""
    try:  # the GPU, where there is one (nvidia-smi; the driver does not initialise taichi)
        gpu = subprocess.run(["nvidia-smi", "--query-gpu=name,memory.total,driver_version", "--format=csv,noheader"],
                             capture_output=True, text=True, timeout=30).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        gpu = None
    from importlib.metadata import version   # not importing taichi here: the driver never initialises it
    return {"cpu_model": model, "gpu": gpu, "cpus": os.cpu_count(), "kernel": platform.release(),
            "python": platform.python_version(), "numpy": np.__version__, "taichi": version("taichi"),
            "breakdem_commit": commit, "engine_files_modified_in_working_tree": dirty.splitlines(),
            "note": "shared 2-core VM; other helpers' jobs run concurrently: see foreign_cpu_frac"}


def width_label(s):
    """The thr/ranks column: a thread or rank count, or the GPU backend breakdem ran on."""
    if s["code"] == "breakdem" and s.get("arch", "x64") not in CPU_ARCHS:
        return s["arch"]
    return s.get("threads", s.get("ranks"))


def write_report(doc, md_path):
    m = doc["machine"]
    backends = sorted({configuration(r)[3] for r in doc["runs"] if r.get("code") == "breakdem"}) or ["-"]
    L = [f"# Settle benchmark: breakdem vs LIGGGHTS ({doc['date']})", "",
         f"Scene: benchmarks/settle/SPEC.md (settle), dt = 5e-6 s, 4000 timed steps. Machine: {m['cpu_model']}, "
         f"{m['cpus']} cores (shared KVM guest, other jobs running: see the foreign-CPU column). "
         f"breakdem commit {m['breakdem_commit']}"
         + (f" (engine files modified in the working tree: {', '.join(m['engine_files_modified_in_working_tree'])})"
            if m["engine_files_modified_in_working_tree"] else "")
         + f", taichi {m['taichi']}, backend {', '.join(backends)}"
         + (f" ({m['gpu']})" if m.get("gpu") else "") + ", f64. LIGGGHTS 3.8.0 (Debian) via benchmarks/settle/liggghts/run.sh.", "",
         f"Command: `{doc['command']}`", "",
         "**Timing includes**: the 4000-step loop with the figures read every 1000 steps (LIGGGHTS: its "
         "'Loop time', with thermo output every 1000 steps). breakdem: 4 × `sim.step(1000)` + `particles()`/"
         "`contacts()` read-out, after compilation on a throwaway simulation of the same size (compile + "
         "warm-up reported separately, not timed; the measured simulation starts from the SPEC §3 state). "
         "Dense: 30000 untimed steps first (breakdem: in the same process, figures every 1000 steps; its steps "
         "1-4000 are also timed and counted as an early sample). Loop time = median (min..max) over samples; "
         "Mps = 1e6 particle-steps/s at the median; foreign CPU = CPU used by other processes during the timed "
         "window / (cores × window), median (max). 'M per own CPU-s' = 1e6 particle-steps per CPU second of the run's "
         "own processes in the window (median): the work rate less the time lost to other jobs (LIGGGHTS 2 ranks: "
         "MPI busy-polling counts as own CPU; breakdem: its spinning helpers under the active CPU wait policy, "
         "breakdem/engine/cpu_wait.py).", "",
         "breakdem CPU wait policy (`BREAKDEM_CPU_WAIT`, `--cpu-wait`): "
         + ", ".join(sorted({r.get("cpu_wait", "passive") for r in doc["runs"] if r.get("code") == "breakdem"}) or ["-"])
         + ". Under active the idle cores are kept awake between the step kernels while breakdem steps on the "
         "cpu backend, as LIGGGHTS' MPI ranks keep theirs busy by polling; the engine's own default is passive.", ""]
    L += ["| phase | N | code | thr/ranks | samples | loop time [s] median (min..max) | Mps | Mps best | "
          "M per own CPU-s | foreign CPU | contacts/p | wall c. | com_z [m] | ke [J] | ke_rot [J] | bands |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in doc["summary"]:
        width = width_label(s)
        acc = s.get("acceptance") or []
        bands = f"{sum(c['passed'] for c in acc)}/{len(acc)}" if acc else "-"
        fc = ("-" if s["foreign_cpu_frac_median"] is None
              else f"{s['foreign_cpu_frac_median']:.0%} ({s['foreign_cpu_frac_max']:.0%})")
        L.append(f"| {s['phase']} | {s['n']} | {s['code']} | {width} | {s['samples']} | {s['loop_time_s']:.3f} "
                 f"({s['loop_time_min_s']:.3f}..{s['loop_time_max_s']:.3f}) | {s['particle_steps_per_s'] / 1e6:.2f} | "
                 f"{s['particle_steps_per_s_best'] / 1e6:.2f} | "
                 + ("-" if s["particle_steps_per_own_cpu_s"] is None else f"{s['particle_steps_per_own_cpu_s'] / 1e6:.2f}")
                 + f" | {fc} | "
                 + (f"{s['contacts_per_particle']:.5f} | {s['wall_contacts']} | {s['com_z']:.10f} | {s['ke']:.5e} | "
                    f"{s['ke_rot']:.4e} | {bands} |" if "ke" in s else "- | - | - | - | - | - |"))
    L += ["", "Throughput ratio breakdem / LIGGGHTS (median Mps):", "",
          "| phase | N | breakdem threads | LIGGGHTS ranks | ratio |", "|---|---|---|---|---|"]
    for r in doc["ratios"]:
        L.append(f"| {r['phase']} | {r['n']} | {r['breakdem_threads'] or r['breakdem_arch']} | {r['liggghts_ranks']} | "
                 f"{r['throughput_ratio']:.2f} |")
    L += ["", "Issue target: at least LIGGGHTS' 2-rank throughput at N = 64000 in both phases "
          "(24 M early, 8 M dense particle-steps/s on the reference machine), twice that as the aim.", ""]
    L += ["Acceptance bands (SPEC §5 early, §7.4 dense; figures of the first repeat):", "",
          "| phase | N | code | thr/ranks | check | value | band | pass |", "|---|---|---|---|---|---|---|---|"]
    for s in doc["summary"]:
        for c in s.get("acceptance") or []:
            v = c["value"]
            L.append(f"| {s['phase']} | {s['n']} | {s['code']} | {width_label(s)} | {c['name']} | "
                     f"{v:.6g} | {c['band']} | {'pass' if c['passed'] else 'FAIL'} |")
    L += ["", "Other breakdem figures:", "",
          "| phase | N | threads | compile + warm-up [s] (median) | diagnostics in loop [s] (median) | "
          "settling steps 1-30000 wall [s] | peak RSS [MiB] | engine fields [MiB] |", "|---|---|---|---|---|---|---|---|"]
    for s in doc["summary"]:
        if s["code"] == "breakdem":
            st = ", ".join(f"{x:.1f}" for x in s["settle_wall_s"]) if s["settle_wall_s"] else "-"
            cw = "-" if s["compile_warmup_s_median"] is None else f"{s['compile_warmup_s_median']:.1f}"
            rss = "-" if s["peak_rss_mib_max"] is None else f"{s['peak_rss_mib_max']:.0f}"
            fields = "-" if s.get("engine_field_mib_max") is None else f"{s['engine_field_mib_max']:.1f}"
            L.append(f"| {s['phase']} | {s['n']} | {width_label(s)} | {cw} | {s['diagnostics_s_median']:.3f} | "
                     f"{st} | {rss} | {fields} |")
    lig = [s for s in doc["summary"] if s["code"] == "LIGGGHTS" and s["settle_wall_s"]]
    if lig:
        L += ["", "LIGGGHTS settling run (steps 1-30000) loop time [s]: " + "; ".join(
            f"N={s['n']} p{s['ranks']}: " + ", ".join(f"{x:.1f}" for x in s["settle_wall_s"]) for s in lig) + "."]
    if doc.get("notes"):
        L += ["", "Notes:", ""] + [f"- {x}" for x in doc["notes"]]
    if doc.get("failures"):
        L += ["", "Failed runs: " + ", ".join(doc["failures"])]
    L += ["", "Per-run records (every repeat, per-1000-step series, CPU windows): results_settle.json."]
    with open(md_path, "w") as f:
        f.write("\n".join(L) + "\n")


def collect(out):
    """Every finished run under ``out``: breakdem records and LIGGGHTS runs from run.sh's results.json."""
    runs = []
    bdir = os.path.join(out, "breakdem")
    if os.path.isdir(bdir):
        for name in sorted(os.listdir(bdir)):
            if name.endswith(".json"):
                with open(os.path.join(bdir, name)) as f:
                    r = json.load(f)
                if "rep" in r:
                    runs.append(r)
    path = os.path.join(out, "liggghts", "results.json")
    if os.path.exists(path):
        with open(path) as f:
            runs += [liggghts_record(r) for r in json.load(f)["runs"]]
    return runs


def finish(out, results_stem, command, notes=(), failures=()):
    runs = collect(out)
    summary = summarise(runs)
    doc = {"scene": "settle (benchmarks/settle/SPEC.md)", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "command": command, "units": "SI; loop_time_s, *_s in s; com_z in m; ke, ke_rot in J",
           "machine": machine(), "summary": summary, "ratios": ratios(summary), "notes": list(notes),
           "failures": list(failures), "runs": runs}
    with open(results_stem + ".json", "w") as f:
        json.dump(doc, f, indent=1)
    write_report(doc, results_stem + ".md")
    return doc


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "worker":
        return worker_main(argv[1:])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 8000, early only, 1 repeat")
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 40], help="lattice edges nside (N = nside³)")
    ap.add_argument("--phases", nargs="+", default=["early", "dense"], choices=("early", "dense"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--first-repeat", type=int, default=1, help="first repeat number (append repeats to --out)")
    ap.add_argument("--dense-repeats", type=int, nargs="+", default=None,
                    help="dense repeats per size, in --sizes order (default: --repeats)")
    ap.add_argument("--early-only-sizes", type=int, nargs="*", default=[],
                    help="extra sizes run in phase early only (e.g. 60)")
    ap.add_argument("--threads", type=int, nargs="+", default=[2, 1], help="breakdem cpu threads")
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2], help="LIGGGHTS MPI ranks")
    ap.add_argument("--arch", default="cpu", choices=ARCHS,
                    help="breakdem's backend (not cpu: one GPU, --threads ignored)")
    ap.add_argument("--cpu-wait", default="active", choices=("passive", "active"),
                    help="breakdem's CPU wait policy (breakdem/engine/cpu_wait.py; default active: the cores stay "
                         "busy while stepping, the resource use of LIGGGHTS' busy-polling MPI ranks)")
    ap.add_argument("--codes", nargs="+", default=["liggghts", "breakdem"], choices=("liggghts", "breakdem"))
    ap.add_argument("--skip", nargs="*", default=[],
                    help="configurations to leave out, as phase:nside:code:width (e.g. dense:40:breakdem:1)")
    ap.add_argument("--settle", type=int, default=SETTLE_STEPS)
    ap.add_argument("--out", default=os.path.join(REPO, "runs", "settle"))
    ap.add_argument("--results", default=os.path.join(HERE, "results_settle"), help="output stem (.json, .md)")
    ap.add_argument("--liggghts-dir", default=LIGGGHTS_DIR)
    ap.add_argument("--report-only", action="store_true", help="rewrite the results from the runs under --out")
    ap.add_argument("--note", action="append", default=[], help="a line for the report's notes")
    a = ap.parse_args(argv)
    if a.quick:
        a.sizes, a.phases, a.repeats, a.dense_repeats = [20], ["early"], 1, None
    command = "python benchmarks/bench_settle.py " + " ".join(argv)
    os.makedirs(a.out, exist_ok=True)
    failures = []
    if not a.report_only:
        dense_repeats = dict(zip(a.sizes, a.dense_repeats or [a.repeats] * len(a.sizes)))
        sizes = list(a.sizes) + [s for s in a.early_only_sizes if s not in a.sizes]
        for rep in range(a.first_repeat, a.repeats + 1):
            for nside in sizes:
                for phase in a.phases:
                    if phase == "dense" and (nside not in dense_repeats or rep > dense_repeats[nside]):
                        continue
                    for code in a.codes:
                        widths = a.ranks if code == "liggghts" else (a.threads if a.arch == "cpu" else [None])
                        for width in widths:
                            if f"{phase}:{nside}:{code}:{width}" in a.skip:
                                continue
                            if code == "liggghts":
                                r = run_liggghts(nside, phase, width, rep, a.out, a.settle, TIMED_STEPS,
                                                 a.liggghts_dir)
                            else:
                                r = run_breakdem(nside, phase, width, rep, a.out, a.settle, TIMED_STEPS, a.arch,
                                                 a.cpu_wait)
                            if r is None:
                                failures.append(f"{phase}:{nside}:{code}:{width}:r{rep}")
                            # write the results after every run: a cut-off full run still reports
                            finish(a.out, a.results, command, a.note, failures)
    doc = finish(a.out, a.results, command, a.note, failures)
    print(open(a.results + ".md").read())
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
