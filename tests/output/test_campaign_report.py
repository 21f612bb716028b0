"""The campaign report's checks on synthetic campaigns drawn from the model itself (no Taichi).

Each synthetic test draws its particle's fracture energy from Eqs. 7-8 at
the E50 of Eq. 10, breaks when E ≤ eEk, with t10 of Eq. 21 (k consistent
with Eq. 20) and the product B(s/d; t10) of Eq. 16; a survivor loses ξ of
Eq. 15 as products of Eq. 19.  Drawn from the model, the three checks must
pass (their levels: 1 % for the proportion, 3 SE, and 0.1 % per sieve, so
a seeded draw passes unless it is one of the rare tails; the seed is fixed);
drawn from a model with E50 25 % higher, the proportion check must fail;
with b' 50 % higher, the t10 and product checks must.  N = 1000 tests per
energy (the size the issue asks of a campaign).
"""

import csv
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


def _write_campaign(directory, seed, E50_factor=1.0, b_prime_factor=1.0):
    scene = load_scene(SCENE, overrides=[f"campaign.replicates = {N}"])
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
        for r in range(N):
            broken = E[r] <= absorbed
            t10 = float(model.t10_particle(absorbed, E[r], material.A, b_prime, k)) if broken else ""
            if broken:
                passing = model.progeny_cdf(sieves / d, t10, parent_size=d, D_star=material.D_star, eta=material.eta)
            else:
                passing = xi * surface + np.where(d * (1 - xi) ** (1 / 3) <= sieves, 1 - xi, 0.0)
            products.append(passing)
            rows.append(dict(test=len(rows), size_class=0, sieve_upper_mm=31.5, sieve_lower_mm=26.5,
                             specific_energy_J_kg=energy, replicate=r, broken_at_impact=1 if broken else "",
                             particle_id=len(rows), outcome="body_breakage" if broken else "unbroken",
                             stressing_events=1, last_specific_energy_J_kg=absorbed,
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
    for name, factors in (("model", {}), ("E50+25%", dict(E50_factor=1.25)), ("b'+50%", dict(b_prime_factor=1.5))):
        folder = _write_campaign(base / name.replace("'", "p").replace("%", "pc"), seed=7, **factors)
        out[name] = make_campaign_report(folder)
    return out


def test_a_campaign_drawn_from_the_model_passes_every_check(reports):
    assert reports["model"].verdicts == {"proportion_broken": "PASS", "t10": "PASS", "product": "PASS"}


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
