"""Chung & Ooi (2011) benchmark tests 3, 4 and 6 through the DEM engine.

C.Y. Chung, J.Y. Ooi, "Benchmark tests for verifying discrete element
modelling codes at particle impact level", Granular Matter 13 (2011)
643–656 (parameters in docs/contact.md).  A sphere hits a
rigid plane; the rebound is compared with

- the input restitution (test 3),
- the rigid-body lines of oblique impact (test 4) and of a spinning sphere
  (test 6), with Coulomb friction, where they hold for this contact law,
- weaker properties or the no-slip limit where they do not (the sticking
  regime, where tangential compliance matters),
- and the same contact law integrated step by step in numpy
  (``breakdem.contact.theory.simulate_sphere_plane_impact``, SPEC §2) at
  the same time step, which pins the engine to the law it claims to
  implement wherever no closed form exists.

All cases of one test share one simulation: the spheres sit side by side
(4 R apart, never touching) just touching the plane at t = 0, without
gravity.  The time step is t_c/100 (t_c the elastic Hertz contact time of
the stiffest case): test 3 shows why the engine's default 0.2 T_R
(≈ t_c/20) is too coarse for a 2 % restitution check at e = 0.2.
"""

import importlib.util
import math
import os

import numpy as np
import pytest

from breakdem.contact import laws as cl
from breakdem.contact import theory as ct

if importlib.util.find_spec("breakdem.engine.simulation") is None:
    pytest.skip("the DEM engine (breakdem/engine/simulation.py) is not in the tree yet", allow_module_level=True)

from breakdem.engine.simulation import Simulation  # noqa: E402

pytestmark = pytest.mark.taichi

PRECISION = os.environ.get("BREAKDEM_TEST_PRECISION", "f64")

# (Young's modulus [Pa], Poisson ratio, density [kg/m³]), Chung & Ooi 2011 Table 1
MATERIALS = {
    "aluminium_oxide": (3.8e11, 0.23, 4000.0),
    "cast_iron": (1.0e11, 0.25, 7000.0),
    "aluminium_alloy": (7.0e10, 0.33, 2700.0),
    "nylon": (2.5e9, 0.40, 1000.0),
}

# engine vs the numpy twin of the same law at the same dt: both are velocity Verlet with
# identical force expressions in f64, so they agree to round-off grown over a few hundred
# steps; f32 runs are held to single-precision accuracy
REFERENCE_RTOL = 1e-6 if PRECISION == "f64" else 1e-3


def _pair_constants(material):
    E, nu, rho = MATERIALS[material]
    Y_eff = cl.effective_youngs_modulus(E, nu, math.inf, 0.25)
    G_eff = cl.effective_shear_modulus(E, nu, math.inf, 0.25)
    return Y_eff, G_eff


def _mass(material, radius):
    return 4.0 / 3.0 * math.pi * radius ** 3 * MATERIALS[material][2]


def _contact_time(material, radius, normal_speed):
    Y_eff, _ = _pair_constants(material)
    return ct.hertz_contact_time(Y_eff, radius, _mass(material, radius), normal_speed)


def _run_impacts(ti_arch, cases, dt):
    """One simulation, one sphere per case, all hitting the plane z = 0 at t = 0.

    ``cases``: dicts with material, radius, restitution, friction, velocity,
    angular_velocity.  Returns (velocity, angular_velocity) after every
    contact has ended, one row per case.
    """
    sim = Simulation(arch=ti_arch, precision=PRECISION, gravity=(0.0, 0.0, 0.0), capacity=len(cases) + 8,
                     dt=dt, seed=0)
    plane_material = sim.add_material("rigid_plane", density=7000.0, young_modulus=math.inf, poisson_ratio=0.25)
    sim.add_plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), material=plane_material)
    ids = []
    sphere_materials = []
    spacing = 4.0 * max(case["radius"] for case in cases)
    longest = 0.0
    for k, case in enumerate(cases):
        E, nu, rho = MATERIALS[case["material"]]
        # one material per case so every case can carry its own pair constants
        material = sim.add_material(f"{case['material']}_{k}", density=rho, young_modulus=E, poisson_ratio=nu)
        sim.set_contact(material, plane_material, restitution=case["restitution"], friction=case["friction"],
                        rolling_friction=0.0)
        # the spheres never touch each other, but every pair of materials in use needs constants
        sphere_materials.append(material)
        for other in sphere_materials:
            sim.set_contact(material, other, restitution=1.0, friction=0.0, rolling_friction=0.0)
        r = case["radius"]
        # centre at z = R: touching, not overlapping; the approach starts with the first step
        ids.append(sim.add_particles(position=np.array([[0.0, k * spacing, r]]), radius=np.array([r]),
                                     material=material, velocity=np.array([case["velocity"]]),
                                     angular_velocity=np.array([case["angular_velocity"]]))[0])
        normal_speed = -case["velocity"][2]
        longest = max(longest, _contact_time(case["material"], r, normal_speed))
    # a damped contact lasts longer than the elastic one (e = 0.2: 1.30 t_c, restitution.py)
    sim.step(int(math.ceil(1.5 * longest / sim.dt)) + 10)
    assert len(sim.contacts()["i"]) == 0, "a sphere is still touching the plane: run longer"
    particles = sim.particles()
    row = {int(pid): k for k, pid in enumerate(particles["id"])}
    order = [row[int(pid)] for pid in ids]
    return particles["velocity"][order], particles["angular_velocity"][order], sim.dt


def _reference(case, dt):
    E, nu, rho = MATERIALS[case["material"]]
    return ct.simulate_sphere_plane_impact(case["radius"], rho, E, nu, case["restitution"], case["friction"],
                                           case["velocity"], case["angular_velocity"], dt=dt,
                                           plane_young_modulus=math.inf, plane_poisson_ratio=0.25)


# --------------------------------------------------------------------------
# test 3: normal impact, restitution 0.2 … 1.0
# --------------------------------------------------------------------------

TEST3_RADIUS = 2.5e-3
TEST3_SPEED = 3.9
TEST3_RESTITUTIONS = (0.2, 0.4, 0.6, 0.8, 1.0)


def test_3_rebound_restitution_equals_input(ti_arch):
    cases = [dict(material=material, radius=TEST3_RADIUS, restitution=e, friction=0.0,
                  velocity=(0.0, 0.0, -TEST3_SPEED), angular_velocity=(0.0, 0.0, 0.0))
             for material in ("aluminium_oxide", "cast_iron") for e in TEST3_RESTITUTIONS]
    dt = _contact_time("aluminium_oxide", TEST3_RADIUS, TEST3_SPEED) / 100
    velocity, _, dt = _run_impacts(ti_arch, cases, dt)
    for case, v in zip(cases, velocity):
        e = case["restitution"]
        rebound = v[2] / TEST3_SPEED
        # Chung & Ooi's criterion: within 2 %.  The law itself rebounds with exactly e
        # (unclipped LIGGGHTS damping, tests/contact/test_contact_laws.py); what is left is the time
        # discretisation, largest at low e where the force is attractive near separation:
        # |Δe/e| ≤ 0.86/N for N = t_c/dt steps per contact (numpy reference, N = 20…260),
        # i.e. ≤ 0.9 % here (cast iron has N ≈ 210).  At the default dt = 0.2 T_R (N ≈ 20) it
        # reaches 3–4 % at e = 0.2, which is why this test sets dt.
        assert rebound == pytest.approx(e, rel=0.02), case
        reference = _reference(case, dt)
        assert v[2] == pytest.approx(reference.velocity[2], rel=REFERENCE_RTOL), case
        # no tangential motion appears in a normal impact
        assert abs(v[0]) + abs(v[1]) <= 1e-9 * TEST3_SPEED


# --------------------------------------------------------------------------
# test 4: oblique impact at constant speed, incidence 5–85° (plus 1°)
# --------------------------------------------------------------------------

TEST4_RADIUS = 2.5e-3
TEST4_SPEED = 3.9
TEST4_RESTITUTION = 0.98
TEST4_FRICTION = 0.092
# 1° is below Chung & Ooi's range: there the contact never slips and the no-slip limit is exact
TEST4_ANGLES_DEG = (1.0, 5.0, 15.0, 30.0, 45.0, 60.0, 85.0)


def test_4_oblique_impact(ti_arch):
    cases = []
    for material in ("aluminium_oxide", "aluminium_alloy"):
        for angle in TEST4_ANGLES_DEG:
            theta = math.radians(angle)
            cases.append(dict(material=material, radius=TEST4_RADIUS, restitution=TEST4_RESTITUTION,
                              friction=TEST4_FRICTION, angle=theta,
                              velocity=(TEST4_SPEED * math.sin(theta), 0.0, -TEST4_SPEED * math.cos(theta)),
                              angular_velocity=(0.0, 0.0, 0.0)))
    dt = _contact_time("aluminium_oxide", TEST4_RADIUS, TEST4_SPEED) / 100
    velocity, angular_velocity, dt = _run_impacts(ti_arch, cases, dt)

    threshold = ct.gross_sliding_threshold(TEST4_FRICTION, TEST4_RESTITUTION)   # tan θ = 0.638, θ = 32.5°
    beta = cl.damping_beta_from_restitution(TEST4_RESTITUTION)
    for case, v, w in zip(cases, velocity, angular_velocity):
        theta = case["angle"]
        tangential_speed = TEST4_SPEED * math.sin(theta)
        normal_speed = TEST4_SPEED * math.cos(theta)
        tangential_restitution = v[0] / tangential_speed
        spin = w[1]   # rolling sense for motion along +x
        label = f"{case['material']} {math.degrees(theta):.0f} deg"

        assert v[2] / normal_speed == pytest.approx(TEST4_RESTITUTION, rel=0.02), label
        # angular momentum about the contact point: I ω' = R m (v_t − v_t'); the lever arm is
        # c = R − δ/2 in the law, δ_max/(2R) ≤ 3e-3 here (Al alloy), so ≤ 2e-3 of v_t
        assert abs(0.4 * TEST4_RADIUS * spin - (tangential_speed - v[0])) <= 2e-3 * tangential_speed, label
        # the friction impulse cannot exceed μ times the normal impulse (1e-3: the attractive tail)
        assert tangential_restitution >= 1 - TEST4_FRICTION * (1 + TEST4_RESTITUTION) / math.tan(theta) - 1e-3, label

        if math.tan(theta) > threshold:
            # gross sliding: the rigid-body lines are exact for Coulomb friction.  Left over:
            # the attractive tail of F_n (8e-5 of the normal impulse at e = 0.98), the lever arm
            # c = R − δ/2 (≤ 0.3 % on ω) and dt; numpy reference within 1e-4 and 0.2 %
            assert tangential_restitution == pytest.approx(
                ct.oblique_tangential_restitution(theta, TEST4_FRICTION, TEST4_RESTITUTION), abs=2e-3), label
            assert spin == pytest.approx(
                ct.oblique_rebound_spin(theta, TEST4_SPEED, TEST4_RADIUS, TEST4_FRICTION, TEST4_RESTITUTION),
                rel=5e-3), label
        elif math.degrees(theta) < 2.0:
            # no slip at all (tan θ below μ/(6 G*/Y*) = 0.07): the Mindlin spring with its damping
            # is a linear oscillator driven by the Hertz impact (Maw, Barber & Fawcett 1976,
            # Ψ → 0).  0.5 %: the law slips briefly where F_n changes sign at the end of the
            # contact, and the lever arm c < R (numpy reference: 0.1 % and 0.3 % off)
            Y_eff, G_eff = _pair_constants(case["material"])
            ratio = ct.no_slip_contact_velocity_ratio(4 * G_eff / Y_eff, beta)
            assert tangential_restitution == pytest.approx(
                float(ct.tangential_restitution_from_contact_ratio(ratio)), rel=5e-3), label
        else:
            # sticking regime with partial slip: no closed form.  Qualitative trend of Maw et al.
            # (1976) and of the FEM/DEM results of Chung & Ooi: the contact point reverses
            # (rebounds against its incoming slip, e_t below the rigid rolling value 5/7) at
            # intermediate angles, and does not at small ones (e_t above 5/7, towards the
            # no-slip limit); numbers are pinned by the numpy reference below
            contact_ratio = (v[0] - TEST4_RADIUS * spin) / tangential_speed
            if math.degrees(theta) >= 10.0:
                assert contact_ratio < 0.0 and tangential_restitution < 5 / 7, label
            else:
                assert contact_ratio > 0.0 and tangential_restitution > 5 / 7, label

        reference = _reference(case, dt)
        assert v[0] == pytest.approx(reference.velocity[0], rel=REFERENCE_RTOL), label
        assert spin == pytest.approx(reference.angular_velocity[1], rel=REFERENCE_RTOL), label


# --------------------------------------------------------------------------
# test 6: a spinning sphere dropped on the plane
# --------------------------------------------------------------------------

TEST6_RADIUS = 0.1
TEST6_NORMAL_SPEED = 0.2
TEST6_RESTITUTION = 0.5
TEST6_FRICTION = 0.4
# slip ratio X = 3.5 μ (1+e) v_n/(R ω0) = 4.2/ω0: 24, 2, 0.7, 0.42, 0.2
TEST6_SPINS = (0.175, 2.1, 6.0, 10.0, 21.0)


def test_6_spinning_sphere_on_plane(ti_arch):
    cases = [dict(material=material, radius=TEST6_RADIUS, restitution=TEST6_RESTITUTION, friction=TEST6_FRICTION,
                  velocity=(0.0, 0.0, -TEST6_NORMAL_SPEED), angular_velocity=(0.0, spin, 0.0), spin=spin)
             for material in ("aluminium_alloy", "nylon") for spin in TEST6_SPINS]
    dt = _contact_time("aluminium_alloy", TEST6_RADIUS, TEST6_NORMAL_SPEED) / 100
    velocity, angular_velocity, dt = _run_impacts(ti_arch, cases, dt)
    for case, v, w in zip(cases, velocity, angular_velocity):
        spin = case["spin"]
        slip = ct.spin_slip_ratio(TEST6_NORMAL_SPEED, TEST6_RADIUS, spin, TEST6_FRICTION, TEST6_RESTITUTION)
        # contact-point velocity along x: v_x − R ω_y; before the impact −R ω0
        tangential_restitution = (v[0] - TEST6_RADIUS * w[1]) / (-TEST6_RADIUS * spin)
        label = f"{case['material']} omega0 = {spin} rad/s, X = {slip:.2f}"

        assert v[2] / TEST6_NORMAL_SPEED == pytest.approx(TEST6_RESTITUTION, rel=0.02), label
        # angular momentum about the contact point: 0.4 R (ω0 − ω') = v_t' (δ/R ~ 1e-4 here)
        assert abs(0.4 * TEST6_RADIUS * (spin - w[1]) - v[0]) <= 1e-3 * TEST6_RADIUS * spin, label
        if slip < 1.0:
            # gross sliding.  The rigid-body line 1 − X assumes the friction impulse is
            # μ (1+e) m v_n.  The LIGGGHTS law gives more: friction also acts in the attractive
            # tail of F_n (μ|F_n|, +4 %) and, there, the spring force falls below μ|F_n| so the
            # undamped-by-Coulomb tangential damping γ_t v_t acts (+11 %); the numpy reference
            # gives a friction impulse 1.15–1.19 × μ (1+e) m v_n at this e = 0.5.  So the
            # tangential restitution lies between 1 − 1.25 X and the rigid-body line 1 − X
            rigid_body = ct.spin_tangential_restitution(slip)
            assert 1 - 1.25 * slip <= tangential_restitution <= rigid_body, label
        else:
            # sticking: a rigid sphere leaves rolling (0); the Mindlin spring gives back a few %
            # of the slip, of either sign (numpy reference: |v_c'/v_c| ≤ 0.05 for X = 1…24)
            assert abs(tangential_restitution) <= 0.1, label

        reference = _reference(case, dt)
        scale = TEST6_RADIUS * spin
        reference_restitution = (reference.velocity[0] - TEST6_RADIUS * reference.angular_velocity[1]) / (-scale)
        assert tangential_restitution == pytest.approx(reference_restitution, abs=REFERENCE_RTOL * 10), label
        assert v[2] == pytest.approx(reference.velocity[2], rel=REFERENCE_RTOL), label
