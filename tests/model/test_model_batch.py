"""Eq. 23: the product of one stressing event on a batch; the Fig. 17 case."""

import zlib

import numpy as np
import pytest

from breakdem import materials
from breakdem.model import (SizeClasses, distribution_matrix, fourth_root2_series, progeny_cdf, root2_series,
                            single_stressing_event, stressing_event_product)

ENERGIES = (0.0, 1e-3, 9.0, 36.0, 90.0, 360.0, 3600.0, 1e5)   # J/kg

# Test-only values for parameters a table does not give (Table 1 has no σ, Table 4 no E∞, ...):
# mass conservation is structural, so it must hold for any admissible values.
FILL = dict(E_inf=50.0, d0=1e-3, phi=1.5, sigma=0.84, A=0.5, b_prime=0.02, kappa=4e-4, dA=0.3e-3, lambda_=1.0)


def complete(material):
    missing = {k: v for k, v in FILL.items() if getattr(material, k) is None}
    return material.with_values(source="test value", **missing) if missing else material


def classes_for(upper, lower, bottom=0.045e-3):
    return SizeClasses(np.concatenate([[upper], fourth_root2_series(lower, bottom)]))


def test_distribution_matrix_columns_sum_to_one():
    rng = np.random.default_rng(0)
    g = np.sort(rng.random((12, 12)), axis=0)[::-1]       # cumulative: decreasing to finer sieves
    m = distribution_matrix(g)
    np.testing.assert_allclose(m.sum(axis=0), 1.0, rtol=0, atol=4e-16)
    assert np.all(m >= 0) and np.all(np.triu(m, 1) == 0)    # nothing goes to coarser classes


@pytest.mark.parametrize("name", materials.list_materials())
def test_eq23_conserves_mass_for_every_material_and_energy(name):
    material = complete(materials.get(name))
    classes = classes_for(31.5e-3, 26.5e-3)
    rng = np.random.default_rng(zlib.crc32(name.encode()))   # a fixed seed per material
    for weights in (np.eye(len(classes))[0], rng.random(len(classes))):
        for energy in ENERGIES:
            result = single_stressing_event(material, classes, weights, energy)
            # Σw* = Σ_j w_j [(1−P)(1−ξ) + P Σ_i b_ij + ξ(1−P) Σ_i a_ij] with column sums 1 within a few
            # ulps; over ~40 classes the sum is exact to ~40 ε ≈ 1e-14 relative: 1e-13 leaves room, and a
            # lost or doubled class (≥ 1e-6 here) would fail by orders of magnitude.
            assert result.weights_after.sum() == pytest.approx(weights.sum(), rel=1e-13, abs=0)
            assert np.all(result.weights_after >= -1e-16)
            np.testing.assert_allclose(result.body_matrix.sum(axis=0), 1.0, rtol=0, atol=1e-14)
            np.testing.assert_allclose(result.surface_matrix.sum(axis=0), 1.0, rtol=0, atol=1e-14)


def test_eq23_limits():
    material = materials.get("Pedra Sul granulite")
    classes = classes_for(31.5e-3, 26.5e-3)
    w = np.eye(len(classes))[0]
    # no energy: nothing happens
    np.testing.assert_array_equal(single_stressing_event(material, classes, w, 0.0).weights_after, w)
    # body breakage only (κ = 0): w* = (1 − P) w + P b[:, 0], b from Eq. 17/18 differences
    body_only = material.with_values(kappa=0.0)
    r = single_stressing_event(body_only, classes, w, 90.0)
    p = r.breakage_probability[0]
    d = classes.representative_sizes[0]
    cumulative = progeny_cdf(classes.sieves[1:] / d, r.t10[0], parent_size=d,
                             D_star=material.D_star, eta=material.eta)
    b0 = -np.diff(np.concatenate([[1.0], cumulative, [0.0]]))
    np.testing.assert_allclose(r.weights_after, (1 - p) * w + p * b0, rtol=1e-12, atol=1e-17)
    # surface breakage only (far below the fracture energy, P ≈ 0): the loss ξ goes below dA
    r = single_stressing_event(material, classes, w, 1e-3)
    assert r.breakage_probability[0] < 1e-30
    below_dA = classes.sieves < material.dA
    assert r.cumulative_passing[np.argmax(below_dA)] <= r.surface_loss[0] * (1 + 1e-12)
    assert r.cumulative_passing[1] == pytest.approx(r.surface_loss[0], rel=1e-9)


def test_pedra_sul_granulite_fig17():
    """31.5-26.5 mm, σ = 0.90: essentially nothing breaks at 9 J/kg, nearly all at 360 J/kg."""
    case = materials.fig17_case()
    material = case["material"]
    upper, lower = case["size_class_m"]
    classes = classes_for(upper, lower)
    w = np.eye(len(classes))[0]
    p9 = single_stressing_event(material, classes, w, 9.0).breakage_probability[0]
    p360 = single_stressing_event(material, classes, w, 360.0).breakage_probability[0]
    # E50 = 123·(1 + (0.91/28.89)^1.68) = 123.4 J/kg: P(9) = Φ(ln(9/123.4)/0.9) = Φ(−2.91) = 0.18 %
    assert p9 == pytest.approx(0.00181, rel=1e-2)
    assert p9 < 0.005
    # P(360) = Φ(ln(360/123.4)/0.9) = Φ(1.19) = 88 % with the lognormal (the paper gives no Emax/E50
    # for Fig. 17; its "all particles" at 360 J/kg needs Emax ≤ 360 J/kg, i.e. Emax/E50 ≤ 2.92).
    assert p360 == pytest.approx(0.883, abs=2e-3)
    assert p360 > 0.85
    truncated = material.with_values(Emax_over_E50=2.9)
    assert single_stressing_event(truncated, classes, w, 360.0).breakage_probability[0] == 1.0


def test_weights_must_match_the_classes():
    material = materials.get("Pedra Sul granulite")
    classes = SizeClasses(root2_series(31.5e-3, 1e-3))
    with pytest.raises(ValueError, match="one value per class"):
        single_stressing_event(material, classes, np.ones(3), 10.0)
    with pytest.raises(ValueError, match="shape"):
        stressing_event_product(np.ones(3), np.zeros(3), np.zeros(3), np.eye(2), np.eye(3))
    with pytest.raises(materials.MaterialError, match="sigma"):
        single_stressing_event(materials.get("Karlsruhe quartz"), classes, np.eye(len(classes))[0], 10.0)
