"""A campaign run end to end: one test per cell, its rows, its products, its report.

The bundled campaign's small form with every test run to its striker's
rebound (1.5 ms): 3 energies × 4 granulite particles of 31.5×26.5 mm under
5 kg strikers, replaced at the end of loading.  Checks what the campaign
promises, each exactly or to round-off: every test is the same test until
its particle breaks (the survivors of a series absorb the same eEk), the
absorbed energy is the particle's share of the drop energy (within the
2.5 % the loading work allows at this step, tests/engine/test_drop_weight_mesh.py),
each cell keeps its particle's mass (fragments, fines and surface products),
the series' product is the mean of its tests', and the report reads it.
"""

import csv
import math

import numpy as np
import pytest
from support.paths import REPO

from breakdem import model

pytestmark = pytest.mark.taichi

SCENE = REPO / "scenes" / "drop_weight_campaign.toml"
_RUN = {}


def _rows(path):
    with open(path) as handle:
        return list(csv.DictReader(handle))


def _small_campaign(tmp_path_factory, ti_arch, name, overrides):
    """The bundled campaign's small form with ``overrides``, run in a folder of its own: (folder, RunResult)."""
    from breakdem.run.runner import run_scene

    if ti_arch != "cpu":
        pytest.skip("a whole campaign run: cpu only (its kernels are the engine's, tested on every backend)")
    out = tmp_path_factory.mktemp(name)
    return out, run_scene(SCENE, out=out, arch=ti_arch, small=True, progress=False, overrides=overrides)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory, ti_arch):
    return _small_campaign(tmp_path_factory, ti_arch, "campaign", ["stop.max_duration_s = 1.5e-3"])


def test_every_test_ends_and_has_its_row(campaign):
    out, result = campaign
    assert result.stop_reason == "every striker rebounded (1 impact(s) per test)"
    tests = _rows(out / "tests.csv")
    assert [int(r["test"]) for r in tests] == list(range(12))
    assert [float(r["specific_energy_J_kg"]) for r in tests] == [60.0] * 4 + [120.0] * 4 + [250.0] * 4
    for r in tests:
        broken = r["outcome"] == "body_breakage"
        assert (r["broken_at_impact"] == "1") == broken
        assert broken or int(r["stressing_events"]) == 1        # every survivor was struck once
    assert sum(r["outcome"] == "body_breakage" for r in tests) >= 1


def test_the_tests_of_a_series_absorb_the_share_of_the_drop_energy(campaign):
    out, _ = campaign
    tests = _rows(out / "tests.csv")
    share = float(model.energy_share(model.stiffness_ratio(7.0e10, 0.25, 2.08e11, 0.3)))
    for energy in (60.0, 120.0, 250.0):
        # replaced at the end of loading: broken or not, each test's eEk is its whole loading work
        absorbed = np.array([float(r["last_specific_energy_J_kg"]) for r in tests
                             if float(r["specific_energy_J_kg"]) == energy])
        np.testing.assert_allclose(absorbed, absorbed[0], rtol=1e-9)       # the same test in every cell
        np.testing.assert_allclose(absorbed, share * energy, rtol=2.5e-2)


def test_each_cell_keeps_its_mass_and_the_series_product_is_its_tests_mean(campaign):
    out, _ = campaign
    tests = _rows(out / "tests.csv")
    per_test = _rows(out / "test_products.csv")
    series = _rows(out / "campaign_products.csv")
    sieves = [k for k in per_test[0] if k.startswith("passing_")]
    for row in series:
        mine = [int(r["test"]) for r in tests if r["specific_energy_J_kg"] == row["specific_energy_J_kg"]]
        mean = np.mean([[float(per_test[c][k]) for k in sieves] for c in mine], axis=0)
        np.testing.assert_allclose([float(row[k]) for k in sieves], mean, rtol=0, atol=1e-12)
        assert int(row["broken"]) == sum(tests[c]["outcome"] == "body_breakage" for c in mine)
    for r in per_test:
        passing = np.array([float(r[k]) for k in sieves])
        assert passing[0] == pytest.approx(1.0, abs=1e-12) and np.all(np.diff(passing) <= 1e-15)


def test_the_report_of_a_campaign_has_a_verdict_per_check(campaign, tmp_path):
    from breakdem.cli import main

    out, _ = campaign
    assert main(["report", str(out), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    for check in ("proportion_broken", "t10", "product"):
        assert f"- **{check}**: " in text
    checks = _rows(tmp_path / "campaign_checks.csv")
    proportion = [r for r in checks if r["check"] == "proportion_broken"]
    assert len(proportion) == 3 and all(float(r["P_dem"]) == int(r["broken"]) / 4 for r in proportion)
    assert (tmp_path / "campaign_proportion_broken.png").is_file()
    assert (tmp_path / "campaign_test_view.png").stat().st_size > 10_000     # the rendered before/after view
    assert math.isfinite(float(proportion[0]["eEk_J_kg"]))


@pytest.fixture(scope="module")
def repeated(tmp_path_factory, ti_arch):
    return _small_campaign(tmp_path_factory, ti_arch, "repeated", ["campaign.impacts = 2", "stop.max_duration_s = 4e-3"])


def test_repeated_impacts_strike_the_survivors_again_and_keep_the_first_impact_products(repeated):
    """impacts = 2: after the first impact the broken tests are done and every survivor is put
    back on its anvil and struck again (no wait for the cells to come to rest); the products as
    the first impact left them are kept for the report's product check."""
    out, result = repeated
    assert result.stop_reason.startswith("every striker rebounded (2 impact(s) per test")
    tests = _rows(out / "tests.csv")
    at = [r["broken_at_impact"] for r in tests]
    assert set(at) <= {"", "1", "2"} and "1" in at
    for r in tests:
        if r["broken_at_impact"] != "1":         # survived the first: a second impact, or broken by it
            assert r["broken_at_impact"] == "2" or int(r["stressing_events"]) >= 2, r
    first = _rows(out / "test_products_first_impact.csv")
    final = _rows(out / "test_products.csv")
    assert [int(r["test"]) for r in first] == list(range(len(tests)))
    for r, f, t in zip(first, final, tests):
        passing = np.array([float(v) for k, v in r.items() if k != "test"])
        assert np.all(np.diff(passing) <= 1e-12) and passing[0] == pytest.approx(1.0)
        if t["broken_at_impact"] == "2":         # whole after the first impact, broken by the second
            assert float(list(r.values())[2]) < float(list(f.values())[2])


def test_the_report_of_repeated_impacts_checks_them(repeated, tmp_path):
    from breakdem.output.campaign_report import make_campaign_report

    out, _ = repeated
    report = make_campaign_report(out, tmp_path / "report")
    assert report.verdicts["repeated_impacts"] != "NOT APPLICABLE: one impact per test"
    rows = _rows(tmp_path / "report" / "campaign_checks.csv")
    impacts = {r["impact"] for r in rows if r["check"] == "repeated_impacts"}
    assert impacts == {"1", "2"}


def test_overwrite_clears_everything_a_campaign_run_wrote(repeated, tmp_path):
    """``--overwrite`` deletes what a run wrote: a campaign's tables too (a stale tests.csv would make
    ``breakdem report`` read the next run in the folder as a campaign)."""
    import shutil

    from breakdem.output import run_folder

    out, _ = repeated
    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    (copy / "my_notes.txt").write_text("kept")
    assert (copy / "tests.csv").is_file() and (copy / "test_products_first_impact.csv").is_file()
    run_folder.prepare_new_run_folder(copy, overwrite=True)
    # (the folder's lock file stays: a lock, not output)
    assert sorted(p.name for p in copy.iterdir() if p.name != ".lock") == ["my_notes.txt"]
