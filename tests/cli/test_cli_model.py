"""The ``breakdem model`` subcommand."""

import csv
import shlex

import numpy as np
import pytest

from breakdem import cli
from support.paths import REPO

ROOT = REPO
README_COMMAND = ('breakdem model --material "Pedra Sul granulite" --size-mm 31.5 26.5 '
                  '--energy-J-kg 9 36 90 360')


def run(capsys, argv):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_the_readme_first_command_runs_and_prints_the_table(capsys):
    assert README_COMMAND in (ROOT / "README.md").read_text()
    code, out, err = run(capsys, shlex.split(README_COMMAND)[1:])
    assert code == 0, err
    for text in ("Pedra Sul granulite", "breakage probability P [%]", "t10", "cumulative % passing",
                 "Tavares 2022, Fig. 17 caption", "Tavares 2022, Table 1", "assumed"):
        assert text in out
    probability = [float(v) for v in next(l for l in out.splitlines() if l.startswith("breakage probability")).split()[-4:]]
    # 0.18 % at 9 J/kg, 88 % at 360 J/kg (see tests/model/test_model_batch.py::test_pedra_sul_granulite_fig17)
    assert probability[0] == pytest.approx(0.181, abs=0.002) and probability[-1] == pytest.approx(88.3, abs=0.2)
    assert probability == sorted(probability)


def test_csv_holds_the_same_numbers(capsys, tmp_path):
    path = tmp_path / "out.csv"
    code, out, _ = run(capsys, shlex.split(README_COMMAND)[1:] + ["--csv", str(path), "--sieves", "root4-2"])
    assert code == 0
    rows = list(csv.DictReader(path.open()))
    energies = sorted({float(r["specific_energy_J_kg"]) for r in rows})
    assert energies == [9.0, 36.0, 90.0, 360.0]
    at_360 = [r for r in rows if float(r["specific_energy_J_kg"]) == 360.0]
    assert float(at_360[0]["cumulative_passing_percent"]) == pytest.approx(100.0)
    assert float(at_360[0]["sieve_mm"]) == 31.5 and float(at_360[1]["sieve_mm"]) == 26.5
    passing = np.array([float(r["cumulative_passing_percent"]) for r in at_360])
    assert np.all(np.diff(passing) <= 1e-9)
    # ⁴√2 steps below the class
    sieves = np.array([float(r["sieve_mm"]) for r in at_360])
    np.testing.assert_allclose(sieves[2:] / sieves[1:-1], 2 ** -0.25, rtol=1e-8)
    # the printed table shows the same breakage probability
    printed = next(l for l in out.splitlines() if l.startswith("breakage probability")).split()[-1]
    assert float(at_360[0]["breakage_probability_percent"]) == pytest.approx(float(printed), abs=5e-4)


def test_user_sieves_and_overrides(capsys):
    code, out, _ = run(capsys, ["model", "--material", "karlsruhe quartz", "--size-mm", "4.75", "4.0",
                                "--energy-J-kg", "100", "--sigma", "0.7", "--kappa", "0",
                                "--sieves", "2", "1", "0.5", "8"])
    assert code == 0
    assert "user (command line)" in out
    sieve_rows = [l.split()[0] for l in out.splitlines()[-5:]]
    assert sieve_rows == ["4.75", "4", "2", "1", "0.5"]       # class limits added, 8 mm dropped


@pytest.mark.parametrize("argv, message", [
    (["--material", "Pedra Sul granulit", "--size-mm", "31.5", "26.5", "--energy-J-kg", "9"],
     "did you mean 'Pedra Sul granulite'"),
    (["--material", "Karlsruhe quartz", "--size-mm", "4.75", "4", "--energy-J-kg", "9"], "sigma"),
    (["--material", "Pedra Sul granulite", "--size-mm", "26.5", "31.5", "--energy-J-kg", "9"], "UPPER > LOWER"),
    (["--material", "Pedra Sul granulite", "--size-mm", "31.5", "26.5"], "--energy-J-kg"),
    (["--material", "Pedra Sul granulite", "--energy-J-kg", "9"], "--size-mm"),
    (["--material", "Pedra Sul granulite", "--size-mm", "31.5", "26.5", "--energy-J-kg", "-1"], "≥ 0"),
    (["--material", "Pedra Sul granulite", "--size-mm", "31.5", "26.5", "--energy-J-kg", "9",
      "--sieves", "fine"], "--sieves"),
    (["--material", "Pedra Sul granulite", "--size-mm", "31.5", "26.5", "--energy-J-kg", "9",
      "--sigma", "-2"], "sigma"),
    (["--size-mm", "31.5", "26.5", "--energy-J-kg", "9"], "--material"),
])
def test_clear_errors(capsys, argv, message):
    code, out, err = run(capsys, ["model"] + argv)
    assert code == 2 and message in err and out == ""


def test_list_materials_and_material_file(capsys, tmp_path):
    code, out, _ = run(capsys, ["model", "--list-materials"])
    assert code == 0 and "Pedra Sul granulite" in out.splitlines() and len(out.splitlines()) == 39
    path = tmp_path / "m.toml"
    path.write_text('name = "test rock"\nE_inf_J_kg = 50\nd0_mm = 1\nphi = 1.5\nsigma = 0.8\n'
                    'A_percent = 50\nb_prime = 0.02\nkappa_kg_mm_J = 0\n')
    code, out, _ = run(capsys, ["model", "--material-file", str(path), "--size-mm", "10", "8",
                                "--energy-J-kg", "50"])
    assert code == 0 and "test rock" in out and f"file {path}" in out


def test_a_material_without_kappa_gets_p_and_t10_and_is_told_what_is_missing(capsys, tmp_path):
    """κ (Eq. 15) only matters to the surface loss and the product: P, E50b and t10 are tabulated
    without it (the same values as with κ given), the rest is named as missing."""
    argv = ["model", "--material", "karlsruhe quartz", "--size-mm", "4.75", "4.0", "--energy-J-kg", "50", "100",
            "--sigma", "0.7"]
    code, out, err = run(capsys, argv + ["--csv", str(tmp_path / "p.csv")])
    assert code == 0, err
    assert "has no kappa" in out and "--kappa" in out and "cumulative % passing" not in out
    line = lambda text, o: next(l for l in o.splitlines() if l.startswith(text)).split()[-2:]
    _, with_kappa, _ = run(capsys, argv + ["--kappa", "2e-4", "--dA-mm", "0.3", "--lambda", "1.2"])
    assert "cumulative % passing" in with_kappa
    for text in ("breakage probability P", "t10 of the broken", "median fracture energy of broken"):
        assert line(text, out) == line(text, with_kappa)
    rows = list(csv.DictReader((tmp_path / "p.csv").open()))
    assert len(rows) == 2 and rows[0]["cumulative_passing_percent"] == "" and float(rows[1]["t10_percent"]) > 0
