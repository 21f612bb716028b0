"""``breakdem model``: tabulate the breakage model for a material and size class.

For each specific impact energy: the body-breakage probability (Tavares 2022,
Eqs. 7-10), t10 (Eq. 20), the surface mass loss (Eq. 15) and the product
size distribution of one stressing event on the batch (Eq. 23) on a sieve
series.  Imports no Taichi.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys

import numpy as np

from breakdem import materials
from breakdem.model import (
    FOURTH_ROOT2,
    REFERENCE,
    ROOT2,
    SizeClasses,
    energy_share,
    geometric_series,
    median_fracture_energy,
    representative_size,
    single_stressing_event,
)

SERIES = {"root2": ROOT2, "root4-2": FOURTH_ROOT2}

# command-line override -> (Material field, SI value from the option's unit)
OVERRIDES = {
    "sigma": ("sigma", lambda v: v),
    "emax_ratio": ("Emax_over_E50", lambda v: v),
    "kappa": ("kappa", lambda v: v),
    "dA_mm": ("dA", lambda v: v / 1000.0),
    "lambda_": ("lambda_", lambda v: v),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breakdem model`` (called by :mod:`breakdem.cli`)."""
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--material", metavar="NAME",
                       help='a material of Tavares 2022 Tables 1-4, e.g. "Pedra Sul granulite" '
                            "(case and accents ignored; --list-materials lists them)")
    which.add_argument("--material-file", metavar="FILE",
                       help="a TOML material file (see breakdem.materials for its keys)")
    parser.add_argument("--list-materials", action="store_true",
                        help="list the materials of the paper's tables and exit")
    parser.add_argument("--size-mm", nargs=2, type=float, metavar=("UPPER", "LOWER"),
                        help="sieve limits of the parent size class [mm], e.g. 31.5 26.5")
    parser.add_argument("--energy-J-kg", nargs="+", type=float, metavar="EK", dest="energy_J_kg",
                        help="specific impact energies Ek [J/kg]")
    parser.add_argument("--sieves", nargs="+", default=["root2"], metavar="SERIES_OR_MM",
                        help="sieve series below the size class: root2 (default), root4-2, or a list of "
                             "apertures in mm (the size class limits are always added)")
    parser.add_argument("--bottom-mm", type=float, default=0.045,
                        help="finest sieve of a root2/root4-2 series [mm] (default 0.045)")
    parser.add_argument("--stiffness-ratio", type=float, default=0.0, metavar="KP_KS",
                        help="kp/ks of the particle against the stressing surface, used in Eq. 9 (e) and "
                             "Eq. 10 (the test surface taken to be the same); default 0: a rigid/steel "
                             "surface much stiffer than the particle, e = 1")
    parser.add_argument("--sigma", type=float, help="override σ (Eq. 7)")
    parser.add_argument("--emax-ratio", type=float, help="override Emax/E50 (Eq. 8; inf: lognormal)")
    parser.add_argument("--kappa", type=float,
                        help="override κ [kg/(mm·J)] (Eq. 15; 0 turns surface breakage off)")
    parser.add_argument("--dA-mm", type=float, dest="dA_mm", help="override dA [mm] (Eq. 19)")
    parser.add_argument("--lambda", type=float, dest="lambda_", help="override λ (Eq. 19)")
    parser.add_argument("--csv", metavar="FILE", help="also write the results to FILE as CSV")
    parser.set_defaults(func=run)


def _error(message: str) -> int:
    print(f"breakdem model: error: {message}", file=sys.stderr)
    return 2


def _material(args) -> materials.Material:
    if args.material_file:
        material = materials.from_toml(args.material_file)
    elif args.material:
        material = materials.get(args.material)
    else:
        raise materials.MaterialError("give --material NAME or --material-file FILE "
                                      "(--list-materials lists the names)")
    overrides = {field: convert(getattr(args, option)) for option, (field, convert) in OVERRIDES.items()
                 if getattr(args, option) is not None}
    return material.with_values(source="user (command line)", **overrides) if overrides else material


def _sieves(args, upper: float, lower: float) -> np.ndarray:
    """Sieve apertures [m], coarsest first, starting with the size class limits."""
    if len(args.sieves) == 1 and args.sieves[0] in SERIES:
        bottom = args.bottom_mm / 1000.0
        if not bottom > 0:
            raise ValueError(f"--bottom-mm must be > 0, got {args.bottom_mm}")
        below = geometric_series(lower, min(bottom, lower), SERIES[args.sieves[0]]) if bottom < lower \
            else np.array([lower])
        return np.concatenate([[upper], below])
    try:
        user = np.array([float(s) for s in args.sieves]) / 1000.0
    except ValueError:
        raise ValueError(f"--sieves takes {' or '.join(SERIES)} or a list of apertures in mm, "
                         f"got {' '.join(args.sieves)}") from None
    if (user <= 0).any() or not np.isfinite(user).all():
        raise ValueError("--sieves apertures must be positive numbers (mm)")
    below = user[user < lower * (1 - 1e-12)]
    return np.concatenate([[upper, lower], np.sort(np.unique(below))[::-1]])


def run(args) -> int:
    """Handler of ``breakdem model``; returns the exit code."""
    if args.list_materials:
        for name in materials.list_materials():
            print(name)
        return 0
    try:
        material = _material(args)
        if args.size_mm is None:
            raise ValueError("give the size class with --size-mm UPPER LOWER (mm)")
        if not args.energy_J_kg:
            raise ValueError("give at least one energy with --energy-J-kg")
        upper, lower = (s / 1000.0 for s in args.size_mm)
        if not (upper > lower > 0) or not math.isfinite(upper):
            raise ValueError(f"--size-mm needs UPPER > LOWER > 0, got {args.size_mm[0]:g} {args.size_mm[1]:g}")
        energies = np.array(args.energy_J_kg)
        if (energies < 0).any() or not np.isfinite(energies).all():
            raise ValueError("--energy-J-kg values must be finite and ≥ 0")
        if not (args.stiffness_ratio >= 0 and math.isfinite(args.stiffness_ratio)):
            raise ValueError(f"--stiffness-ratio must be ≥ 0, got {args.stiffness_ratio}")
        classes = SizeClasses(_sieves(args, upper, lower))
        weights = np.zeros(len(classes))
        weights[0] = 1.0
        # without κ (Eq. 15) the product of Eq. 23 is unknown, but P, E50b and t10 are not: they are
        # computed with κ = 0 and only the rows that do not depend on κ are shown
        with_product = material.kappa is not None
        used = material if with_product else material.with_values(kappa=0.0, source="not given")
        results = [single_stressing_event(used, classes, weights, e, stiffness_ratio=args.stiffness_ratio)
                   for e in energies]
    except (materials.MaterialError, ValueError) as error:
        return _error(str(error))
    _print_table(material, upper, lower, args.stiffness_ratio, results, with_product)
    if args.csv:
        try:
            _write_csv(args.csv, material, results, with_product)
        except OSError as error:
            return _error(f"cannot write --csv {args.csv!r}: {error.strerror or error}")
        print(f"\nwrote {args.csv}")
    return 0


def _used_fields(material) -> list[str]:
    fields = ["density", "E_inf", "d0", "phi", "sigma", "Emax_over_E50", "A", "b_prime", "kappa"]
    if material.kappa:
        fields += ["dA", "lambda_"]
    if material.D_star is not None:
        fields += ["D_star", "eta"]
    return [f for f in fields if getattr(material, f) is not None]


def _print_table(material, upper, lower, ratio, results, with_product=True) -> None:
    d = float(representative_size(upper, lower))
    e50 = float(median_fracture_energy(d, material.E_inf, material.d0, material.phi, stiffness_ratio=ratio))
    print(f"{material.name}, size class {upper * 1000:g}-{lower * 1000:g} mm "
          f"(representative size {d * 1000:.2f} mm), one stressing event per energy")
    print(f"model: {REFERENCE}")
    print("        Eqs. 7-10 (breakage probability), 15 and 19 (surface breakage), 16-18 (progeny), "
          "20 (t10), 23 (product)")
    print("parameters:")
    described = dict((name, (text, source)) for name, text, source in material.describe())
    for name in _used_fields(material):
        text, source = described[name]
        print(f"  {name:<14} {text:<18} {source}")
    tn_text, tn_source = described["tn (αn/βn)"]
    print(f"  {'tn αn/βn':<14} {tn_source}")
    print(f"energy share e = 1/(1 + kp/ks) = {float(energy_share(ratio)):.4g} (kp/ks = {ratio:g}); "
          f"E50 = {e50:.4g} J/kg (Eq. 10)")
    print()
    label = 44
    width = 11
    head = lambda text: f"{text:<{label}}"
    cells = lambda values, fmt: "".join(f"{v:>{width}{fmt}}" for v in values)
    print(head("specific impact energy Ek [J/kg]") + cells([r.specific_energy for r in results], ".4g"))
    print(head("absorbed energy eEk [J/kg]") + cells([r.absorbed_specific_energy for r in results], ".4g"))
    print(head("breakage probability P [%] (Eqs. 7-10)")
          + cells([100 * r.breakage_probability[0] for r in results], ".3f"))
    print(head("median fracture energy of broken E50b [J/kg]")
          + cells([r.median_fracture_energy_of_broken[0] for r in results], ".4g"))
    print(head("t10 of the broken [%] (Eq. 20)") + cells([100 * r.t10[0] for r in results], ".3f"))
    if not with_product:
        print()
        print(f"surface mass loss (Eq. 15) and product (Eq. 23): not shown, {material.name!r} has no kappa "
              "(give --kappa, 0 for no surface breakage)")
        return
    print(head("surface mass loss of unbroken ξ [%] (Eq. 15)")
          + cells([100 * r.surface_loss[0] for r in results], ".3f"))
    print()
    print(head("product, cumulative % passing (Eq. 23)"))
    print(head("  sieve [mm]"))
    sieves = results[0].size_classes.sieves
    passing = np.array([r.cumulative_passing for r in results])
    for i, s in enumerate(sieves):
        print(head(f"  {s * 1000:10.4g}") + cells(100 * passing[:, i], ".3f"))


def _write_csv(path, material, results, with_product=True) -> None:
    """One row per energy and sieve; without κ one row per energy, the κ-dependent columns empty."""
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(["material", "specific_energy_J_kg", "absorbed_specific_energy_J_kg",
                         "breakage_probability_percent", "median_fracture_energy_of_broken_J_kg",
                         "t10_percent", "surface_mass_loss_percent", "sieve_mm", "cumulative_passing_percent"])
        for r in results:
            # the columns that do not depend on κ, then surface loss, sieve and passing (empty without κ)
            head = [material.name, f"{r.specific_energy:.10g}", f"{r.absorbed_specific_energy:.10g}",
                    f"{100 * r.breakage_probability[0]:.10g}", f"{r.median_fracture_energy_of_broken[0]:.10g}",
                    f"{100 * r.t10[0]:.10g}"]
            if not with_product:
                writer.writerow(head + ["", "", ""])
                continue
            for s, passing in zip(r.size_classes.sieves, r.cumulative_passing):
                writer.writerow(head + [f"{100 * r.surface_loss[0]:.10g}", f"{s * 1000:.10g}", f"{100 * passing:.10g}"])
