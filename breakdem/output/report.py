"""``breakdem report DIR``: the plots a researcher expects from a run, against the model.

Reads a run folder (``run.json``, the CSV tables, ``particles.pvd``; see
``scenes/README.md``) and writes PNG plots plus an index ``report.md``:

1. ``size_distribution.png``: product size distribution (cumulative % passing
   against size, log x) at a few snapshot times and at the end, with the
   one-stressing-event prediction of Tavares 2022, Eq. 23 for the scene's
   material, size class(es) and specific impact energy Ek (Eqs. 1-2).
2. ``t10.png``: t10 of each broken particle against eEk/E, with Eq. 21,
   t10 = A [1 − exp(−b' k eEk/E)].
3. ``proportion_broken.png``: proportion broken against the absorbed specific
   energy eEk with its Eq. 4 binomial interval, and the Eq. 7 (upper-truncated
   lognormal, Eq. 8) distribution of fracture energies at the Eq. 10 median.
4. ``striker.png``: striker force, position and velocity against time.
5. ``energy.png``: the energy terms of the run against time.

A plot is made only when the run has its data; otherwise the report says
which plot was skipped and why.  The model curves need the scene's material
to carry breakage parameters and an impact energy (a striker or a target);
without them the plot shows the DEM data only and says so.

The absorbed energy of the model curves is eEk = e·Ek with e = 1/(1 + kp/ks)
(Eq. 9), kp/ks of the particle against steel, the stressing surface of the
paper's tests (as in :mod:`breakdem.breakage.coupling`).  Imports no Taichi.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import pathlib

import numpy as np

from breakdem import model as breakage_model
from breakdem.output.pvd import read_pvd
from breakdem.scene import loading
from breakdem.scene import model as scene_model
from breakdem.scene.devices import specific_energy_of_drop

PLOT_NAMES = ("size_distribution", "t10", "proportion_broken", "striker", "energy")
# Broken rows of an event log that also records unbroken stressing events.
BROKEN_OUTCOMES = {"broken", "body", "body_breakage", "fracture", "fractured"}
MAX_DISTRIBUTION_TIMES = 4      # snapshots drawn in the size distribution plot, the last included


class PlotSkipped(Exception):
    """A plot cannot be made from this run; the message says why."""


@dataclasses.dataclass
class ModelCase:
    """What the model curves need, from the scene (SI)."""

    material: object                    # breakdem.materials.Material
    sieves: np.ndarray                  # the Eq. 23 sieve series [m], coarsest first
    weights: np.ndarray                 # feed mass fraction of each class (pan last)
    class_sizes: np.ndarray             # representative size of each feed class [m]
    impact_energy: float                # Ek [J/kg], Eqs. 1-2
    stiffness_ratio: float              # kp/ks against steel (Eqs. 9-10)
    impacts: int                        # stressing events per particle the scene asks for
    count: int | None                   # particles in the feed, when the scene fixes it
    feed_kind: str = "single"           # the scene's population kind: single, size_class, bed

    @property
    def energy_share(self) -> float:
        return float(breakage_model.energy_share(self.stiffness_ratio))

    @property
    def absorbed_energy(self) -> float:
        """e·Ek [J/kg] (Eq. 9)."""
        return self.energy_share * self.impact_energy

    def eq23(self):
        return breakage_model.single_stressing_event(self.material, self.sieves, self.weights,
                                                     self.impact_energy, stiffness_ratio=self.stiffness_ratio)


@dataclasses.dataclass
class RunData:
    """The content of a run folder that the report uses; ``None`` where a file is absent."""

    directory: pathlib.Path
    record: dict | None
    scene: object | None                # breakdem.scene.Scene
    scene_problem: str | None           # why the scene could not be rebuilt from run.json
    striker: dict | None
    energy: dict | None
    size_distribution: dict | None
    events: dict | None
    first_particles: dict | None        # point data of the first and last particle snapshots
    last_particles: dict | None
    particle_snapshot_times: tuple = ()
    mass: dict | None = None            # mass.csv: the mass balance per snapshot


@dataclasses.dataclass
class Report:
    """What :func:`make_report` wrote: plots (name -> PNG path), skipped (name -> reason), numbers."""

    out: pathlib.Path
    plots: dict
    skipped: dict
    numbers: dict
    notes: dict
    index: pathlib.Path


# ---------------------------------------------------------------------------
# reading a run folder
# ---------------------------------------------------------------------------
def read_table(path) -> dict | None:
    """A CSV table as {column: numpy array} (floats, or strings for a text column); None if absent."""
    path = pathlib.Path(path)
    if not path.is_file():
        return None
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        return None
    header, body = rows[0], [r for r in rows[1:] if r]
    table = {}
    for i, name in enumerate(header):
        values = [r[i] if i < len(r) else "" for r in body]
        try:
            table[name] = np.array([float(v) for v in values], dtype=float)
        except ValueError:
            table[name] = np.array(values, dtype=object)
    return table


def _rows(table) -> int:
    return 0 if not table else len(next(iter(table.values())))


def _restore_non_finite(value):
    """run.json stores inf/nan as strings (JSON has no such numbers): back to floats."""
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    if isinstance(value, dict):
        return {k: _restore_non_finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_restore_non_finite(v) for v in value]
    return value


def scene_of_record(record: dict):
    """Rebuild the Scene of a run from its run.json record (breakdem.scene.scene_from_dict)."""

    raw = _restore_non_finite(record["scene"])
    scene_dir = record.get("scene_dir") or "."
    return loading.scene_from_dict(raw, file=record.get("scene_file") or "run.json", scene_dir=scene_dir)


def _particle_snapshots(directory: pathlib.Path):
    """(times, first point data, last point data) of particles.pvd, or ((), None, None)."""

    pvd = directory / "particles.pvd"
    if not pvd.is_file():
        return (), None, None
    entries = read_pvd(pvd)
    if not entries:
        return (), None, None
    import meshio

    def point_data(name):
        mesh = meshio.read(directory / name)
        return {k: np.asarray(v) for k, v in mesh.point_data.items()}

    return tuple(t for t, _ in entries), point_data(entries[0][1]), point_data(entries[-1][1])


def load_run(directory) -> RunData:
    """Read a run folder; raise FileNotFoundError when it holds neither run.json nor any table."""
    directory = pathlib.Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"{directory}: no such run folder")
    record = None
    if (directory / "run.json").is_file():
        record = json.loads((directory / "run.json").read_text(encoding="utf-8"))
    tables = {name: read_table(directory / f"{name}.csv")
              for name in ("striker", "energy", "size_distribution", "breakage_events", "mass")}
    if record is None and all(t is None for t in tables.values()):
        raise FileNotFoundError(f"{directory}: not a run folder (no run.json and no CSV tables; "
                                f"see scenes/README.md for the output folder)")
    scene, problem = None, None
    if record is None:
        problem = "no run.json in the run folder"
    else:
        try:
            scene = scene_of_record(record)
        except Exception as exc:     # a moved scene folder, an older format: report, don't fail
            problem = f"the scene in run.json could not be rebuilt: {exc}"
    times, first, last = _particle_snapshots(directory)
    return RunData(directory, record, scene, problem, tables["striker"], tables["energy"],
                   tables["size_distribution"], tables["breakage_events"], first, last, times,
                   mass=tables["mass"])


# ---------------------------------------------------------------------------
# the model case of a scene
# ---------------------------------------------------------------------------
def model_case(run: RunData) -> ModelCase:
    """The material, feed classes and impact energy of the scene; PlotSkipped says what is missing."""

    scene = run.scene
    if scene is None:
        raise PlotSkipped(run.scene_problem)
    if len(scene.particles) != 1:
        raise PlotSkipped(f"the model curves need one particle population; the scene has "
                          f"{len(scene.particles)}")
    population = scene.particles[0]
    spec = scene.materials[population.material]
    material = spec.model
    if material is None:
        raise PlotSkipped(f"material '{population.material}' has no breakage parameters (give it a "
                          f"`table` or `file` in [[materials]])")
    quarter = 2.0 ** 0.25
    count = None
    if isinstance(population, scene_model.SingleParticle):
        d = 2.0 * population.radius
        feed_sieves, feed_weights = [d * quarter, d / quarter], [1.0]   # a class whose mean size is d
        count = 1
    elif isinstance(population, scene_model.SizeClassParticles):
        feed_sieves, feed_weights = [population.sieve_upper, population.sieve_lower], [1.0]
        count = population.count
    else:  # a bed: its own classes and mass fractions
        feed_sieves, feed_weights = list(population.sieves), list(population.mass_fractions)
        count = population.count
    # Below the feed: a √2 series down to 1/64 of the finest feed sieve (and the table's finest sieve).
    bottom = feed_sieves[-1] / 64.0
    if run.size_distribution:
        bottom = min(bottom, min(_sieves_of_table(run.size_distribution)))
    below = breakage_model.root2_series(feed_sieves[-1], bottom)[1:]
    sieves = np.concatenate([feed_sieves, below])
    weights = np.zeros(len(sieves))
    weights[:len(feed_weights)] = feed_weights
    class_sizes = np.sqrt(np.array(feed_sieves[:-1]) * np.array(feed_sieves[1:]))

    striker, target = scene.striker(), scene.target()
    impacts = 1
    if striker is not None:
        impacts = striker.impacts
        if striker.impact_energy is not None:
            energy = striker.impact_energy
        else:
            masses = run.first_particles.get("mass_kg") if run.first_particles else None
            if masses is None or len(masses) == 0:
                raise PlotSkipped("the striker gives a drop height, and the run has no particle "
                                  "snapshot to take the mean particle mass of Eq. 2 from")
            basis = float(np.sum(masses)) if striker.energy_basis == "total" else float(np.mean(masses))
            energy = specific_energy_of_drop(striker.drop_height, striker.mass, basis,
                                             abs(scene.simulation.gravity[2]))
    elif target is not None:
        energy = (target.impact_energy if target.impact_energy is not None
                  else 0.5 * target.impact_velocity ** 2)       # Eq. 1
    else:
        raise PlotSkipped("the scene has no striker or target: no impact energy for the model")
    if spec.young_modulus is None or spec.poisson_ratio is None:
        raise PlotSkipped(f"material '{spec.name}' has no Young's modulus / Poisson ratio for Eq. 9")
    ratio = float(breakage_model.stiffness_ratio(spec.young_modulus, spec.poisson_ratio))
    return ModelCase(material, sieves, weights, class_sizes, float(energy), ratio, impacts, count,
                     population.kind)


def _sieves_of_table(table) -> list[float]:
    """Sieve apertures [m] from the ``passing_<size>_mm`` columns."""
    return [float(name[len("passing_"):-len("_mm")]) * 1e-3 for name in table if name.startswith("passing_")]


def _passing_at(size, sieves, passing) -> float:
    """Cumulative fraction passing ``size``, linear in log(size) between sieves (NaN outside)."""
    order = np.argsort(sieves)
    s, p = np.asarray(sieves)[order], np.asarray(passing)[order]
    if not s[0] <= size <= s[-1]:
        return float("nan")
    return float(np.interp(math.log(size), np.log(s), p))


def broken_mask(events) -> np.ndarray:
    """Rows of the event log that are body breakage: an outcome saying so, else progeny or fines."""
    n = _rows(events)
    outcome = events.get("outcome")
    if outcome is not None and outcome.dtype == object and any(str(v).strip() for v in outcome):
        return np.array([str(v).strip().lower() in BROKEN_OUTCOMES for v in outcome], dtype=bool)
    progeny = events.get("progeny_count", np.zeros(n))
    fines = events.get("fines_mass_kg", np.zeros(n))
    return (np.nan_to_num(progeny) > 0) | (np.nan_to_num(fines) > 0)


def _records_unbroken_events(events) -> bool:
    return _rows(events) > 0 and not broken_mask(events).all()


# ---------------------------------------------------------------------------
# plots
# ---------------------------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")        # headless: PNG files only
    import matplotlib.pyplot as plt

    return plt


def _plain_log_ticks(ax) -> None:
    """Sizes and energies as 1, 10, 100 rather than 10^0, 10^1 on a log axis."""
    from matplotlib.ticker import FuncFormatter

    ax.xaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))


def _save(fig, path: pathlib.Path) -> pathlib.Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    _pyplot().close(fig)
    return path


def plot_size_distribution(run: RunData, case: ModelCase | None, case_problem: str | None, path):
    table = run.size_distribution
    if not table or _rows(table) == 0:
        raise PlotSkipped("size_distribution.csv is missing or empty (the scene's run wrote no "
                          "size distribution rows)")
    sieves = np.array(_sieves_of_table(table))
    times = table["time_s"]
    n = len(times)
    picks = sorted(set(np.linspace(0, n - 1, min(n, MAX_DISTRIBUTION_TIMES)).round().astype(int)))
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    for k, row in enumerate(picks):
        passing = np.array([table[name][row] for name in table if name.startswith("passing_")])
        last = row == n - 1
        ax.semilogx(sieves * 1e3, passing * 100.0, "o-" if last else ".--", lw=2 if last else 1,
                    color="C0" if last else f"C{k + 2}", label=f"DEM, t = {times[row] * 1e3:.4g} ms"
                    + (" (end)" if last else ""))
    notes = []
    if case is not None:
        result = case.eq23()
        label = (f"Tavares 2022 Eq. 23, one event at Ek = {case.impact_energy:.4g} J/kg "
                 f"(eEk = {case.absorbed_energy:.4g} J/kg)")
        ax.semilogx(case.sieves * 1e3, result.cumulative_passing * 100.0, "k-", lw=1.5, label=label)
        if case.impacts > 1:
            notes.append(f"Eq. 23 is one stressing event; the scene asks for {case.impacts} impacts")
        if case.feed_kind == "bed":
            notes.append("Eq. 23 here gives every particle of the bed e·Ek; in a bed the energy is shared unevenly")
    else:
        notes.append(f"no model curve: {case_problem}")
    if run.scene is not None and not run.scene.breakage.enabled:
        notes.append("breakage is off in this run (breakage.enabled = false): the DEM curve is the feed")
    _plain_log_ticks(ax)
    ax.set_xlabel("size (sieve aperture) [mm]")
    ax.set_ylabel("cumulative mass passing [%]")
    ax.set_ylim(-2, 102)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title("Product size distribution" + "".join("\n" + note for note in notes), fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, path), notes


def _need_events(run: RunData) -> dict:
    if run.scene is not None and not run.scene.breakage.enabled:
        raise PlotSkipped("breakage is off in this run (breakage.enabled = false): no breakage events")
    if run.events is None:
        raise PlotSkipped("breakage_events.csv is missing")
    return run.events


def plot_t10(run: RunData, case: ModelCase | None, case_problem: str | None, path):
    events = _need_events(run)
    broken = broken_mask(events) if _rows(events) else np.zeros(0, bool)
    if not broken.any():
        raise PlotSkipped("no body-breakage event in breakage_events.csv")
    t10 = events["t10"][broken]
    ratio = events["specific_energy_J_kg"][broken] / events["fracture_energy_J_kg"][broken]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.plot(ratio, t10 * 100.0, "o", ms=4, alpha=0.7, label=f"DEM events ({broken.sum()})")
    notes = []
    material = case.material if case is not None else (_scene_material(run) if run.scene else None)
    if material is not None and material.A is not None and material.b_prime is not None \
            and not isinstance(material.k, str):
        x = np.linspace(0.0, max(1.2 * float(np.max(ratio)), 1.0), 200)
        curve = breakage_model.t10_particle(x, 1.0, material.A, material.b_prime, material.k)
        ax.plot(x, curve * 100.0, "k-", label=f"Tavares 2022 Eq. 21, A = {material.A * 100:.3g} %, "
                                               f"b' = {material.b_prime:.3g}, k = {material.k:.3g}")
    elif material is not None and material.A is not None and material.b_prime is not None and case is not None:
        # the consistent k depends on each event's eEk/E50(d): Eq. 21 per event, not one curve
        energy = events["specific_energy_J_kg"][broken]
        e50 = breakage_model.median_fracture_energy(events["diameter_m"][broken], material.E_inf, material.d0,
                                                    material.phi, stiffness_ratio=case.stiffness_ratio)
        k = breakage_model.eq21_k(energy, e50, material.sigma, material.Emax_over_E50,
                                  b_prime=material.b_prime, k=material.k)
        model_t10 = breakage_model.t10_particle(energy, events["fracture_energy_J_kg"][broken], material.A,
                                                material.b_prime, k)
        ax.plot(ratio, model_t10 * 100.0, "kx", ms=5,
                label=f"Tavares 2022 Eq. 21 per event, A = {material.A * 100:.3g} %, b' = {material.b_prime:.3g}, "
                      f"k consistent with Eq. 20 ({np.min(k):.3g}-{np.max(k):.3g})")
    else:
        notes.append(f"no model curve: {case_problem or 'the material has no A, b_prime (or no scene for its k)'}")
    ax.set_xlabel("eEk / E  (absorbed specific energy / fracture energy) [-]")
    ax.set_ylabel("t10 of the progeny [%]")
    ax.grid(True, alpha=0.3)
    ax.set_title("t10 of broken particles" + "".join("\n" + note for note in notes), fontsize=9)
    ax.legend(fontsize=8)
    return _save(fig, path), notes


def _scene_material(run: RunData):
    if run.scene is None or len(run.scene.particles) != 1:
        return None
    return run.scene.materials[run.scene.particles[0].material].model


def proportion_broken_data(run: RunData, case: ModelCase | None):
    """(eEk [J/kg] per bin, number broken, number stressed, how) of the run.

    When the event log records unbroken stressing events too, its events are
    binned by eEk (log bins).  Otherwise every initial particle (generation 0
    of the first snapshot, else the scene's count) counts as stressed once at
    the model's e·Ek, and broken when it has a breakage event.
    """
    events = run.events
    if _records_unbroken_events(events):
        energy = events["specific_energy_J_kg"]
        broken = broken_mask(events)
        positive = energy > 0
        if not positive.any():
            raise PlotSkipped("no stressing event with eEk > 0 in breakage_events.csv")
        edges = np.geomspace(energy[positive].min(), energy[positive].max() * (1 + 1e-12),
                             min(8, max(1, int(positive.sum() // 10))) + 1)
        index = np.clip(np.searchsorted(edges, energy[positive], side="right") - 1, 0, len(edges) - 2)
        centres, nb, n = [], [], []
        for b in range(len(edges) - 1):
            inside = index == b
            if inside.any():
                centres.append(float(np.sqrt(edges[b] * edges[b + 1])))
                nb.append(int(broken[positive][inside].sum()))
                n.append(int(inside.sum()))
        return np.array(centres), np.array(nb), np.array(n), "stressing events of the log, binned by eEk"
    if case is None:
        raise PlotSkipped("the event log records broken particles only, and without the model case there "
                          "is no energy to place them at")
    if run.first_particles is not None and "generation" in run.first_particles:
        initial_ids = run.first_particles["id"][run.first_particles["generation"] == 0]
        stressed = len(initial_ids)
    elif case.count is not None:
        stressed = case.count
    else:
        raise PlotSkipped("no particle snapshot and no particle count in the scene: the number of "
                          "particles stressed is unknown")
    generation = events.get("generation") if _rows(events) else None
    ids = events["particle_id"][broken_mask(events)] if _rows(events) else np.zeros(0)
    if generation is not None:
        ids = ids[generation[broken_mask(events)] == 0]
    return (np.array([case.absorbed_energy]), np.array([len(set(ids.tolist()))]), np.array([stressed]),
            "initial particles, each counted at the model's e·Ek (Eq. 9)")


def plot_proportion_broken(run: RunData, case: ModelCase | None, case_problem: str | None, path):
    _need_events(run)
    energy, nb, n, how = proportion_broken_data(run, case)
    p = breakage_model.proportion_broken(nb, n)
    lower, upper = breakage_model.binomial_confidence_interval(nb, n)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.errorbar(energy, p * 100.0, yerr=[(p - np.clip(lower, 0, 1)) * 100, (np.clip(upper, 0, 1) - p) * 100],
                fmt="o", capsize=4, label=f"DEM: {how}; 95 % interval of Eq. 4 (N = {', '.join(map(str, n))})")
    notes = []
    material = case.material if case is not None else None
    if material is not None:
        lo = min(float(energy.min()), case.absorbed_energy) / 20.0
        hi = max(float(energy.max()), case.absorbed_energy) * 20.0
        grid = np.geomspace(lo, hi, 300)
        for k, d in enumerate(case.class_sizes[:5]):
            e50 = float(breakage_model.median_fracture_energy(d, material.E_inf, material.d0, material.phi,
                                                              stiffness_ratio=case.stiffness_ratio))
            cdf = breakage_model.fracture_energy_cdf(grid, e50, material.sigma, material.Emax_over_E50)
            ax.semilogx(grid, cdf * 100.0, "-", color="k" if k == 0 else f"C{k + 1}",
                        label=f"Eqs. 7-8, d = {d * 1e3:.3g} mm, E50 = {e50:.3g} J/kg (Eq. 10), "
                              f"σ = {material.sigma:.3g}")
        if case.impacts > 1:
            notes.append(f"Eqs. 7-8 are for one stressing event; the scene asks for {case.impacts} impacts")
    else:
        notes.append(f"no model curve: {case_problem}")
    ax.set_xscale("log")
    _plain_log_ticks(ax)
    ax.set_xlabel("absorbed specific energy eEk [J/kg]")
    ax.set_ylabel("proportion broken [%]")
    ax.set_ylim(-2, 102)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title("Proportion broken" + "".join("\n" + note for note in notes), fontsize=9)
    ax.legend(fontsize=7, loc="best")   # a fixed corner hid the DEM point (at 100 % or low on the curve)
    return _save(fig, path), notes


def plot_striker(run: RunData, path):
    table = run.striker
    if not table or _rows(table) == 0:
        raise PlotSkipped("striker.csv is missing or empty (the scene has no striker)")
    t = table["time_s"] * 1e3
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    axes[0].plot(t, table["force_z_N"], "C3-")
    axes[0].set_ylabel("force on the striker, z [N]")
    axes[1].plot(t, table["position_z_m"] * 1e3, "C0-")
    axes[1].set_ylabel("face position z [mm]")
    axes[2].plot(t, table["velocity_z_m_s"], "C2-")
    axes[2].set_ylabel("velocity z [m/s]")
    axes[2].set_xlabel("time [ms]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].set_title("Striker", fontsize=9)
    return _save(fig, path), []


def plot_energy(run: RunData, path):
    table = run.energy
    if not table or _rows(table) == 0:
        raise PlotSkipped("energy.csv is missing or empty")
    t = table["time_s"] * 1e3
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    for name, values in table.items():
        if name.endswith("_J"):
            ax.plot(t, values, "-", lw=2 if name == "total_J" else 1, label=name[:-2].replace("_", " "))
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("energy [J]")
    ax.grid(True, alpha=0.3)
    ax.set_title("Energies of the run (columns of energy.csv)", fontsize=9)
    ax.legend(fontsize=8)
    return _save(fig, path), []


# ---------------------------------------------------------------------------
# key numbers and the index
# ---------------------------------------------------------------------------
def key_numbers(run: RunData, case: ModelCase | None) -> dict:
    """Events, mass balance (resolved + fines of the log vs initial), t10 of the product and of Eq. 23."""
    numbers = {}
    events = run.events
    if events is not None:
        broken = broken_mask(events) if _rows(events) else np.zeros(0, bool)
        numbers["breakage events (rows of breakage_events.csv)"] = _rows(events)
        numbers["body-breakage events"] = int(broken.sum())
        if broken.any():
            numbers["mean t10 of broken particles [%]"] = float(np.mean(events["t10"][broken]) * 100)
    mass = run.mass
    if mass is not None and _rows(mass):
        # mass.csv: resolved + body fines + surface fines at every snapshot (nothing is lost)
        numbers["initial total mass [kg]"] = float(mass["total_mass_kg"][0])
        numbers["final resolved particle mass [kg]"] = float(mass["resolved_mass_kg"][-1])
        numbers["final fines of body breakage [kg]"] = float(mass["body_fines_mass_kg"][-1])
        numbers["final fines of surface breakage (Eq. 15) [kg]"] = float(mass["surface_fines_mass_kg"][-1])
        numbers["mass balance (resolved + fines) / initial - 1"] = \
            float(mass["total_mass_kg"][-1]) / float(mass["total_mass_kg"][0]) - 1.0
    elif run.first_particles is not None and "mass_kg" in run.first_particles:
        # a run folder from before mass.csv: body-breakage fines of the event log only
        fines = float(math.fsum(events["fines_mass_kg"])) if _rows(events) else 0.0
        initial = math.fsum(run.first_particles["mass_kg"])
        resolved = math.fsum(run.last_particles["mass_kg"])
        numbers["initial particle mass [kg]"] = initial
        numbers["final resolved particle mass [kg]"] = resolved
        numbers["fines mass of the event log [kg]"] = fines
        numbers["mass balance (resolved + fines) / initial - 1"] = (resolved + fines) / initial - 1.0
    if case is not None and len(case.class_sizes) == 1:
        d = float(case.class_sizes[0])
        result = case.eq23()
        numbers["Eq. 23 t10 of the product (passing d/10) [%]"] = \
            _passing_at(d / 10, case.sieves, result.cumulative_passing) * 100
        if run.size_distribution and _rows(run.size_distribution):
            passing = [run.size_distribution[name][-1] for name in run.size_distribution
                       if name.startswith("passing_")]
            table_sieves = _sieves_of_table(run.size_distribution)
            value = _passing_at(d / 10, table_sieves, passing) * 100
            numbers["final DEM t10 of the product (passing d/10) [%]"] = value if not math.isnan(value) else \
                (f"n/a: d/10 = {d / 10 * 1e3:.3g} mm lies outside the sieves of size_distribution.csv "
                 f"({min(table_sieves) * 1e3:.3g}-{max(table_sieves) * 1e3:.3g} mm; set output.sieves_mm)")
    return numbers


CAPTIONS = {
    "size_distribution": "product size distribution, cumulative % passing vs size, against Eq. 23",
    "t10": "t10 of broken particles vs eEk/E, against Eq. 21",
    "proportion_broken": "proportion broken vs eEk with the Eq. 4 interval, against Eqs. 7-8",
    "striker": "striker force, position and velocity vs time",
    "energy": "energy terms vs time",
}


def _format(value) -> str:
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def write_index(run: RunData, report: Report) -> pathlib.Path:
    lines = [f"# Report of {run.directory}", ""]
    if run.record:
        r = run.record
        lines += [f"scene `{r.get('scene_name')}` ({r.get('scene_file')}), seed {r.get('seed')}, backend "
                  f"{r.get('backend')} (Taichi arch {r.get('taichi_arch')}), precision {r.get('precision')}, "
                  f"started {r.get('started_utc')}", ""]
    if run.scene_problem:
        lines += [f"Note: {run.scene_problem}", ""]
    lines += ["## Key numbers", "", "| quantity | value |", "|---|---|"]
    lines += [f"| {k} | {_format(v)} |" for k, v in report.numbers.items()]
    if "initial total mass [kg]" in report.numbers:
        lines += ["", "Mass balance (mass.csv): resolved particles + unresolved fines of body breakage "
                  "(Eqs. 16-18) + fines of surface breakage (Eq. 15), first vs last snapshot."]
    elif "initial particle mass [kg]" in report.numbers:
        lines += ["", "Mass balance: resolved = Σ mass_kg of the last particle snapshot, initial = of the "
                  "first; fines = Σ fines_mass_kg of breakage_events.csv (body breakage). Mass lost by "
                  "surface breakage (Eq. 15) is not in the event log, so it shows as a shortfall."]
    lines += ["", "## Plots", ""]
    for name, path in report.plots.items():
        lines.append(f"- [{path.name}]({path.name}): {CAPTIONS[name]}")
        lines += [f"  - {note}" for note in report.notes.get(name, [])]
    if report.skipped:
        lines += ["", "## Skipped", ""]
        lines += [f"- {name}: {reason}" for name, reason in report.skipped.items()]
    path = report.out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def make_report(directory, out=None) -> Report:
    """Write the plots and ``report.md`` of the run in ``directory`` into ``out`` (default DIR/report)."""
    run = load_run(directory)
    out = pathlib.Path(out) if out is not None else run.directory / "report"
    out.mkdir(parents=True, exist_ok=True)
    try:
        case, case_problem = model_case(run), None
    except PlotSkipped as exc:
        case, case_problem = None, str(exc)
    makers = {
        "size_distribution": lambda p: plot_size_distribution(run, case, case_problem, p),
        "t10": lambda p: plot_t10(run, case, case_problem, p),
        "proportion_broken": lambda p: plot_proportion_broken(run, case, case_problem, p),
        "striker": lambda p: plot_striker(run, p),
        "energy": lambda p: plot_energy(run, p),
    }
    plots, skipped, notes = {}, {}, {}
    for name in PLOT_NAMES:
        path = out / f"{name}.png"
        try:
            plots[name], notes[name] = makers[name](path)
        except PlotSkipped as exc:
            skipped[name] = str(exc)
            path.unlink(missing_ok=True)       # no stale plot from an earlier report
    report = Report(out, plots, skipped, key_numbers(run, case), notes, out / "report.md")
    write_index(run, report)
    return report
