"""The Hertz–Mindlin contact laws: numpy twins against closed forms, the restitution mapping, the kernels.

Three layers, each checked against something independent of it:

1. ``breakdem.contact.laws`` (numpy) against the closed-form numbers of
   benchmarks/settle/SPEC.md §2 and docs/contact.md and against Hertz theory
   (``breakdem.contact.theory``) through a direct integration of one impact;
2. ``breakdem.contact.restitution`` (β ↔ e) against the rebound of that
   integration, against the scaling argument (e independent of v0) and
   against the published fit of Thornton, Cummins & Cleary (2013);
3. the ``@ti.func`` laws of ``kernels/contact_laws.py`` against the numpy
   twins on random input (marked ``taichi``).
"""

import csv
import io
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from breakdem import data
from breakdem.contact import laws as cl
from breakdem.contact import theory as ct
from breakdem.contact import restitution

# --------------------------------------------------------------------------
# 1. twins against closed-form numbers
# --------------------------------------------------------------------------


def test_effective_constants_match_spec_benchmark_values():
    # SPEC §2 prints Y*, G* and β for E = 5e7 Pa, ν = 0.25, e = 0.5 to 7 digits
    E, nu = 5.0e7, 0.25
    assert cl.effective_youngs_modulus(E, nu, E, nu) == pytest.approx(2.666667e7, rel=2e-7)
    assert cl.effective_shear_modulus(E, nu, E, nu) == pytest.approx(5.714286e6, rel=2e-7)
    assert cl.damping_beta_from_restitution(0.5) == pytest.approx(-0.2154538, rel=5e-7)


def test_rigid_wall_contributes_no_compliance():
    # sphere on a rigid plane: Y* = E/(1−ν²), G* = G/(2−ν) (docs/contact.md); exact in floating point
    E, nu = 7.0e10, 0.33
    assert cl.effective_youngs_modulus(E, nu, math.inf, 0.3) == pytest.approx(E / (1 - nu ** 2), rel=1e-15)
    G = E / (2 * (1 + nu))
    assert cl.effective_shear_modulus(E, nu, math.inf, 0.3) == pytest.approx(G / (2 - nu), rel=1e-15)
    assert cl.effective_radius(2.5e-3, math.inf) == 2.5e-3
    assert cl.effective_mass(1.5, math.inf) == 1.5
    assert cl.effective_radius(1.0, 1.0) == 0.5
    assert cl.effective_mass(2.0, 6.0) == pytest.approx(1.5, rel=1e-15)


def test_effective_moduli_are_symmetric_and_broadcast():
    rng = np.random.default_rng(1)
    E_i, E_j = rng.uniform(1e8, 4e11, (2, 50))
    nu_i, nu_j = rng.uniform(0.0, 0.45, (2, 50))
    np.testing.assert_allclose(cl.effective_youngs_modulus(E_i, nu_i, E_j, nu_j),
                               cl.effective_youngs_modulus(E_j, nu_j, E_i, nu_i), rtol=1e-15)
    # the two forms of Mindlin's G*: 2(2−ν)(1+ν)/E = (2−ν)/G
    G_i, G_j = E_i / (2 * (1 + nu_i)), E_j / (2 * (1 + nu_j))
    np.testing.assert_allclose(cl.effective_shear_modulus(E_i, nu_i, E_j, nu_j),
                               1.0 / ((2 - nu_i) / G_i + (2 - nu_j) / G_j), rtol=1e-14)


def test_stiffness_is_the_derivative_of_the_force():
    # S_n = dF_n/dδ; central difference with step 1e-6 δ has error ~1e-12 relative
    Y, R = 1.3e11, 4e-3
    overlap = np.geomspace(1e-9, 1e-4, 20)
    h = 1e-6 * overlap
    derivative = (cl.hertz_normal_force(Y, R, overlap + h) - cl.hertz_normal_force(Y, R, overlap - h)) / (2 * h)
    np.testing.assert_allclose(cl.hertz_normal_stiffness(Y, R, overlap), derivative, rtol=1e-8)
    # Mindlin/Hertz stiffness ratio 4 G*/Y* (Johnson Eq. 7.40 over 4.22)
    G = 0.4e11
    ratio = cl.mindlin_tangential_stiffness(G, R, overlap) / cl.hertz_normal_stiffness(Y, R, overlap)
    np.testing.assert_allclose(ratio, 4 * G / Y, rtol=1e-15)


def test_damping_coefficient_and_beta():
    # γ = −2√(5/6) β √(S m*) ≥ 0, and β = 0 for e = 1
    assert cl.damping_beta_from_restitution(1.0) == 0.0
    assert cl.viscous_damping_coefficient(-0.3, 4.0e6, 2.0e-3) == pytest.approx(
        2 * math.sqrt(5 / 6) * 0.3 * math.sqrt(4.0e6 * 2.0e-3), rel=1e-15)
    e = np.linspace(0.05, 1.0, 20)
    beta = cl.damping_beta_from_restitution(e)
    assert np.all(beta <= 0) and np.all(np.diff(beta) > 0)
    # inverse of the linear spring–dashpot relation e = exp(π β / √(1 − β²))
    np.testing.assert_allclose(np.exp(math.pi * beta / np.sqrt(1 - beta ** 2)), e, rtol=1e-14)


def test_energy_share_is_tavares_eq9():
    # Tavares 2022, Eq. 9: e = 1/(1 + k_p/k_s) with k = Y/(1−ν²); docs/model.md: steel k_s = 230 GPa
    steel_E, steel_nu = 2.09e11, 0.3
    assert steel_E / (1 - steel_nu ** 2) == pytest.approx(2.30e11, rel=2e-3)
    ore_E, ore_nu = 6.0e10, 0.25
    k_p, k_s = ore_E / (1 - ore_nu ** 2), steel_E / (1 - steel_nu ** 2)
    assert cl.energy_share(ore_E, ore_nu, steel_E, steel_nu) == pytest.approx(1 / (1 + k_p / k_s), rel=1e-14)
    assert cl.energy_share(ore_E, ore_nu, ore_E, ore_nu) == 0.5
    assert cl.energy_share(ore_E, ore_nu, math.inf, 0.3) == 1.0
    assert cl.energy_share(ore_E, ore_nu, steel_E, steel_nu) + cl.energy_share(steel_E, steel_nu, ore_E, ore_nu) \
        == pytest.approx(1.0, rel=1e-15)


@pytest.mark.parametrize("call, field", [
    (lambda: cl.effective_youngs_modulus(-1.0, 0.3, 1e9, 0.3), "young_modulus"),
    (lambda: cl.effective_shear_modulus(1e9, 0.5, 1e9, 0.3), "poisson_ratio"),
    (lambda: cl.effective_youngs_modulus(math.inf, 0.3, math.inf, 0.3), "both bodies are rigid"),
    (lambda: cl.effective_radius(0.0, 1.0), "radius"),
    (lambda: cl.effective_mass(math.inf, math.inf), "both bodies are walls"),
    (lambda: cl.damping_beta_from_restitution(0.0), "restitution"),
    (lambda: cl.damping_beta_from_restitution(1.2), "restitution"),
    (lambda: restitution.damping_beta_for_restitution(-0.1, clipped=True), "restitution"),
    (lambda: restitution.restitution_for_damping(0.1, clipped=False), "beta"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ValueError, match=field):
        call()


# --------------------------------------------------------------------------
# 1b. twins against Hertz theory through a direct integration of one impact
# --------------------------------------------------------------------------

def _integrate_normal_impact(Y, R, m, v0, beta=0.0, clipped=False):
    """m δ'' = −F(δ, δ') with the numpy twins, solve_ivp to separation; returns (e, δ_max, F_max, t_c)."""
    def force(overlap, rate):
        overlap = max(overlap, 0.0)
        damping = cl.viscous_damping_coefficient(beta, cl.hertz_normal_stiffness(Y, R, overlap), m)
        f = cl.hertz_normal_force(Y, R, overlap) + damping * rate   # rate = dδ/dt = −v_n
        return max(f, 0.0) if clipped else f

    def separation(_t, y):
        return y[0]
    separation.terminal, separation.direction = True, -1
    t_scale = ct.hertz_contact_time(Y, R, m, v0)
    sol = solve_ivp(lambda _t, y: [y[1], -force(y[0], y[1]) / m], (0, 10 * t_scale), [0.0, v0],
                    method="DOP853", rtol=1e-11, atol=1e-14 * v0 * t_scale, events=separation, dense_output=True)
    t = np.linspace(0, sol.t[-1], 20001)
    overlap = sol.sol(t)[0]
    k = int(np.argmax(overlap))
    return -sol.y[1, -1] / v0, overlap[k], float(cl.hertz_normal_force(Y, R, overlap[k])), sol.t[-1]


@pytest.mark.parametrize("E, nu, rho, R, v0", [
    (4.8e10, 0.20, 2800.0, 0.010, 10.0),     # Chung & Ooi test 1 material (glass), on a rigid plane
    (7.0e10, 0.30, 2699.0, 0.10, 0.2),       # Chung & Ooi test 2, Al alloy on a rigid plane
    (5.0e7, 0.25, 2650.0, 1.0e-3, 0.2),      # SPEC benchmark particle on a wall
])
def test_elastic_impact_matches_hertz_theory(E, nu, rho, R, v0):
    Y = cl.effective_youngs_modulus(E, nu, math.inf, nu)
    m = 4 / 3 * math.pi * R ** 3 * rho
    e, overlap_max, force_max, contact_time = _integrate_normal_impact(Y, R, m, v0)
    # the integration is to ~1e-10; δ_max is read off a 20001-point grid near a maximum
    # (quadratic there, so ~1e-9 relative); the formulas are exact for the Hertz law
    assert e == pytest.approx(1.0, abs=1e-8)
    assert overlap_max == pytest.approx(ct.hertz_max_overlap(Y, R, m, v0), rel=1e-7)
    assert force_max == pytest.approx(ct.hertz_max_force(Y, R, m, v0), rel=1e-7)
    assert contact_time == pytest.approx(ct.hertz_contact_time(Y, R, m, v0), rel=1e-8)
    # docs/contact.md's second form: t_c = 2.8683 (m*²/(R* Y*² v0))^(1/5) (4 printed digits)
    assert contact_time == pytest.approx(2.8683 * (m ** 2 / (R * Y ** 2 * v0)) ** 0.2, rel=2e-4)


def test_rayleigh_time_of_spec_benchmark():
    # SPEC §4: r = 1 mm, ρ = 2650, G = 2e7 Pa, ν = 0.25 → T_R = 3.942e-5 s (4 printed digits)
    assert ct.rayleigh_time(1.0e-3, 2650.0, 2.0e7, 0.25) == pytest.approx(3.942e-5, rel=2e-4)
    # and the SPEC wall impact at 0.2 m/s lasts 1.76e-4 s
    E, nu, rho, r = 5.0e7, 0.25, 2650.0, 1.0e-3
    Y = cl.effective_youngs_modulus(E, nu, E, nu)   # SPEC walls have the particle material
    m = 4 / 3 * math.pi * r ** 3 * rho
    assert ct.hertz_contact_time(Y, r, m, 0.2) == pytest.approx(1.76e-4, rel=3e-3)


# --------------------------------------------------------------------------
# 2. the restitution mapping
# --------------------------------------------------------------------------

RESTITUTIONS = [0.2, 0.3, 0.5, 0.7, 0.9, 0.98, 1.0]


@pytest.mark.parametrize("v0", [0.01, 1.0, 30.0])
@pytest.mark.parametrize("clipped", [False, True])
def test_restitution_is_independent_of_impact_speed(v0, clipped):
    # scaling argument (breakdem/contact/restitution.py docstring): e depends on β only.
    # Dimensional integration with real constants at three speeds over 3.5 decades;
    # both integrations are accurate to ~1e-9
    Y, R, m = 2.0e11, 5e-3, 4e-3
    for beta in (-0.1, -0.4):
        e, *_ = _integrate_normal_impact(Y, R, m, v0, beta, clipped)
        assert e == pytest.approx(restitution.restitution_for_damping(beta, clipped), abs=2e-8)


def test_liggghts_beta_is_exact_without_clipping():
    # the unclipped law rebounds with exactly the target e (Antypov & Elliott 2011);
    # 1e-8 is the integration tolerance
    for e in RESTITUTIONS:
        beta = cl.damping_beta_from_restitution(e)
        assert restitution.restitution_for_damping(beta, clipped=False) == pytest.approx(e, abs=1e-8)
        assert restitution.damping_beta_for_restitution(e, clipped=False) == pytest.approx(beta, abs=1e-8)


def test_liggghts_beta_rebounds_too_high_when_clipped():
    # with F_n ≥ 0 the attractive tail is gone and the rebound is higher than the target;
    # the error grows at low e (numbers in breakdem/contact/restitution.py: 0.2 → 0.325)
    errors = []
    for e in RESTITUTIONS[:-1]:
        rebound = restitution.restitution_for_damping(cl.damping_beta_from_restitution(e), clipped=True)
        errors.append(rebound / e - 1)
    assert all(error > 0 for error in errors)
    assert np.all(np.diff(errors) < 0)
    assert errors[0] == pytest.approx(0.6243, abs=1e-3)     # e = 0.2 → 0.3249
    assert errors[2] == pytest.approx(0.1006, abs=1e-3)     # e = 0.5 → 0.5503


@pytest.mark.parametrize("clipped", [False, True])
def test_inverted_beta_gives_the_target(clipped):
    for e in RESTITUTIONS:
        beta = restitution.damping_beta_for_restitution(e, clipped)
        assert restitution.restitution_for_damping(beta, clipped) == pytest.approx(e, abs=1e-9)
    # array input keeps its shape
    assert restitution.damping_beta_for_restitution(np.array([[0.5, 0.8]]), clipped).shape == (1, 2)


@pytest.mark.parametrize("clipped", [False, True])
def test_the_table_of_the_inversion_agrees_with_the_solver_between_its_nodes(clipped):
    """damping_beta_for_restitution reads e >= 0.01 from the table (a cubic spline of
    beta / beta_LIGGGHTS over ln e): halfway between nodes, where a spline errs most, over the
    whole range, it equals the solved inversion within 1e-9 relative or 1e-10 absolute (the
    solver's own accuracy: it finds e to ~1e-9, which near e = 1, where d beta/d e -> 1/pi, is beta
    to ~3e-10).  Below the table it solves."""
    nodes = restitution.table_nodes()
    rows = list(csv.DictReader(io.StringIO(data.read_text(restitution.TABLE_FILE))))
    np.testing.assert_array_equal([float(r["log_restitution"]) for r in rows], nodes)   # the table is of these nodes
    for k in (0, 1, 10, 50, 100, 150, len(nodes) - 2):
        e = math.exp(0.5 * (nodes[k] + nodes[k + 1]))
        solved = restitution.invert_by_solving(e, clipped)
        assert restitution.damping_beta_for_restitution(e, clipped) == pytest.approx(solved, rel=1e-9, abs=1e-10), e
    low = 0.5 * restitution.TABLE_MIN_RESTITUTION
    assert restitution.damping_beta_for_restitution(low, clipped) == restitution.invert_by_solving(low, clipped)


def test_clipped_beta_agrees_with_thornton_2013_fit():
    # Thornton, Cummins & Cleary (2013), Powder Technol. 233, 30–46: damping ratio γ for the
    # Hertz law without attraction, damping force 2 γ √(m* S_n) v, fitted as
    # γ = √(1/(1 − (1+e)² exp(α)) − 1), α = Σ h_k e^k (coefficients as quoted by Yade's
    # Chung & Ooi test 4 script).  Our γ is √(5/6)|β|.  The fit is good to ~0.1 % for
    # e ≤ 0.9 (it is not meant for e → 1), so 0.3 % is the tolerance.
    h = [-6.918798, -16.41105, 146.8049, -796.4559, 2928.711, -7206.864,
         11494.29, -11342.18, 6276.757, -1489.915]
    for e in (0.1, 0.2, 0.3, 0.5, 0.7, 0.9):
        alpha = sum(coefficient * e ** (k + 1) for k, coefficient in enumerate(h))
        gamma = math.sqrt(1 / (1 - (1 + e) ** 2 * math.exp(alpha)) - 1)
        ours = math.sqrt(5 / 6) * abs(restitution.damping_beta_for_restitution(e, clipped=True))
        assert ours == pytest.approx(gamma, rel=3e-3)


def test_contact_laws_reexports_the_inversion():
    assert cl.damping_beta_for_restitution(0.4, clipped=True) == restitution.damping_beta_for_restitution(0.4, True)


def test_dimensionless_impulses_balance():
    # net impulse = repulsive − attractive = 1 + e (momentum), and the elastic contact time 3.2181
    for e in (0.2, 0.5, 0.98):
        for clipped in (False, True):
            beta = restitution.damping_beta_for_restitution(e, clipped)
            impact = restitution.solve_dimensionless_impact(beta, clipped)
            assert impact.repulsive_impulse - impact.attractive_impulse == pytest.approx(1 + e, abs=1e-8)
            if clipped:
                assert impact.attractive_impulse == 0.0
    elastic = restitution.solve_dimensionless_impact(0.0, False)
    # t_c v0/δ0 = 2.9433 (5/4)^(2/5) from the Hertz formulas
    assert elastic.contact_time == pytest.approx(ct.HERTZ_CONTACT_TIME_FACTOR * 1.25 ** 0.4, rel=1e-9)
    assert elastic.max_overlap == pytest.approx(1.25 ** 0.4, rel=1e-9)


# --------------------------------------------------------------------------
# the step-by-step numpy reference (velocity Verlet, SPEC §2) used by test_chung_ooi
# --------------------------------------------------------------------------

def test_verlet_reference_converges_to_hertz_and_restitution():
    # Chung & Ooi test 3, cast iron: at t_c/dt = 100 steps the rebound is within 1 %
    # (the error of the last, partly attractive step is below 0.9/N relative for all e, see
    # tests/contact/test_chung_ooi.py); elastic peak values within 0.1 % (first-order in dt)
    E, nu, rho, R, v0 = 1.0e11, 0.25, 7000.0, 2.5e-3, 3.9
    Y = cl.effective_youngs_modulus(E, nu, math.inf, nu)
    m = 4 / 3 * math.pi * R ** 3 * rho
    tc = ct.hertz_contact_time(Y, R, m, v0)
    elastic = ct.simulate_sphere_plane_impact(R, rho, E, nu, 1.0, 0.0, (0, 0, -v0), dt=tc / 100)
    assert elastic.velocity[2] / v0 == pytest.approx(1.0, abs=1e-3)
    assert elastic.max_overlap == pytest.approx(ct.hertz_max_overlap(Y, R, m, v0), rel=1e-3)
    assert elastic.max_normal_force == pytest.approx(ct.hertz_max_force(Y, R, m, v0), rel=1e-3)
    assert elastic.contact_time == pytest.approx(tc, rel=2e-2)      # counted in whole steps
    for e in (0.2, 0.5, 0.8):
        damped = ct.simulate_sphere_plane_impact(R, rho, E, nu, e, 0.0, (0, 0, -v0), dt=tc / 100)
        assert damped.velocity[2] / v0 == pytest.approx(e, rel=1e-2)
        assert damped.min_normal_force < 0      # the unclipped law pulls at the end
        clipped = ct.simulate_sphere_plane_impact(R, rho, E, nu, e, 0.0, (0, 0, -v0), dt=tc / 100, clipped=True,
                                                  beta=restitution.damping_beta_for_restitution(e, clipped=True))
        assert clipped.velocity[2] / v0 == pytest.approx(e, rel=1e-2)
        assert clipped.min_normal_force == 0.0


def test_rigid_body_oblique_lines_are_continuous_at_the_sliding_threshold():
    # at tan θ* = 3.5 μ(1+e) the sliding line meets the rolling one: e_t = 5/7, ω R = 5/7 v sin θ
    mu, e, v, R = 0.092, 0.98, 3.9, 2.5e-3
    theta_star = math.atan(ct.gross_sliding_threshold(mu, e))
    assert math.degrees(theta_star) == pytest.approx(32.52, abs=0.01)     # Chung & Ooi test 4
    above, below = theta_star * (1 + 1e-9), theta_star * (1 - 1e-9)
    for f in (lambda t: ct.oblique_tangential_restitution(t, mu, e),
              lambda t: ct.oblique_rebound_spin(t, v, R, mu, e)):
        assert f(above) == pytest.approx(f(below), rel=1e-7)
    assert ct.oblique_tangential_restitution(below, mu, e) == pytest.approx(5 / 7, rel=1e-12)
    # test 6 abscissa: 3.5·0.4·1.5·0.2/(0.1 ω0) = 4.2/ω0, line 1 − X, 0 once sticking
    assert ct.spin_slip_ratio(0.2, 0.1, 21.0, 0.4, 0.5) == pytest.approx(0.2, rel=1e-14)
    np.testing.assert_allclose(ct.spin_tangential_restitution([0.2, 0.999, 1.0, 24.0]), [0.8, 0.001, 0.0, 0.0],
                               atol=1e-14)


def test_no_slip_limit_matches_the_step_by_step_law():
    # e = 1 and μ = 10: the contact never slips (k_t ξ < μ F_n throughout except at the very
    # ends), so the step-by-step law at θ = 1° must give the no-slip oscillator of
    # breakdem.contact.theory.  1 %: dt (t_c/200) and the lever arm c = R − δ/2 vs R in the law
    # (δ_max/R = 6e-3 for the Al alloy, which comes out 0.53 % low; Al oxide 0.16 %)
    for E, nu, rho in ((3.8e11, 0.23, 4000.0), (7.0e10, 0.33, 2700.0)):
        R, v, theta = 2.5e-3, 3.9, math.radians(1.0)
        Y = cl.effective_youngs_modulus(E, nu, math.inf, 0.25)
        G = cl.effective_shear_modulus(E, nu, math.inf, 0.25)
        m = 4 / 3 * math.pi * R ** 3 * rho
        velocity = (v * math.sin(theta), 0, -v * math.cos(theta))
        impact = ct.simulate_sphere_plane_impact(R, rho, E, nu, 1.0, 10.0, velocity,
                                                 dt=ct.hertz_contact_time(Y, R, m, v) / 200)
        ratio = (impact.velocity[0] - R * impact.angular_velocity[1]) / (v * math.sin(theta))
        assert ratio == pytest.approx(ct.no_slip_contact_velocity_ratio(4 * G / Y), rel=1e-2)
    # without tangential stiffness variation (κ → 0) the contact point keeps its slip
    assert ct.no_slip_contact_velocity_ratio(1e-12) == pytest.approx(1.0, abs=1e-9)
    # damping lowers the returned slip
    assert ct.no_slip_contact_velocity_ratio(0.8, -0.2) < ct.no_slip_contact_velocity_ratio(0.8)


def test_verlet_reference_gross_sliding_matches_rigid_body_lines():
    # Chung & Ooi test 4, Al oxide, 60°: sliding throughout, the rigid-body lines are exact for
    # Coulomb friction; e = 0.98 leaves a tiny attractive tail (8e-5 of the impulse)
    E, nu, rho, R, v, mu, e = 3.8e11, 0.23, 4000.0, 2.5e-3, 3.9, 0.092, 0.98
    theta = math.radians(60.0)
    impact = ct.simulate_sphere_plane_impact(R, rho, E, nu, e, mu, (v * math.sin(theta), 0, -v * math.cos(theta)))
    assert impact.velocity[0] / (v * math.sin(theta)) == pytest.approx(
        ct.oblique_tangential_restitution(theta, mu, e), abs=5e-4)
    assert impact.angular_velocity[1] == pytest.approx(ct.oblique_rebound_spin(theta, v, R, mu, e), rel=3e-3)


# --------------------------------------------------------------------------
# 3. the @ti.func laws against their numpy twins on random input
# --------------------------------------------------------------------------

def _kernel_tolerance():
    import os
    # f64: the two sides evaluate the same expressions, differing only in operation order
    # (a few ulp); f32 runs are checked at single-precision round-off
    return 1e-12 if os.environ.get("BREAKDEM_TEST_PRECISION", "f64") == "f64" else 2e-5


def _random_contacts(n, seed):
    rng = np.random.default_rng(seed)
    log_uniform = lambda low, high: np.exp(rng.uniform(np.log(low), np.log(high), n))
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return dict(
        Y=log_uniform(1e6, 1e12), G=log_uniform(1e5, 5e11), R=log_uniform(1e-5, 1.0),
        overlap=log_uniform(1e-10, 1e-3), beta=rng.uniform(-0.9, 0.0, n), m=log_uniform(1e-12, 10.0),
        history=rng.normal(scale=1e-6, size=(n, 3)), velocity=rng.normal(size=(n, 3)), normal=normal,
        dt=log_uniform(1e-7, 1e-4), k_t=log_uniform(1e2, 1e8), gamma_t=log_uniform(1e-6, 1e1),
        friction=rng.uniform(0.0, 1.0, n), normal_force=rng.normal(scale=30.0, size=n),
        rolling_friction=np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0.0, 0.1, n)),
        omega=np.where(rng.random((n, 1)) < 0.2, 0.0, rng.normal(size=(n, 3))),
    )


@pytest.mark.taichi
def test_kernel_laws_match_numpy_twins(ti_arch):
    import taichi as ti

    from breakdem.kernels import contact_laws as kl

    n = 4096
    c = _random_contacts(n, seed=7)
    nd = ti.types.ndarray()

    @ti.kernel
    def evaluate(Y: nd, G: nd, R: nd, overlap: nd, beta: nd, m: nd, history: nd, velocity: nd, normal: nd,
                 dt: nd, k_t: nd, gamma_t: nd, friction: nd, normal_force: nd, rolling_friction: nd,
                 omega: nd, scalars: nd, tangential: nd, new_history: nd, rolling: nd):
        for k in range(Y.shape[0]):
            scalars[k, 0] = kl.hertz_normal_force(Y[k], R[k], overlap[k])
            scalars[k, 1] = kl.hertz_normal_stiffness(Y[k], R[k], overlap[k])
            scalars[k, 2] = kl.mindlin_tangential_stiffness(G[k], R[k], overlap[k])
            scalars[k, 3] = kl.viscous_damping_coefficient(beta[k], scalars[k, 1], m[k])
            h = ti.Vector([history[k, 0], history[k, 1], history[k, 2]])
            v = ti.Vector([velocity[k, 0], velocity[k, 1], velocity[k, 2]])
            e = ti.Vector([normal[k, 0], normal[k, 1], normal[k, 2]])
            w = ti.Vector([omega[k, 0], omega[k, 1], omega[k, 2]])
            force, xi = kl.tangential_force_with_history(h, v, e, dt[k], k_t[k], gamma_t[k], friction[k],
                                                         normal_force[k])
            torque = kl.rolling_resistance_torque(rolling_friction[k], R[k], normal_force[k], w)
            for d in ti.static(range(3)):
                tangential[k, d] = force[d]
                new_history[k, d] = xi[d]
                rolling[k, d] = torque[d]

    outputs = dict(scalars=np.zeros((n, 4)), tangential=np.zeros((n, 3)), new_history=np.zeros((n, 3)),
                   rolling=np.zeros((n, 3)))
    evaluate(*(np.ascontiguousarray(c[key]) for key in
               ("Y", "G", "R", "overlap", "beta", "m", "history", "velocity", "normal", "dt", "k_t", "gamma_t",
                "friction", "normal_force", "rolling_friction", "omega")), *outputs.values())

    rtol = _kernel_tolerance()
    stiffness = cl.hertz_normal_stiffness(c["Y"], c["R"], c["overlap"])
    np.testing.assert_allclose(outputs["scalars"][:, 0], cl.hertz_normal_force(c["Y"], c["R"], c["overlap"]), rtol=rtol)
    np.testing.assert_allclose(outputs["scalars"][:, 1], stiffness, rtol=rtol)
    np.testing.assert_allclose(outputs["scalars"][:, 2], cl.mindlin_tangential_stiffness(c["G"], c["R"], c["overlap"]),
                               rtol=rtol)
    np.testing.assert_allclose(outputs["scalars"][:, 3], cl.viscous_damping_coefficient(c["beta"], stiffness, c["m"]),
                               rtol=rtol)

    force, xi = cl.tangential_force_with_history(c["history"], c["velocity"], c["normal"], c["dt"], c["k_t"],
                                                 c["gamma_t"], c["friction"], c["normal_force"])
    # both branches (Coulomb-limited and elastic-damped) must be exercised by the random input
    sliding = np.linalg.norm(c["k_t"][:, None] * (c["history"] + c["velocity"] * c["dt"][:, None]), axis=1) \
        > c["friction"] * np.abs(c["normal_force"])
    assert 0.1 < sliding.mean() < 0.9
    _assert_vectors_close(outputs["tangential"], force, rtol)
    _assert_vectors_close(outputs["new_history"], xi, rtol)
    torque = cl.rolling_resistance_torque(c["rolling_friction"], c["R"], c["normal_force"], c["omega"])
    assert np.any(np.all(torque == 0, axis=1)) and np.any(np.any(torque != 0, axis=1))
    _assert_vectors_close(outputs["rolling"], torque, rtol)


def _assert_vectors_close(actual, expected, rtol):
    # components can cancel, so each vector is compared against its own length
    error = np.linalg.norm(actual - expected, axis=1)
    size = np.linalg.norm(expected, axis=1)
    worst = int(np.argmax(error - rtol * size))
    assert np.all(error <= rtol * size), (
        f"vector {worst}: kernel {actual[worst]} vs numpy {expected[worst]} (rtol {rtol})")
