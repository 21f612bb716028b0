"""The report of a campaign run: its tests held to the model (Tavares 2022), check by check.

``breakdem report DIR`` on a campaign folder (``tests.csv``, written by
:mod:`breakdem.run.campaign_results`) writes, per (size class, energy)
series (checks 1-3 of the first impact):

1. **Proportion broken** against Eqs. 7-8 at the series' measured eEk, E50
   of Eq. 10 for the class's representative size and the particle's
   stiffness against steel (as the DEM samples it): the simulated
   proportion must lie in the Eq. 4 interval of the model's P for the
   series' N at 99 % (z = 2.576).  The same test is applied to the model
   with E50 and σ changed by 10 %, to show whether the campaign is large
   enough to tell them apart (its power).
2. **t10 of the broken** particles: their mean against Eq. 20 at the
   series' eEk (t10 at E50b, the median fracture energy of the broken), within 3
   standard errors of the mean (SE = sd/√Nb; for a few broken the bound is
   Student's t at the same two-sided level, 0.27 %, with Nb − 1 degrees of
   freedom: the SE is itself estimated).
3. **Product** (fraction passing each sieve, all the series' mass together)
   against Eq. 23 for particles that break with their own t10
   (:func:`breakdem.model.per_particle_product`), z = (F − F₂₃)/SE at every
   sieve with SE = sd(F_i)/√N of the tests' own products; |z| ≤ 3.29 at
   every sieve (two-sided 0.1 % per sieve; Student's t with N − 1 degrees of
   freedom for a few tests).  With repeated impacts, the products as the
   first impact left them (``test_products_first_impact.csv``, written when
   the survivors are put back for the second).
4. **Repeated impacts** (``impacts`` > 1): the cumulative proportion
   broken after each impact against Eqs. 13-14 (damage by Eq. 12 with the
   material's γ) at the series' eEk, in the Eq. 4 interval at 99 % at every
   impact; and whether γ 25 % higher would be rejected.

The series' eEk: the absorbed energy of the stressing events that ended in
the first impact, averaged over its tests — every test of a series is the
same test until its particle breaks.  With ``replace_at = "end_of_loading"``
(the reading of Eqs. 20 and 23) a broken particle's event is its whole
loading too, so every test counts; with ``"fracture"`` a broken particle's
eEk is its fracture energy, so only the survivors measure the impact, and
checks 2 and 3 do not apply (the fragments take the rest of the load and
break again: the product is not Eq. 23's single event).

Each check ends with a verdict line (PASS / FAIL / NOT APPLICABLE) in
``report.md``; ``campaign_checks.csv`` has every number; the plots show the
checks, and a rendered 3-D view (pyvista, off-screen) one broken test before
and after.  Imports no Taichi.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import pathlib

import meshio
import numpy as np
import pyvista
from scipy.special import ndtri
from scipy.stats import norm as normal
from scipy.stats import t as student_t

from breakdem import model
from breakdem.output.pvd import read_pvd
from breakdem.output.report import _pyplot, _save, read_table, scene_of_record
from breakdem.output.tables import write_whole

Z_PROPORTION = float(ndtri(0.995))   # Eq. 4 at 99 %
Z_T10 = 3.0                          # 3 SE: two-sided 0.27 % for a large sample
Z_PRODUCT = 3.29                     # two-sided α = 0.001 per sieve for a large sample


def _limit(z, samples):
    """The bound on |mean − expected| / SE with SE estimated from ``samples`` values: Student's t with
    samples − 1 degrees of freedom at the two-sided level of ``z`` (→ z for large samples; a few
    tests have a heavy-tailed SE)."""
    return float(student_t.ppf(1.0 - float(normal.sf(z)), max(samples - 1, 1)))
SENSITIVITY = 0.10                   # the model changes the proportion check should reject


@dataclasses.dataclass
class Series:
    """One (size class, energy) series of the campaign, first impact."""

    size_class: int
    diameter: float                  # representative size sqrt(upper·lower) [m]
    energy: float                    # nominal Ek [J/kg]
    tests: np.ndarray                # row indices into tests.csv
    broken: np.ndarray               # (N,) bool: broke at the first impact
    absorbed: float                  # measured eEk of the series [J/kg]
    broken_at: np.ndarray            # (N,) the impact at which each test's particle broke (NaN: never)
    t10: np.ndarray                  # t10 of the broken (fraction)
    products: np.ndarray             # (N, sieves) the tests' own products, fraction passing
    passing: np.ndarray              # the series' product, fraction passing


@dataclasses.dataclass
class CampaignReport:
    out: pathlib.Path
    plots: dict
    checks: list                     # dicts, one per (check, series[, sieve]) with the numbers
    verdicts: dict                   # check name -> "PASS" | "FAIL" | "NOT APPLICABLE: ..."
    index: pathlib.Path
    skipped: dict = dataclasses.field(default_factory=dict)    # plot name -> why it was not made


def is_campaign(directory) -> bool:
    return (pathlib.Path(directory) / "tests.csv").is_file()


def _numbers(column) -> np.ndarray:
    """A table column as floats, NaN where a cell is empty (e.g. t10 of an unbroken test)."""
    return np.array([math.nan if str(v).strip() == "" else float(v) for v in column], dtype=float)


def load_series(directory, scene):
    """The campaign's series (first impact) from tests.csv and test_products.csv."""
    directory = pathlib.Path(directory)
    tests = read_table(directory / "tests.csv")
    # with repeated impacts, the products as the first impact left them
    first_impact = directory / "test_products_first_impact.csv"
    products = read_table(first_impact if first_impact.is_file() else directory / "test_products.csv")
    sieves = np.array([float(n[len("passing_"):-len("_mm")]) * 1e-3 for n in products if n.startswith("passing_")])
    per_test = np.column_stack([products[n] for n in products if n.startswith("passing_")])
    mode = scene.breakage.replace_at
    broken = np.array([str(o) == "body_breakage" for o in tests["outcome"]])
    broken_at = _numbers(tests["broken_at_impact"])
    first = broken & (broken_at == 1)
    energy = _numbers(tests["last_specific_energy_J_kg"])
    events = _numbers(tests["stressing_events"])
    t10 = _numbers(tests["t10"])
    series = []
    for key in sorted(set(zip(tests["size_class"].astype(int), tests["specific_energy_J_kg"]))):
        rows = np.flatnonzero((tests["size_class"] == key[0]) & (tests["specific_energy_J_kg"] == key[1]))
        # the impact's eEk: unbroken tests with one event; broken ones too when replaced at the end of loading
        measuring = rows[(~broken[rows] & (events[rows] == 1)) | (first[rows] if mode == "end_of_loading" else False)]
        absorbed = float(np.mean(energy[measuring])) if len(measuring) else math.nan
        upper, lower = float(tests["sieve_upper_mm"][rows[0]]) * 1e-3, float(tests["sieve_lower_mm"][rows[0]]) * 1e-3
        series.append(Series(size_class=int(key[0]), diameter=math.sqrt(upper * lower),
                             energy=float(key[1]), tests=rows, broken=first[rows], broken_at=broken_at[rows],
                             absorbed=absorbed,
                             t10=t10[rows][first[rows]], products=per_test[rows],
                             passing=per_test[rows].mean(axis=0)))
    return series, sieves


def _median_energy(material, spec, diameter, E50_factor=1.0):
    ratio = float(model.stiffness_ratio(spec.young_modulus, spec.poisson_ratio))
    return E50_factor * float(model.median_fracture_energy(diameter, material.E_inf, material.d0, material.phi,
                                                           stiffness_ratio=ratio))


def proportion_checks(series, material, spec):
    rows = []
    for s in series:
        n, nb = len(s.broken), int(s.broken.sum())
        row = dict(check="proportion_broken", size_class=s.size_class, energy_J_kg=s.energy, N=n, broken=nb,
                   eEk_J_kg=s.absorbed, P_dem=nb / n)
        if not math.isfinite(s.absorbed):
            rows.append(row | dict(verdict="NOT APPLICABLE: no stressing event measured the impact's eEk"))
            continue
        for label, e50_factor, sigma in (("", 1.0, material.sigma),
                                         ("_E50+10%", 1.0 + SENSITIVITY, material.sigma),
                                         ("_sigma+10%", 1.0, material.sigma * (1.0 + SENSITIVITY))):
            e50 = _median_energy(material, spec, s.diameter, e50_factor)
            p = float(model.fracture_energy_cdf(s.absorbed, e50, sigma, material.Emax_over_E50))
            half = Z_PROPORTION * math.sqrt(p * (1.0 - p) / n)
            inside = abs(nb / n - p) <= half
            if label:       # the changed model: would the same test tell it from the campaign?
                row |= {f"P_model{label}": p, f"rejects{label}": not inside}
            else:
                row |= {"P_model": p, "half_width": half, "inside": inside}
        row["verdict"] = "PASS" if row["inside"] else "FAIL"
        rows.append(row)
    return rows


def t10_checks(series, material, spec, mode):
    rows = []
    for s in series:
        row = dict(check="t10", size_class=s.size_class, energy_J_kg=s.energy, broken=len(s.t10), eEk_J_kg=s.absorbed)
        if mode != "end_of_loading":
            rows.append(row | dict(verdict="NOT APPLICABLE: replace_at = 'fracture' (t10 at eEk = E, Eq. 22)"))
            continue
        if len(s.t10) < 2 or not math.isfinite(s.absorbed):
            rows.append(row | dict(verdict="NOT APPLICABLE: fewer than 2 broken"))
            continue
        e50 = _median_energy(material, spec, s.diameter)
        e50b = float(model.median_fracture_energy_of_broken(s.absorbed, e50, material.sigma, material.Emax_over_E50))
        expected = float(model.t10_continuum(s.absorbed, e50b, material.A, material.b_prime))
        mean, se = float(np.mean(s.t10)), float(np.std(s.t10, ddof=1) / math.sqrt(len(s.t10)))
        z = (mean - expected) / se if se > 0 else math.inf * np.sign(mean - expected)
        limit = _limit(Z_T10, len(s.t10))
        rows.append(row | dict(t10_dem=mean, t10_se=se, t10_eq20=expected, E50b_J_kg=e50b, z=z, limit=limit,
                               verdict="PASS" if abs(z) <= limit else "FAIL"))
    return rows


def product_checks(series, sieves, material, spec, mode):
    rows = []
    for s in series:
        base = dict(check="product", size_class=s.size_class, energy_J_kg=s.energy, N=len(s.broken),
                    eEk_J_kg=s.absorbed)
        if mode != "end_of_loading":
            rows.append(base | dict(verdict="NOT APPLICABLE: replace_at = 'fracture' (progeny break again: "
                                            "not Eq. 23's single event)"))
            continue
        if not math.isfinite(s.absorbed):
            rows.append(base | dict(verdict="NOT APPLICABLE: no stressing event measured the impact's eEk"))
            continue
        expected = model.per_particle_product(material, s.diameter, sieves, s.absorbed,
                                              _median_energy(material, spec, s.diameter))
        se = np.std(s.products, axis=0, ddof=1) / math.sqrt(len(s.broken)) if len(s.broken) > 1 \
            else np.zeros(len(sieves))
        limit = _limit(Z_PRODUCT, len(s.broken))
        for k, sieve in enumerate(sieves):
            difference = s.passing[k] - expected[k]
            if se[k] > 0:
                z = difference / se[k]
            else:
                z = 0.0 if abs(difference) <= 1e-12 else math.inf * np.sign(difference)
            rows.append(base | dict(sieve_mm=sieve * 1e3, passing_dem=s.passing[k], passing_eq23=expected[k],
                                    se=se[k], z=z, limit=limit, verdict="PASS" if abs(z) <= limit else "FAIL"))
    return rows


def _fracture_energy_cdf(energy, E50, material):
    """Eqs. 7-8 of ``material`` at median ``E50`` [J/kg]."""
    return model.fracture_energy_cdf(energy, E50, material.sigma, material.Emax_over_E50)


def repeated_impact_checks(series, material, spec, impacts):
    """Check 4: the cumulative proportion broken after each impact against Eqs. 13-14 at the series'
    eEk (the same at every impact: the same drop), 99 % interval of Eq. 4 at each; and whether the
    same test would reject γ 25 % higher."""
    rows = []
    for s in series:
        base = dict(check="repeated_impacts", size_class=s.size_class, energy_J_kg=s.energy, N=len(s.broken),
                    eEk_J_kg=s.absorbed)
        if impacts < 2:
            rows.append(base | dict(verdict="NOT APPLICABLE: one impact per test"))
            continue
        if not math.isfinite(s.absorbed):
            rows.append(base | dict(verdict="NOT APPLICABLE: no stressing event measured the impact's eEk"))
            continue
        e50 = _median_energy(material, spec, s.diameter)
        cdf = functools.partial(_fracture_energy_cdf, E50=e50, material=material)
        expected = model.proportion_broken_repeated_impacts(impacts, s.absorbed, cdf, material.gamma)
        changed = model.proportion_broken_repeated_impacts(impacts, s.absorbed, cdf, 1.25 * material.gamma)
        n = len(s.broken)
        for k in range(1, impacts + 1):
            p_dem = float(np.mean(s.broken_at <= k))
            p, q = float(expected[k - 1]), float(changed[k - 1])
            half = Z_PROPORTION * math.sqrt(p * (1.0 - p) / n)
            rows.append(base | dict(impact=k, P_dem=p_dem, P_model=p, half_width=half,
                                    **{"P_model_gamma+25%": q,
                                       "rejects_gamma+25%": abs(p_dem - q) > Z_PROPORTION * math.sqrt(q * (1 - q) / n)},
                                    verdict="PASS" if abs(p_dem - p) <= half else "FAIL"))
    return rows


def _verdict(rows):
    verdicts = [r["verdict"] for r in rows]
    if verdicts and all(v.startswith("NOT APPLICABLE") for v in verdicts):
        return verdicts[0]
    failed = [r for r in rows if r["verdict"] == "FAIL"]
    return "PASS" if not failed else f"FAIL ({len(failed)} of {len(rows)})"


def plot_proportion(series, material, spec, path):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    for k, size_class in enumerate(sorted({s.size_class for s in series})):
        mine = [s for s in series if s.size_class == size_class and math.isfinite(s.absorbed)]
        if not mine:
            continue
        e = np.array([s.absorbed for s in mine])
        n = np.array([len(s.broken) for s in mine])
        nb = np.array([int(s.broken.sum()) for s in mine])
        p = nb / n
        lower, upper = model.binomial_confidence_interval(nb, n, significance=0.01)
        ax.errorbar(e, p * 100, yerr=[(p - np.clip(lower, 0, 1)) * 100, (np.clip(upper, 0, 1) - p) * 100],
                    fmt="o", color=f"C{k}", capsize=4, label=f"DEM, class {k} (99 % Eq. 4 interval)")
        d = mine[0].diameter
        e50 = _median_energy(material, spec, d)
        grid = np.geomspace(e.min() / 4, e.max() * 4, 200)
        ax.semilogx(grid, model.fracture_energy_cdf(grid, e50, material.sigma, material.Emax_over_E50) * 100,
                    "-", color=f"C{k}", label=f"Eqs. 7-8, d = {d * 1e3:.3g} mm, E50 = {e50:.3g} J/kg")
    ax.set_xlabel("absorbed specific energy eEk [J/kg]")
    ax.set_ylabel("proportion broken at the first impact [%]")
    ax.set_ylim(-2, 102)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_t10(series, material, spec, path):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    ratios, means, errors = [], [], []
    for s in series:
        if len(s.t10) < 2 or not math.isfinite(s.absorbed):
            continue
        e50 = _median_energy(material, spec, s.diameter)
        e50b = float(model.median_fracture_energy_of_broken(s.absorbed, e50, material.sigma, material.Emax_over_E50))
        ratios.append(s.absorbed / e50b)
        means.append(np.mean(s.t10) * 100)
        errors.append(np.std(s.t10, ddof=1) / math.sqrt(len(s.t10)) * 100)
    if not ratios:
        return None
    ax.errorbar(ratios, means, yerr=np.array(errors) * Z_T10, fmt="o", capsize=4,
                label="DEM: mean t10 of the broken, ± 3 SE")
    grid = np.linspace(0.0, max(ratios) * 1.3, 200)
    ax.plot(grid, 100 * material.A * (1 - np.exp(-material.b_prime * grid)), "k-",
            label=f"Eq. 20: A [1 − exp(−b' eEk/E50b)], A = {material.A * 100:.3g} %, b' = {material.b_prime:.3g}")
    ax.set_xlabel("eEk / E50b [-]")
    ax.set_ylabel("t10 [%]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_products(series, sieves, material, spec, path):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    for k, s in enumerate(series):
        if not math.isfinite(s.absorbed):
            continue
        expected = model.per_particle_product(material, s.diameter, sieves, s.absorbed,
                                              _median_energy(material, spec, s.diameter))
        label = f"class {s.size_class}, {s.energy:g} J/kg (eEk {s.absorbed:.3g})"
        ax.loglog(sieves * 1e3, np.maximum(s.passing, 1e-6) * 100, "o", color=f"C{k}", label="DEM " + label)
        ax.loglog(sieves * 1e3, np.maximum(expected, 1e-6) * 100, "-", color=f"C{k}", label="Eq. 23 " + label)
    ax.set_xlabel("sieve [mm]")
    ax.set_ylabel("cumulative passing [%]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6)
    return _save(fig, path)


def render_test(directory, tests_table, path):
    """A rendered 3-D view (pyvista, off-screen) of one broken test before and after (the one with the
    most resolved progeny): its particle at the first snapshot and its fragments at the last, spheres
    coloured by generation.  Returns the PNG path, or None when the run broke nothing or has no
    snapshots."""
    directory = pathlib.Path(directory)
    broken = [(float(n), int(t)) for t, o, n in zip(tests_table["test"], tests_table["outcome"],
                                                   tests_table["progeny_count"]) if str(o) == "body_breakage"]
    pvd = directory / "particles.pvd"
    if not broken or not pvd.is_file():
        return None
    entries = read_pvd(pvd)
    cell = max(broken)[1]          # the broken test with the most resolved progeny
    plotter = pyvista.Plotter(off_screen=True, shape=(1, 2), window_size=(1000, 480))
    for column, (label, (time, name)) in enumerate((("before", entries[0]), ("after", entries[-1]))):
        mesh = meshio.read(directory / name)
        mine = np.asarray(mesh.point_data["cell"]) == cell
        points = pyvista.PolyData(np.asarray(mesh.points)[mine])
        points["radius"] = np.asarray(mesh.point_data["radius_m"])[mine]
        points["generation"] = np.asarray(mesh.point_data["generation"])[mine].astype(float)
        spheres = points.glyph(scale="radius", geom=pyvista.Sphere(radius=1.0, theta_resolution=24,
                                                                    phi_resolution=24), orient=False)
        plotter.subplot(0, column)
        plotter.add_mesh(spheres, scalars="generation", clim=(0, 3), cmap="viridis", show_scalar_bar=column == 1)
        plotter.add_text(f"test {cell} {label}, t = {time * 1e3:.3g} ms", font_size=10)
        plotter.view_isometric()
    plotter.link_views()
    plotter.screenshot(str(path))
    plotter.close()
    return path


def make_campaign_report(directory, out=None) -> CampaignReport:
    """Write the checks, plots and ``report.md`` of the campaign in ``directory`` into ``out``
    (default DIR/report); returns what was written (module docstring)."""
    directory = pathlib.Path(directory)
    out = pathlib.Path(out) if out is not None else directory / "report"
    out.mkdir(parents=True, exist_ok=True)
    record = json.loads((directory / "run.json").read_text(encoding="utf-8"))
    scene = scene_of_record(record)
    campaign = scene.campaign
    spec = scene.materials[campaign.material]
    material = spec.model
    mode = scene.breakage.replace_at
    series, sieves = load_series(directory, scene)
    checks = {"proportion_broken": proportion_checks(series, material, spec),
              "t10": t10_checks(series, material, spec, mode),
              "product": product_checks(series, sieves, material, spec, mode),
              "repeated_impacts": repeated_impact_checks(series, material, spec, campaign.impacts)}
    plots = {"campaign_proportion_broken": plot_proportion(series, material, spec, out / "campaign_proportion_broken.png"),
             "campaign_t10": plot_t10(series, material, spec, out / "campaign_t10.png"),
             "campaign_products": plot_products(series, sieves, material, spec, out / "campaign_products.png")}
    skipped = {}
    try:
        plots["campaign_test_view"] = render_test(directory, read_table(directory / "tests.csv"),
                                                  out / "campaign_test_view.png")
    except Exception as exc:      # an off-screen renderer may be missing: the report says so, the checks stand
        skipped["campaign_test_view"] = f"no off-screen rendering here ({type(exc).__name__}: {exc})"
    skipped |= {k: "nothing to draw (no broken test, no snapshot or no measured eEk)"
                for k, v in plots.items() if v is None and k not in skipped}
    plots = {k: v for k, v in plots.items() if v is not None}
    verdicts = {name: _verdict(rows) for name, rows in checks.items()}
    rows = [row for name in checks for row in checks[name]]
    _write_checks(out / "campaign_checks.csv", rows)
    index = _write_index(out, directory, scene, series, checks, verdicts, plots, skipped)
    return CampaignReport(out, plots, rows, verdicts, index, skipped)


def _write_checks(path, rows):
    columns = list(dict.fromkeys(k for row in rows for k in row))
    write_whole(path, columns, [{c: row.get(c, "") for c in columns} for row in rows])


def _cell(value):
    if isinstance(value, (float, np.floating)):
        return f"{value:.4g}"
    return str(value)


def _write_index(out, directory, scene, series, checks, verdicts, plots, skipped):
    c = scene.campaign
    lines = [f"# Campaign report of {directory}", "",
             (f"{c.test} campaign of `{c.material}`: {len(c.size_classes)} size class(es) × "
              f"{len(c.specific_energies)} energies × {c.replicates} replicates, {c.impacts} impact(s) per test, "
              f"replace_at = '{scene.breakage.replace_at}', seed {scene.simulation.seed}. First impact only."), "",
             "## Verdicts", ""]
    lines += [f"- **{name}**: {verdict}" for name, verdict in verdicts.items()]
    tables = {
        "proportion_broken": (("Proportion broken against Eqs. 7-8 at the measured eEk; 99 % interval of Eq. 4 "
                               "(z = 2.576) of the model's P for the series' N; the last two columns: would the "
                               "same test reject the model with E50 or σ 10 % higher (the campaign's power)?"),
                              ("size_class", "energy_J_kg", "N", "broken", "eEk_J_kg", "P_dem", "P_model",
                               "half_width", "verdict", "rejects_E50+10%", "rejects_sigma+10%")),
        "t10": ("Mean t10 of the broken against Eq. 20 at the measured eEk (|z| within the limit: 3, or Student's "
                "t at that level for a few broken)",
                ("size_class", "energy_J_kg", "broken", "eEk_J_kg", "t10_dem", "t10_se", "t10_eq20", "z", "limit",
                 "verdict")),
        "product": ("Product against Eq. 23 with Eq. 21 per particle, z per sieve (|z| within the limit: 3.29, or "
                    "Student's t at that level for a few tests)",
                    ("size_class", "energy_J_kg", "sieve_mm", "passing_dem", "passing_eq23", "se", "z", "limit",
                     "verdict")),
        "repeated_impacts": (("Cumulative proportion broken after each impact against Eqs. 13-14 at the measured "
                              "eEk (99 % interval of Eq. 4); the last column: would the same test reject "
                              "γ 25 % higher?"),
                             ("size_class", "energy_J_kg", "impact", "N", "eEk_J_kg", "P_dem", "P_model",
                              "half_width", "verdict", "rejects_gamma+25%")),
    }
    for name, (caption, columns) in tables.items():
        lines += ["", f"## {name}", "", caption, "", "| " + " | ".join(columns) + " |",
                  "|" + "---|" * len(columns)]
        lines += ["| " + " | ".join(_cell(row.get(k, "")) for k in columns) + " |" for row in checks[name]]
    lines += ["", "## Plots", ""] + [f"- [{p.name}]({p.name})" for p in plots.values()]
    lines += [f"- {name}: skipped, {reason}" for name, reason in skipped.items()]
    lines += ["", "All numbers: campaign_checks.csv."]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
