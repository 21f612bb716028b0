"""Placement of fragments inside the parent and their velocities (breakdem.breakage.placement, .kinematics).

Tolerances:
- Containment: a centre pulled back onto its ball is c·(a/|c|), whose norm is
  a to a few ulp, so |c| + r ≤ R − margin is checked to 8 eps·R.
- Momentum: Σ m_k (v + ω × s_k) with Σ m_k s_k = 0 only to round-off of the
  N-term centroid; each term is bounded by m_k (|v| + |ω| R), so the sum errs
  by ≲ N eps m (|v| + |ω| R): we allow 4 N eps m (|v| + |ω| R).
- Kinetic energy: the closed form ½ ωᵀ(I_family − I_p)ω against the difference
  of the two direct sums, which cancels ½ m v² + … of size KE_before: 1e-12
  relative to KE_before.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from breakdem.breakage.kinematics import family_inertia, fragment_velocities
from breakdem.breakage.placement import (
    overlap_energy,
    place_families,
    place_fragments,
    sibling_effective_overlap,
    sibling_overlaps,
)
from breakdem.breakage.progeny import fragment_sizes
from breakdem.model.progeny import progeny_cdf

EPS = np.finfo(float).eps


def family(t10, x_min=0.06, cap=150):
    return fragment_sizes(1.0, 1.0, lambda x: progeny_cdf(x, t10), x_min, cap)


@pytest.mark.parametrize("t10", [0.05, 0.2, 0.4])
@pytest.mark.parametrize("margin", [0.0, 0.03])
def test_fragments_lie_inside_the_parent_minus_the_margin(t10, margin):
    sizes = family(t10)
    radii = sizes.diameters / 2
    centres = place_fragments(radii, 0.5, margin=margin, relaxation_iterations=20)
    assert centres.shape == (radii.size, 3) and np.all(np.isfinite(centres))
    assert np.all(np.linalg.norm(centres, axis=1) + radii <= 0.5 - margin + 8 * EPS * 0.5)


def test_relaxation_lowers_sibling_overlaps_of_a_crowded_family():
    radii = family(0.2).diameters / 2     # ~ 80 % of the parent volume: overlaps unavoidable
    sequential = place_fragments(radii, 0.5, relaxation_iterations=0)
    relaxed = place_fragments(radii, 0.5, relaxation_iterations=30)
    assert overlap_energy(relaxed, radii) < 0.9 * overlap_energy(sequential, radii)


@pytest.mark.parametrize("radii", [[0.24, 0.24], [0.2] * 4, [0.3, 0.15, 0.1, 0.1, 0.05]])
def test_families_that_fit_are_placed_without_overlap(radii):
    # each of these admits a non-overlapping arrangement inside R = 0.5 (two spheres of
    # 0.24 on a diameter; a tetrahedron of 0.2 spheres needs centres 0.4 apart within 0.3
    # of the centre: edge 0.49 available)
    centres = place_fragments(radii, 0.5)
    pairs, overlaps = sibling_overlaps(centres, radii)
    assert overlaps.size == 0


def test_sibling_overlaps_match_brute_force():
    radii = family(0.3).diameters / 2
    centres = place_fragments(radii, 0.5, relaxation_iterations=5)
    pairs, overlaps = sibling_overlaps(centres, radii)
    expected = {}
    for i in range(radii.size):
        for j in range(i + 1, radii.size):
            overlap = radii[i] + radii[j] - np.linalg.norm(centres[i] - centres[j])
            if overlap > 0:
                expected[(i, j)] = overlap
    assert {tuple(p) for p in pairs} == set(expected)
    np.testing.assert_allclose(overlaps, [expected[tuple(p)] for p in pairs], rtol=1e-12)


def test_placement_is_deterministic():
    radii = family(0.1).diameters / 2
    a = place_fragments(radii, 0.5, rng=np.random.default_rng(4), relaxation_iterations=10)
    b = place_fragments(radii, 0.5, rng=np.random.default_rng(4), relaxation_iterations=10)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(place_fragments(radii, 0.5, relaxation_iterations=10),
                                  place_fragments(radii, 0.5, relaxation_iterations=10))


def test_margin_too_large_is_an_error_naming_margin():
    with pytest.raises(ValueError, match="margin"):
        place_fragments([0.4, 0.1], 0.5, margin=0.2)


def random_family(rng):
    sizes = fragment_sizes(0.02, 2700 * math.pi / 6 * 0.02 ** 3,
                           lambda x: progeny_cdf(x, rng.uniform(0.05, 0.5)), 0.002, 60)
    radii = sizes.diameters / 2
    centres = place_fragments(radii, 0.01, relaxation_iterations=5, rng=rng)
    centres = centres @ Rotation.random(random_state=rng).as_matrix().T
    return sizes, radii, centres


def test_momentum_is_conserved_to_round_off_and_KE_change_follows_the_inertia_formula():
    rng = np.random.default_rng(9)
    for _ in range(40):
        sizes, radii, centres = random_family(rng)
        v = rng.normal(size=3) * 5.0
        w = rng.normal(size=3) * 300.0
        m, R = sizes.parent_mass, 0.01
        result = fragment_velocities(v, w, m, R, centres, sizes.masses, radii, sizes.fines_mass)
        scale = m * (np.linalg.norm(v) + np.linalg.norm(w) * R)
        tolerance = 4 * max(radii.size, 1) * EPS * scale
        assert np.all(np.abs(result.momentum_after - m * v) <= tolerance)
        np.testing.assert_array_equal(result.momentum_before, m * v)
        np.testing.assert_array_equal(result.angular_velocities, np.tile(w, (radii.size, 1)))
        change = result.kinetic_energy_after - result.kinetic_energy_before
        assert change == pytest.approx(result.kinetic_energy_change,
                                       abs=1e-12 * result.kinetic_energy_before)
        assert np.all(np.isfinite(result.velocities))


def test_two_halves_closed_form_kinetic_energy_change():
    # Two equal spheres (mass m/2, radius r) at ±a on x, no fines.  About the z axis
    # I = m (0.4 r² + a²), about x I = 0.4 m r²; the parent has 0.4 m R².
    m, R, r, a = 3.0, 0.5, 0.25, 0.25
    centres = np.array([[a, 0, 0], [-a, 0, 0]])
    masses = np.array([m / 2, m / 2])
    v = np.array([1.0, -2.0, 0.5])
    for axis, inertia in ((2, m * (0.4 * r ** 2 + a ** 2)), (0, 0.4 * m * r ** 2)):
        w = np.zeros(3)
        w[axis] = 7.0
        result = fragment_velocities(v, w, m, R, centres, masses, [r, r], 0.0)
        expected = 0.5 * 49.0 * (inertia - 0.4 * m * R ** 2)
        assert result.kinetic_energy_after - result.kinetic_energy_before == pytest.approx(
            expected, rel=1e-12)
        assert result.kinetic_energy_change == pytest.approx(expected, rel=1e-12)
    # rigid motion: v_k = v + ω × s_k
    w = np.array([0.0, 0.0, 7.0])
    result = fragment_velocities(v, w, m, R, centres, masses, [r, r], 0.0)
    np.testing.assert_allclose(result.velocities, v + np.cross(w, centres), rtol=1e-15)


def test_without_spin_kinetic_energy_is_unchanged_and_one_whole_fragment_changes_nothing():
    rng = np.random.default_rng(2)
    sizes, radii, centres = random_family(rng)
    v = np.array([3.0, 0.0, -1.0])
    result = fragment_velocities(v, np.zeros(3), sizes.parent_mass, 0.01, centres, sizes.masses,
                                 radii, sizes.fines_mass)
    assert result.kinetic_energy_after == pytest.approx(result.kinetic_energy_before, rel=1e-14)
    np.testing.assert_array_equal(result.velocities, np.tile(v, (radii.size, 1)))
    # a "family" that is the parent itself: same inertia, so ΔKE = 0 for any spin
    whole = fragment_velocities(v, [1.0, 2.0, 3.0], 2.0, 0.1, [[0, 0, 0]], [2.0], [0.1], 0.0)
    assert whole.kinetic_energy_change == 0.0
    assert whole.kinetic_energy_after == pytest.approx(whole.kinetic_energy_before, rel=1e-15)
    np.testing.assert_allclose(family_inertia([[0, 0, 0]], [2.0], [0.1]), 0.008 * np.eye(3),
                               rtol=1e-15)


def test_sibling_ratchet_releases_no_elastic_energy():
    # Two siblings (equal masses, Hertz normal force F = k δ_eff^1.5, no damping) created
    # overlapping by δ0 and moving apart, then pushed together again.  With the ratchet the
    # pair never pushes while separating: the kinetic energy is unchanged until they meet
    # again, and a later compression stores and returns energy like a fresh contact
    # (velocity-Verlet with dt ≪ contact time: energy conserved to 1e-6 relative, the
    # integrator's O(dt²) error).
    k, mass, delta0, dt = 1e9, 1e-3, 1e-4, 1e-8
    reduced = mass / 2

    def run(relative_velocity, steps):
        delta, rate, initial = delta0, -relative_velocity, delta0     # rate = dδ/dt
        energies, forces = [], []
        effective, initial, _ = sibling_effective_overlap(delta, initial)
        force = k * effective ** 1.5
        for _ in range(steps):
            rate += 0.5 * dt * (-force / reduced)      # the force pushes δ down
            delta += dt * rate
            effective, initial, ended = sibling_effective_overlap(delta, initial)
            force = k * effective ** 1.5
            rate += 0.5 * dt * (-force / reduced)
            energies.append(0.5 * reduced * rate ** 2 + k * 0.4 * effective ** 2.5)
            forces.append(force)
        return np.array(energies), np.array(forces), delta, bool(ended)

    # separating at 1 m/s: no force at all, KE constant, record ends when δ ≤ 0
    energies, forces, delta, ended = run(1.0, 20_000)
    assert np.all(forces == 0.0) and ended and delta < 0
    np.testing.assert_allclose(energies, 0.5 * reduced * 1.0, rtol=1e-12)
    # created with zero relative velocity: stays at rest (a plain overlap would explode:
    # k δ0^1.5 = 1000 N on 1 g)
    energies, forces, _, _ = run(0.0, 1000)
    assert np.all(forces == 0.0) and np.all(energies == 0.0)
    # approaching at 1 m/s: repulsion from δ0 on, elastic, energy conserved
    energies, forces, _, _ = run(-1.0, 20_000)
    assert forces.max() > 0.0
    np.testing.assert_allclose(energies, 0.5 * reduced * 1.0, rtol=1e-6)
    # the scenario matters: without the ratchet the pair would start with an elastic
    # energy 0.4 k δ0^2.5 = 0.04 J, 160 times its kinetic energy
    assert 0.4 * k * delta0 ** 2.5 > 100 * 0.5 * reduced * 1.0 ** 2


def test_sibling_ratchet_rule_on_arrays():
    effective, updated, ended = sibling_effective_overlap([3e-4, 1e-4, 2e-4, -1e-5],
                                                          [2e-4, 2e-4, 2e-4, 1e-4])
    np.testing.assert_allclose(effective, [1e-4, 0.0, 0.0, 0.0], atol=1e-20)
    np.testing.assert_allclose(updated, [2e-4, 1e-4, 2e-4, 0.0])
    np.testing.assert_array_equal(ended, [False, False, False, True])
    with pytest.raises(ValueError, match="initial_overlap"):
        sibling_effective_overlap(1e-4, -1e-5)


def test_families_placed_together_get_the_centres_each_gets_alone():
    """:func:`place_families` pads families of similar size to one array and places and relaxes
    them together; each family's centres are those :func:`place_fragments` gives it alone with the
    same generator (sizes from 1 to 60 fragments, margins, an empty family; equal to round-off,
    1e-12 of the container radius: measured equal)."""
    radii = [family(t10, cap=cap).diameters / 2.0 for t10, cap in
             ((0.1, 1), (0.2, 3), (0.3, 8), (0.15, 20), (0.4, 60), (0.25, 12))] + [np.zeros(0)]
    margins = [0.0, 0.01, 0.02, 0.0, 0.005, 0.0, 0.0]
    together = place_families(radii, [0.5] * len(radii), margins=margins,
                              rngs=[np.random.default_rng([3, p]) for p in range(len(radii))])
    for p, (r, margin) in enumerate(zip(radii, margins)):
        alone = place_fragments(r, 0.5, margin=margin, rng=np.random.default_rng([3, p])) if r.size \
            else np.zeros((0, 3))
        assert together[p].shape == (r.size, 3)
        np.testing.assert_allclose(together[p], alone, rtol=0.0, atol=1e-12 * 0.5)
        if r.size:
            assert np.all(np.linalg.norm(together[p], axis=1) + r <= 0.5 - margin + 8 * EPS * 0.5)
