"""The campaign report's checks on synthetic campaigns drawn from the model itself (no Taichi).

Each synthetic test draws its particle's fracture energy from Eqs. 7-8 at
the E50 of Eq. 10, breaks when E ≤ eEk, with t10 of Eq. 21 (k consistent
with Eq. 20) and the product B(s/d; t10) of Eq. 16; a survivor loses ξ of
Eq. 15 as products of Eq. 19.  Drawn from the model, the three checks must
pass (their levels: 1 % for the proportion, 3 SE, and 0.1 % per sieve, so
a seeded draw passes unless it is one of the rare tails; the seed is fixed);
drawn from a model with E50 25 % higher, the proportion check must fail;
with b' 50 % higher, the t10 and product checks must; with 4 impacts the
repeated-impact check must pass, and fail with γ 60 % higher.  N = 1000
tests per energy (the size the issue asks of a campaign).
"""

import csv
import itertools
import json
import math

import numpy as np
import pytest
from support.paths import REPO

from breakdem import model
from breakdem.output import run_record
from breakdem.output.campaign_report import make_campaign_report
from breakdem.output.tables import TEST_COLUMNS, sieve_columns, write_whole
from breakdem.scene import load_scene

SCENE = REPO / "scenes" / "drop_weight_campaign.toml"
N = 1000


def _write_campaign(directory, seed, E50_factor=1.0, b_prime_factor=1.0, impacts=1, gamma_factor=1.0):
    scene = load_scene(SCENE, overrides=[f"campaign.replicates = {N}", f"campaign.impacts = {impacts}"])
    directory.mkdir(parents=True, exist_ok=True)
    record = run_record(scene, backend="cpu", taichi_arch="x64", precision="f64", seed=1,
                        extra={"scene_dir": str(SCENE.parent)})
    (directory / "run.json").write_text(json.dumps(record, default=str))
    spec = scene.materials["granulite"]
    material = spec.model
    ratio = float(model.stiffness_ratio(spec.young_modulus, spec.poisson_ratio))
    share = float(model.energy_share(ratio))
    d = math.sqrt(31.5e-3 * 26.5e-3)
    e50 = E50_factor * float(model.median_fracture_energy(d, material.E_inf, material.d0, material.phi,
                                                          stiffness_ratio=ratio))
    b_prime = b_prime_factor * material.b_prime
    sieves = d * (1 + 1e-9) * 2.0 ** (-0.5 * np.arange(12))
    rng = np.random.default_rng(seed)
    rows, products = [], []
    for j, energy in enumerate(scene.campaign.specific_energies):
        absorbed = share * energy
        E = model.fracture_energy_inverse_cdf(rng.random(N), e50, material.sigma)
        k = float(model.eq21_k(absorbed, e50, material.sigma, material.Emax_over_E50, b_prime=b_prime,
                               k=material.k))
        xi = float(model.surface_mass_loss(d, absorbed, material.kappa))
        surface = model.surface_products_cdf(sieves, material.dA, material.lambda_)
        gamma = gamma_factor * material.gamma
        for r in range(N):
            # repeated impacts at the same eEk: a survivor's E falls by Eqs. 11-12 at each
            fracture, survived = E[r], 0
            while fracture > absorbed and survived < impacts:
                fracture *= 1.0 - float(model.damage(absorbed / fracture, gamma))
                survived += 1
            broken = survived < impacts
            impact = survived + 1 if broken else ""
            E[r] = fracture if broken else E[r]
            t10 = float(model.t10_particle(absorbed, E[r], material.A, b_prime, k)) if broken else ""
            if broken:
                passing = model.progeny_cdf(sieves / d, t10, parent_size=d, D_star=material.D_star, eta=material.eta)
            else:
                passing = xi * surface + np.where(d * (1 - xi) ** (1 / 3) <= sieves, 1 - xi, 0.0)
            products.append(passing)
            rows.append(dict(test=len(rows), size_class=0, sieve_upper_mm=31.5, sieve_lower_mm=26.5,
                             specific_energy_J_kg=energy, replicate=r, broken_at_impact=impact,
                             particle_id=len(rows), outcome="body_breakage" if broken else "unbroken",
                             stressing_events=survived + int(broken), last_specific_energy_J_kg=absorbed,
                             fracture_energy_J_kg=E[r], damage=0.0, sampled_fracture_energy_J_kg=E[r],
                             diameter_m=d, time_s="", t10=t10, progeny_count="", fines_mass_kg="",
                             surface_mass_lost_kg=""))
    write_whole(directory / "tests.csv", TEST_COLUMNS, rows)
    names = sieve_columns(sieves)[1:]
    write_whole(directory / "test_products.csv", ("test",) + names,
                [{"test": c} | dict(zip(names, p)) for c, p in enumerate(products)])
    return directory


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    base = tmp_path_factory.mktemp("campaigns")
    out = {}
    for name, factors in (("model", {}), ("E50+25%", {"E50_factor": 1.25}), ("b'+50%", {"b_prime_factor": 1.5}),
                          ("4 impacts", {"impacts": 4}), ("4 impacts, gamma x1.6", {"impacts": 4, "gamma_factor": 1.6})):
        folder = _write_campaign(base / "".join(c if c.isalnum() else "_" for c in name), seed=7, **factors)
        out[name] = make_campaign_report(folder)
    return out


def test_a_campaign_drawn_from_the_model_passes_every_check(reports):
    assert reports["model"].verdicts == {"proportion_broken": "PASS", "t10": "PASS", "product": "PASS",
                                         "repeated_impacts": "NOT APPLICABLE: one impact per test"}


def test_repeated_impacts_follow_eqs_13_14_and_a_wrong_gamma_fails(reports):
    """Survivors damaged by Eq. 12 at each of 4 impacts: the cumulative proportion broken is Eqs. 13-14's
    (the model's closed form, a numpy function of its own) within the 99 % interval at every impact;
    drawn with γ 60 % higher, the later impacts break fewer and the check fails."""
    assert reports["4 impacts"].verdicts["repeated_impacts"] == "PASS"
    assert reports["4 impacts"].verdicts["proportion_broken"] == "PASS"    # the first impact is as before
    assert reports["4 impacts, gamma x1.6"].verdicts["repeated_impacts"].startswith("FAIL")
    rows = [r for r in reports["4 impacts"].checks if r["check"] == "repeated_impacts"]
    assert [r["impact"] for r in rows] == [1, 2, 3, 4] * 3
    assert all(a["P_dem"] <= b["P_dem"] for a, b in itertools.pairwise(rows) if b["impact"] > 1)


def test_a_wrong_median_fracture_energy_fails_the_proportion_check(reports):
    assert reports["E50+25%"].verdicts["proportion_broken"].startswith("FAIL")


def test_a_wrong_b_prime_fails_the_t10_and_product_checks(reports):
    verdicts = reports["b'+50%"].verdicts
    assert verdicts["t10"].startswith("FAIL") and verdicts["product"].startswith("FAIL")
    assert verdicts["proportion_broken"] == "PASS"      # b' does not change who breaks


def test_the_report_lists_each_series_with_its_numbers(reports):
    report = reports["model"]
    text = report.index.read_text()
    assert "| 0 | 60 | 1000 |" in text and "- **proportion_broken**: PASS" in text
    with open(report.out / "campaign_checks.csv") as handle:
        rows = list(csv.DictReader(handle))
    proportion = [r for r in rows if r["check"] == "proportion_broken"]
    assert [float(r["energy_J_kg"]) for r in proportion] == [60.0, 120.0, 250.0]
    for r in proportion:
        assert abs(float(r["P_dem"]) - float(r["P_model"])) <= float(r["half_width"])
