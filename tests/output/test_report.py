"""``breakdem report``: plots of a run folder and the numbers of its index.

The run folders are synthetic but consistent: the bundled projectile scene
(ten 4.75-4.0 mm granulite particles at 100 J/kg) with breakage on, written
with the run's own writer (RunOutput, run_record), four particles broken
into progeny whose mass plus the logged fines equals the parent's.  No
Taichi is needed.
"""

from __future__ import annotations

import math
import pathlib
import struct
import subprocess
import sys

import numpy as np
import pytest

from breakdem import materials, model
from breakdem.cli import main
from breakdem.output import RunOutput, run_record
from breakdem.output.report import broken_mask, make_report, read_table
from breakdem.scene import load_scene
from support.paths import REPO

ROOT = REPO
SCENE = ROOT / "scenes" / "projectile_target.toml"
DENSITY = 2700.0                  # the scene's granulite
DIAMETER = 0.0044                 # inside the 4.75-4.0 mm class
PARENT_MASS = DENSITY * math.pi / 6 * DIAMETER ** 3
BROKEN = (0, 1, 2, 3)             # ids of the broken particles
FINES_FRACTION = 0.125            # of each parent's mass, logged as fines (exact in binary)


def _snapshot(ids, diameters, masses, generation):
    n = len(ids)
    return {"position": np.c_[np.arange(n) * 0.01, np.zeros(n), np.full(n, 0.01)], "radius": diameters / 2,
            "id": np.asarray(ids), "mass": masses, "generation": np.asarray(generation)}


def write_run(directory, *, breakage=True, fines_fraction=FINES_FRACTION, outcome_rows=False,
              tables=("striker", "energy", "size_distribution", "events"), lost_mass=0.0):
    """A run folder of the projectile scene: first and last snapshot, tables, run.json."""
    scene = load_scene(SCENE, overrides=[f"breakage.enabled={'true' if breakage else 'false'}"])
    out = RunOutput(directory, sieves_m=scene.output.sieves)
    out.write_run_json(run_record(scene, backend="cpu", taichi_arch="x64", precision="f64", seed=3,
                                  extra={"scene_dir": str(SCENE.parent)}))
    ids = np.arange(10)
    d0 = np.full(10, DIAMETER)
    m0 = np.full(10, PARENT_MASS)
    out.snapshot(0.0, _snapshot(ids, d0, m0, np.zeros(10)))
    # Each broken parent: two progeny of equal mass sharing (1 - fines) of the parent's mass.
    kept = [i for i in ids if i not in BROKEN]
    progeny_mass = PARENT_MASS * (1 - fines_fraction) / 2
    progeny_d = (6 * progeny_mass / (math.pi * DENSITY)) ** (1 / 3)
    final_ids = kept + list(range(10, 10 + 2 * len(BROKEN)))
    final_d = np.r_[np.full(len(kept), DIAMETER), np.full(2 * len(BROKEN), progeny_d)]
    final_m = np.r_[np.full(len(kept), PARENT_MASS), np.full(2 * len(BROKEN), progeny_mass)]
    final_m[0] -= lost_mass
    out.snapshot(2e-4, _snapshot(final_ids, final_d, final_m, [0] * len(kept) + [1] * 2 * len(BROKEN)))
    if "size_distribution" in tables:
        out.record_size_distribution(0.0, d0, m0)
        out.record_size_distribution(2e-4, final_d, final_m,
                                     fines=(np.full(len(BROKEN), 5e-4), np.full(len(BROKEN), PARENT_MASS * fines_fraction)))
    if "mass" in tables:   # the runner's mass balance: lost_mass is surface breakage here
        out.record_mass(0.0, math.fsum(m0))
        out.record_mass(2e-4, math.fsum(final_m), len(BROKEN) * PARENT_MASS * fines_fraction, lost_mass)
    if "striker" in tables:
        for t in np.linspace(0, 2e-4, 5):
            out.record_striker(float(t), 0.03 - t, -1.0, 100.0 * t / 2e-4)
    if "energy" in tables:
        for t in (0.0, 2e-4):
            out.record_energy(t, {"kinetic_translational": 0.01, "total": 0.01})
    if "events" in tables:
        out.ensure_tables()
        rows = []
        for k, pid in enumerate(BROKEN):
            rows.append(dict(time_s=1e-4, particle_id=pid, parent_id=-1, generation=0, diameter_m=DIAMETER,
                             specific_energy_J_kg=80.0 + k, fracture_energy_J_kg=40.0 + 10 * k,
                             outcome="broken", t10=t10_of_event(k), progeny_count=2,
                             fines_mass_kg=PARENT_MASS * fines_fraction))
        if outcome_rows:   # a log that also records stressing events without breakage
            for pid in range(4, 10):
                rows.append(dict(time_s=1e-4, particle_id=pid, parent_id=-1, generation=0, diameter_m=DIAMETER,
                                 specific_energy_J_kg=80.0, fracture_energy_J_kg=200.0, outcome="unbroken",
                                 t10=0.0, progeny_count=0, fines_mass_kg=0.0))
        out.record_events(rows)
    return directory


def t10_of_event(k):
    """Eq. 21 t10 (k = 0.95) of the k-th broken particle of the synthetic log (eEk = 80 + k, E = 40 + 10 k J/kg)."""
    granulite = materials.get("Pedra Sul granulite")
    return float(model.t10_particle(80.0 + k, 40.0 + 10 * k, granulite.A, granulite.b_prime, 0.95))


def png_size(path) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk; fails unless the file is a PNG."""
    data = pathlib.Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_full_run_gives_every_plot_and_the_right_numbers(tmp_path):
    run = write_run(tmp_path / "run")
    report = make_report(run)
    assert sorted(report.plots) == sorted(["size_distribution", "t10", "proportion_broken", "striker", "energy"])
    assert report.skipped == {}
    for path in report.plots.values():
        width, height = png_size(path)
        assert width >= 600 and height >= 400          # 120 dpi of 7x5 in figures: 840x600
    numbers = report.numbers
    assert numbers["body-breakage events"] == len(BROKEN)
    initial = 10 * PARENT_MASS
    assert numbers["initial particle mass [kg]"] == pytest.approx(initial, rel=1e-14)
    assert numbers["fines mass of the event log [kg]"] == pytest.approx(4 * FINES_FRACTION * PARENT_MASS, rel=1e-14)
    # resolved + fines = initial by construction: only round-off remains
    assert abs(numbers["mass balance (resolved + fines) / initial - 1"]) < 1e-13
    mean_t10 = np.mean([t10_of_event(k) for k in range(len(BROKEN))]) * 100
    assert numbers["mean t10 of broken particles [%]"] == pytest.approx(mean_t10, rel=1e-12)
    index = report.index.read_text()
    for path in report.plots.values():
        assert f"]({path.name})" in index
    assert "| body-breakage events | 4 |" in index


def test_mass_balance_shows_missing_mass(tmp_path):
    lost = 0.01 * PARENT_MASS
    report = make_report(write_run(tmp_path / "run", lost_mass=lost))
    expected = -lost / (10 * PARENT_MASS)     # -0.1 %
    assert report.numbers["mass balance (resolved + fines) / initial - 1"] == pytest.approx(expected, rel=1e-9)
    assert "surface breakage (Eq. 15) is not in the event log" in report.index.read_text()


def test_mass_balance_from_the_mass_table_counts_surface_breakage(tmp_path):
    """With mass.csv (written by the runner) the surface-breakage mass is part of the balance."""
    lost = 0.01 * PARENT_MASS
    run = write_run(tmp_path / "run", lost_mass=lost,
                    tables=("striker", "energy", "size_distribution", "events", "mass"))
    numbers = make_report(run).numbers
    assert numbers["initial total mass [kg]"] == pytest.approx(10 * PARENT_MASS, rel=1e-14)
    assert numbers["final fines of surface breakage (Eq. 15) [kg]"] == pytest.approx(lost, rel=1e-14)
    assert numbers["final fines of body breakage [kg]"] == pytest.approx(4 * FINES_FRACTION * PARENT_MASS, rel=1e-14)
    assert abs(numbers["mass balance (resolved + fines) / initial - 1"]) < 1e-13
    assert "initial particle mass [kg]" not in numbers          # the event-log fallback is not used


def test_t10_numbers_against_eq23_and_the_table(tmp_path):
    report = make_report(write_run(tmp_path / "run"))
    scene = load_scene(SCENE)
    granulite = materials.get("Pedra Sul granulite")
    # Eq. 23 at Ek = 100 J/kg on the 4.75-4.0 mm class (e from kp/ks of 70 GPa / 0.25 against steel)
    sieves = np.r_[0.00475, model.root2_series(0.004, 0.004 / 64)]
    weights = np.zeros(len(sieves))
    weights[0] = 1.0
    result = model.single_stressing_event(granulite, sieves, weights, 100.0,
                                          stiffness_ratio=model.stiffness_ratio(7.0e10, 0.25))
    d = math.sqrt(0.00475 * 0.004)
    # d/10 = 0.436 mm lies between two √2 sieves: log-linear interpolation, as the report does
    expected = np.interp(math.log(d / 10), np.log(sieves[::-1]), result.cumulative_passing[::-1]) * 100
    assert report.numbers["Eq. 23 t10 of the product (passing d/10) [%]"] == pytest.approx(expected, rel=1e-12)
    # The run's table has sieves 5.6 4.75 4.0 2.0 mm: d/10 is below the finest, so no value (NaN)
    assert scene.output.sieves[-1] > d / 10
    assert report.numbers["final DEM t10 of the product (passing d/10) [%]"].startswith(
        "n/a: d/10 = 0.436 mm lies outside the sieves")


def test_proportion_broken_counts_initial_particles_or_binned_events(tmp_path):
    from breakdem.output.report import load_run, model_case, proportion_broken_data

    run = load_run(write_run(tmp_path / "broken_only"))
    case = model_case(run)
    energy, nb, n, _ = proportion_broken_data(run, case)
    assert (nb.tolist(), n.tolist()) == ([4], [10])
    # e·Ek: Eq. 9 with kp/ks of the granulite against steel
    assert energy[0] == pytest.approx(100.0 * float(model.energy_share(model.stiffness_ratio(7.0e10, 0.25))))
    run = load_run(write_run(tmp_path / "with_unbroken", outcome_rows=True))
    assert broken_mask(run.events).tolist() == [True] * 4 + [False] * 6
    energy, nb, n, how = proportion_broken_data(run, model_case(run))
    assert nb.sum() == 4 and n.sum() == 10 and "binned" in how


def test_missing_data_skips_plots_and_says_why(tmp_path):
    run = write_run(tmp_path / "run", breakage=False, tables=("striker",))
    report = make_report(run, out=tmp_path / "plots")
    assert sorted(report.plots) == ["striker"]
    assert "size_distribution.csv is missing" in report.skipped["size_distribution"]
    assert "energy.csv is missing" in report.skipped["energy"]
    for name in ("t10", "proportion_broken"):
        assert "breakage is off" in report.skipped[name]
        assert not (tmp_path / "plots" / f"{name}.png").exists()
    index = report.index.read_text()
    assert "## Skipped" in index and "- t10: breakage is off" in index


def test_no_events_with_breakage_on_skips_t10_only(tmp_path):
    run = write_run(tmp_path / "run", tables=("size_distribution",))
    (run / "breakage_events.csv").write_text(
        "time_s,particle_id,parent_id,generation,diameter_m,specific_energy_J_kg,fracture_energy_J_kg,"
        "outcome,t10,progeny_count,fines_mass_kg\n")
    report = make_report(run)
    assert "no body-breakage event" in report.skipped["t10"]
    assert "proportion_broken" in report.plots        # 0 of 10 broken is a result
    assert read_table(run / "breakage_events.csv")["t10"].size == 0


def test_cli_report_and_bad_folder(tmp_path, capsys):
    run = write_run(tmp_path / "run", breakage=False, tables=("striker", "size_distribution"))
    assert main(["report", str(run), "--out", str(tmp_path / "r")]) == 0
    printed = capsys.readouterr().out
    assert "wrote" in printed and "skipped t10: breakage is off" in printed
    assert (tmp_path / "r" / "report.md").is_file()
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "no such run folder" in capsys.readouterr().err


def test_report_imports_no_taichi(tmp_path):
    run = write_run(tmp_path / "run")
    code = ("import sys; from breakdem.output.report import make_report; "
            f"make_report({str(run)!r}); assert 'taichi' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_readme_first_command_runs_a_bundled_scene_and_names_its_series():
    """The README's first command runs a scene that exists, and the series it names is that run's."""
    import re
    import shlex

    readme = (ROOT / "README.md").read_text()
    command = next(line for line in readme.splitlines() if line.startswith("python3 -m venv"))
    run = shlex.split(command.split("&&")[-1])
    assert run[:2] == ["breakdem", "run"] and (ROOT / run[2]).is_file()
    out = run[run.index("--out") + 1]
    assert re.search(rf"The ParaView series is `{re.escape(out)}/particles\.pvd`", readme)
    assert f"breakdem report {out}" in readme


def test_readme_main_job_numbers_are_the_scenes(capsys):
    """The README's words about the main job: breakage on, 200 J/kg, P = 70 % by Eqs. 7-10 for
    the 31.5x26.5 mm class (what `breakdem model` prints), γ = 3.5 assumed in the scene."""
    from breakdem.cli import main

    readme = (ROOT / "README.md").read_text()
    scene = load_scene(ROOT / "scenes" / "drop_weight_single.toml")
    assert scene.breakage.enabled and scene.striker().impact_energy == 200.0
    assert "200 J/kg" in readme and "70 % chance of breaking" in readme and "γ = 3.5" in readme
    assert scene.materials["granulite"].model.gamma == 3.5
    assert main(["model", "--material", "Pedra Sul granulite", "--size-mm", "31.5", "26.5",
                 "--energy-J-kg", "200"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("breakage probability P"))
    assert round(float(line.split()[-1])) == 70


def test_model_case_of_a_bed_takes_its_classes_and_mass_fractions(tmp_path):
    from breakdem.output.report import load_run, model_case

    scene = load_scene(ROOT / "scenes" / "drop_weight_bed.toml")
    out = RunOutput(tmp_path)
    out.write_run_json(run_record(scene, backend="cpu", taichi_arch="x64", precision="f64", seed=7,
                                  extra={"scene_dir": str(ROOT / "scenes")}))
    case = model_case(load_run(tmp_path))
    bed = scene.particles[0]
    classes = len(bed.mass_fractions)
    np.testing.assert_array_equal(case.sieves[:classes + 1], bed.sieves)
    np.testing.assert_array_equal(case.weights[:classes], bed.mass_fractions)
    assert case.weights[classes:].sum() == 0.0
    assert case.impact_energy == scene.striker().impact_energy and case.feed_kind == "bed"
    # Eq. 23 conserves mass: the product fractions sum to the feed's 1 within round-off
    assert case.eq23().weights_after.sum() == pytest.approx(1.0, abs=1e-12)
