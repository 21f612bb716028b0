"""The sibling-overlap ratchet in the engine (kernels/pair_contacts.py), against its numpy twin.

A sibling pair registered with ``Simulation.add_sibling_overlaps`` feels
δ_eff = max(δ − δ0, 0) and δ0 ← min(δ0, max(δ, 0)) after every step
(``breakdem.breakage.placement.sibling_effective_overlap``).  Pairs lie on
the x axis where a test needs exact overlaps: the distance is then
sqrt(dx²) = |dx| exactly, so numpy and the kernel compute the same δ.
"""

import math

import numpy as np
import pytest

from breakdem.contact import laws
from breakdem.breakage.placement import sibling_effective_overlap

pytestmark = pytest.mark.taichi

R = 1.0e-3
E, NU, RHO = 5.0e10, 0.25, 2700.0


def _sim(ti_arch, restitution=0.5, friction=0.5, **options):
    import gc

    from breakdem.engine.simulation import Simulation

    gc.collect()  # earlier simulations give their containers back: compiled kernels are reused
    sim = Simulation(arch=ti_arch, gravity=(0.0, 0.0, 0.0), capacity=16, **options)
    m = sim.add_material("rock", RHO, E, NU)
    sim.set_contact(m, m, restitution=restitution, friction=friction)
    return sim, m


def _pair_history(sim, id_a, id_b):
    """(δ_eff stored as delta_prev, δ0) of the pair in a's row and in b's row."""
    n = sim.P.n_live[None]
    ids = sim.P.id.to_numpy()[:n]
    start = sim.G.row_start.to_numpy()
    partner = sim.L.partner_id.to_numpy()
    delta_prev = sim.L.delta_prev.to_numpy()
    initial = sim.L.initial_overlap.to_numpy()
    out = []
    for me, other in ((id_a, id_b), (id_b, id_a)):
        row = int(np.nonzero(ids == me)[0][0])
        slots = [s for s in range(start[row], start[row + 1]) if partner[s] == other]
        assert len(slots) == 1, f"pair ({me}, {other}) not in the list"
        out.append((delta_prev[slots[0]], initial[slots[0]]))
    return out


def _put(sim, ids, positions):
    """Place particles at rest at ``positions`` for the next step (zero velocity and force: no drift)."""
    P = sim.P
    n = P.n_live[None]
    slot = {int(k): s for s, k in enumerate(P.id.to_numpy()[:n])}
    rows = [slot[int(k)] for k in ids]
    x = P.x.to_numpy()
    x[sim.state.parity, rows] = positions
    P.x.from_numpy(x)
    for name in ("v", "w", "force", "torque"):
        a = getattr(P, name).to_numpy()
        a[rows] = 0.0
        getattr(P, name).from_numpy(a)


def _exact_overlap(x_a, x_b, r_a, r_b):
    return (r_a + r_b) - math.sqrt((x_b - x_a) ** 2)


def test_kernel_ratchet_equals_numpy_twin_on_random_overlap_sequences(ti_arch):
    """Three far-apart pairs driven through random δ (apart and pressed) from random δ0; both slots."""
    sim, m = _sim(ti_arch, max_overlap_fraction=0.9, skin=0.5 * R)   # apart pairs stay in the list
    rng = np.random.default_rng(7)
    pairs = 3
    gap = 10 * R
    centres = np.arange(pairs) * gap
    radii_b = np.array([1.0, 0.7, 0.45]) * R   # three size ratios, two grid levels
    initial = rng.uniform(0.05, 0.35, pairs) * R
    x_b = centres + R + radii_b - initial
    pos = np.zeros((2 * pairs, 3))
    pos[0::2, 0], pos[1::2, 0] = centres, x_b
    ids = sim.add_particles(pos, np.ravel(np.c_[np.full(pairs, R), radii_b]), m)
    sim.add_sibling_overlaps(ids[0::2], ids[1::2], [_exact_overlap(a, b, R, rb) for a, b, rb
                                                   in zip(centres, x_b, radii_b)])
    delta0 = np.array([_exact_overlap(a, b, R, rb) for a, b, rb in zip(centres, x_b, radii_b)])
    apart = pressed = regained = 0
    for step in range(80):
        # δ in [-0.15 r, 0.45 r]: apart (within the skin, still in the list), touching, pressed
        delta = rng.uniform(-0.15, 0.45, pairs) * radii_b
        xb = centres + R + radii_b - delta
        pos[1::2, 0] = xb
        _put(sim, ids, pos)
        sim.step(1)
        exact = np.array([_exact_overlap(a, b, R, rb) for a, b, rb in zip(centres, xb, radii_b)])
        effective, delta0_new, _ = sibling_effective_overlap(exact, delta0)
        for k in range(pairs):
            for stored_eff, stored_d0 in _pair_history(sim, ids[2 * k], ids[2 * k + 1]):
                # exact: δ is the same number in numpy and in the kernel (module docstring)
                assert stored_eff == effective[k], f"step {step}, pair {k}"
                assert stored_d0 == delta0_new[k], f"step {step}, pair {k}"
        apart += int(np.sum(exact <= 0.0))
        pressed += int(np.sum(effective > 0.0))
        regained += int(np.sum((effective > 0.0) & (delta0 > 0.0)))
        delta0 = delta0_new
    # the sequence went through every branch: apart, shielded and pressed beyond δ0
    assert apart > 5 and pressed > 5 and regained > 0


def test_registered_sibling_overlap_exerts_nothing_even_at_30_percent_of_the_radius(ti_arch):
    """At rest and moving apart: zero force, zero elastic energy, velocities bitwise unchanged."""
    for velocity in (0.0, 1.0):
        sim, m = _sim(ti_arch)
        delta0 = 0.3 * R
        x_b = 2 * R - delta0
        v = np.array([[-velocity, 0, 0], [velocity, 0, 0]])
        ids = sim.add_particles([[0, 0, 0], [x_b, 0, 0]], R, m, velocity=v,
                                angular_velocity=[[0, 0, 40.0], [0, 0, -40.0]])
        registered = _exact_overlap(0.0, x_b, R, R)
        sim.add_sibling_overlaps(ids[:1], ids[1:], [registered])
        assert delta0 / R > 2 * sim.C.max_overlap_fraction[None]   # well above the 10 % stop
        for _ in range(40):
            sim.step(25)        # raises SimulationUnstable if the overlap ratio used δ, not δ_eff
            p = sim.particles()
            order = np.argsort(p["id"])
            np.testing.assert_array_equal(p["force"], 0.0)
            np.testing.assert_array_equal(p["torque"], 0.0)
            np.testing.assert_array_equal(p["velocity"][order], v)
            e = sim.energy()
            assert e["elastic_normal"] == 0.0 and e["elastic_tangential"] == 0.0
        c = sim.contacts()
        if velocity == 0.0:
            assert len(c["i"]) == 1 and c["overlap"][0] == 0.0 and c["initial_overlap"][0] == registered
        else:
            assert sim.time * 2 * velocity > 1.5 * delta0 and len(c["i"]) == 0   # they have separated
        assert sim.sibling_overlaps_applied == 1 and sim.sibling_overlaps_dropped == 0


def test_pressed_siblings_repel_with_the_hertz_force_of_delta_minus_delta0(ti_arch):
    """Approaching siblings (e = 1: no damping): F = 4/3 Y* √(R* δ_eff) δ_eff, numpy twin, 1e-12."""
    sim, m = _sim(ti_arch, restitution=1.0, friction=0.0, dt_safety=0.02)   # ~70 steps of contact
    delta0 = 0.2 * R
    x_b = 2 * R - delta0
    ids = sim.add_particles([[0, 0, 0], [x_b, 0, 0]], R, m, velocity=[[1.0, 0, 0], [-1.0, 0, 0]])
    sim.add_sibling_overlaps(ids[:1], ids[1:], [_exact_overlap(0.0, x_b, R, R)])
    Y = laws.effective_youngs_modulus(E, NU, E, NU)
    R_eff = 0.5 * R
    checked = 0
    peak = 0.0
    for _ in range(400):
        sim.step(1)
        p = sim.particles()
        order = np.argsort(p["id"])
        x = p["position"][order]
        delta = _exact_overlap(x[0, 0], x[1, 0], R, R)
        effective = delta - delta0
        if effective <= 0.0:
            break           # they bounced back to the overlap they were created with
        if effective > 0.0:
            expected = laws.hertz_normal_force(Y, R_eff, effective)
            f = p["force"][order]
            assert f[1, 0] == pytest.approx(expected, rel=1e-12)
            assert f[0, 0] == -f[1, 0]
            e = sim.energy()["elastic_normal"]
            assert e == pytest.approx(8.0 / 15.0 * Y * math.sqrt(R_eff) * effective ** 2.5, rel=1e-12)
            assert sim.contacts()["overlap"][0] == pytest.approx(effective, rel=1e-12)
            peak = max(peak, effective)
            checked += 1
    assert checked > 20 and peak > 0.003 * R


def test_siblings_that_separated_partly_repel_from_the_overlap_they_reached(ti_arch):
    """δ0 = 0.3 r, pulled to δ = 0.2 r (δ0 → 0.2 r), pushed to 0.25 r: the force of 0.05 r."""
    sim, m = _sim(ti_arch, restitution=1.0, friction=0.0)
    ids = sim.add_particles([[0, 0, 0], [2 * R - 0.3 * R, 0, 0]], R, m)
    sim.add_sibling_overlaps(ids[:1], ids[1:], [_exact_overlap(0.0, 2 * R - 0.3 * R, R, R)])
    Y = laws.effective_youngs_modulus(E, NU, E, NU)
    delta0 = _exact_overlap(0.0, 2 * R - 0.3 * R, R, R)
    for delta_wanted in (0.25, 0.2, 0.22, 0.25, 0.1, 0.15):
        x_b = 2 * R - delta_wanted * R
        _put(sim, ids, [[0, 0, 0], [x_b, 0, 0]])
        sim.step(1)
        delta = _exact_overlap(0.0, x_b, R, R)
        effective, delta0, _ = sibling_effective_overlap(delta, delta0)
        f = sim.particles()["force"][np.argsort(sim.particles()["id"])]
        assert f[1, 0] == pytest.approx(laws.hertz_normal_force(Y, 0.5 * R, float(effective)), rel=1e-12, abs=0)
    # after the sequence the ratchet sits at the least overlap reached, 0.1 r
    assert _pair_history(sim, ids[0], ids[1])[0][1] == pytest.approx(0.1 * R, rel=1e-12)
    assert f[1, 0] == pytest.approx(laws.hertz_normal_force(Y, 0.5 * R, 0.05 * R), rel=1e-9)


def test_sibling_overlap_survives_neighbour_list_rebuilds_bit_for_bit(ti_arch):
    """A run with forced rebuilds equals one without (δ0 carried over like ξ), and so do both slots."""
    runs = []
    for forced in (False, True):
        sim, m = _sim(ti_arch, restitution=0.6, friction=0.4)
        delta0 = 0.25 * R
        x_b = 2 * R - delta0
        ids = sim.add_particles([[0, 0, 0], [x_b, 0.0, 0]], R, m,
                                velocity=[[0.05, 0.01, 0], [-0.05, 0.0, 0.02]],
                                angular_velocity=[[0, 0, 30.0], [10.0, 0, 0]])
        sim.add_sibling_overlaps(ids[:1], ids[1:], [_exact_overlap(0.0, x_b, R, R)])
        history = []
        for k in range(30):
            sim.step(20)
            if forced:
                sim._rebuild()
            (eff_a, d0_a), (eff_b, d0_b) = _pair_history(sim, ids[0], ids[1])
            assert d0_a == d0_b and eff_a == eff_b
            history.append((d0_a, eff_a))
        p = sim.particles()
        order = np.argsort(p["id"])
        runs.append((history, p["position"][order], p["velocity"][order], sim.rebuild_count))
    assert runs[1][3] >= runs[0][3] + 30
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    np.testing.assert_array_equal(runs[0][2], runs[1][2])
    # they were pressed beyond δ0 (a contact formed) and the ratchet moved
    assert any(eff > 0 for _, eff in runs[0][0]) and runs[0][0][-1][0] < 0.25 * R


def test_add_sibling_overlaps_validates_its_input(ti_arch):
    sim, m = _sim(ti_arch)
    ids = sim.add_particles([[0, 0, 0], [1.8 * R, 0, 0]], R, m)
    with pytest.raises(ValueError, match="one shape"):
        sim.add_sibling_overlaps(ids[:1], ids[1:], [1e-4, 1e-4])
    with pytest.raises(ValueError, match=">= 0"):
        sim.add_sibling_overlaps(ids[:1], ids[1:], [-1e-4])
    with pytest.raises(ValueError, match="no live particle"):
        sim.add_sibling_overlaps(ids[:1], [ids[1] + 5], [1e-4])
    with pytest.raises(ValueError, match="itself"):
        sim.add_sibling_overlaps(ids[:1], ids[:1], [1e-4])


def test_shielded_fragment_overlapping_a_former_sibling_starts_without_force(ti_arch):
    """A fragment re-breaks: its progeny overlap the fragment's sibling, which the ratchet shielded."""
    from breakdem.engine.simulation import SimulationUnstable

    for shield in (False, True):
        sim, m = _sim(ti_arch)
        # two siblings overlapping by 0.3 r, at rest, in 3-d (no exact-distance trick needed)
        a, b = np.array([0.0, 0.0, 0.0]), np.array([1.2, 1.0, 0.7]) / math.sqrt(3.13) * 1.7 * R
        ids = sim.add_particles([a, b], R, m)
        sim.add_sibling_overlaps(ids[:1], ids[1:], [2 * R - np.linalg.norm(b - a)])
        sim.step(10)
        # b breaks: two progeny of radius 0.6 r inside it, both overlapping a
        sim.remove_particles(ids[1:])
        u = (b - a) / np.linalg.norm(b - a)
        side = np.cross(u, [0.0, 0.0, 1.0])
        side /= np.linalg.norm(side)
        kids = sim.add_particles([b - 0.35 * R * u + 0.3 * R * side, b - 0.35 * R * u - 0.3 * R * side], 0.6 * R, m)
        if not shield:   # the progeny would be pushed out of a with overlaps > 10 % of their radius
            with pytest.raises(SimulationUnstable, match="overlap exceeded"):
                sim.step(1)
            continue
        sim.shield_current_overlaps(kids)
        sim.step(1)
        c = sim.contacts()
        assert len(c["i"]) == 3        # each progeny with a, and the two progeny
        assert np.all(c["initial_overlap"] > 0.1 * 0.6 * R)
        np.testing.assert_array_equal(c["overlap"], 0.0)
        np.testing.assert_array_equal(sim.particles()["force"], 0.0)
        assert sim.energy()["elastic_normal"] == 0.0
        sim.step(200)
        np.testing.assert_array_equal(sim.particles()["velocity"], 0.0)


def _ke(p):
    return 0.5 * float(np.sum(p["mass"] * np.sum(p["velocity"] ** 2, axis=1)))


@pytest.mark.skipif(__import__("os").environ.get("BREAKDEM_TEST_ARCH", "cpu") != "cpu",
                    reason="a DEM breakage run: cpu only (CI time), like the statistical tests of test_breakage_dem")
def test_breakage_run_neutralises_every_sibling_overlap_with_true_radii(ti_arch):
    """The replacement scene of the breakage tests (tests/support/breakage_scenes.py): fragments keep their true radii (the ratchet),
    conserve mass and momentum, and release no elastic energy (total KE never rises, gravity off).

    ``DemBreakage._replace`` registers the sibling pairs and shields the progeny's other overlaps
    (fragments that break again overlap their parent's former siblings): without the shield this
    run stops with SimulationUnstable when the first fragment breaks again.
    """
    from support.breakage_scenes import granulite, impact_scene, median_energy, settings, stir

    material = granulite(sigma=0.2)
    ek = 4.0 * median_energy(material)       # all six break
    sim, breakage, ids = impact_scene(material, [ek] * 6, settings(min_resolved_diameter=0.3 * 0.005,
                                                                   max_progeny_per_parent=30,
                                                                   replace_at="fracture"),
                                      spacing=6.0)
    stir(sim)
    breakage.evaluate()
    seen = 0
    ke_after_first = None
    for _ in range(120):
        breakage.step(1)
        new = breakage.event_log[seen:]
        for event in new:
            after = sim.particles()
            kids = np.isin(after["id"], event.progeny_ids)
            mk = after["mass"][kids]
            assert math.fsum(mk) + event.fines_mass == pytest.approx(event.mass, rel=1e-15, abs=0)
            vel = np.array(event.velocity)
            momentum = (mk[:, None] * after["velocity"][kids]).sum(axis=0) + event.fines_mass * vel
            np.testing.assert_allclose(momentum, event.mass * vel, rtol=1e-12, atol=1e-12 * event.mass)
            assert event.kinetic_energy_after <= event.kinetic_energy_before + 0.01 * event.energy * event.mass
            # true radii: the mass-equivalent ones (density of the parent)
            np.testing.assert_allclose(after["radius"][kids], np.cbrt(3 * mk / (4 * math.pi * material.density)),
                                       rtol=1e-12)
        seen += len(new)
        if seen >= 6:
            ke = _ke(sim.particles())
            ke_after_first = ke if ke_after_first is None else ke_after_first
            # no elastic energy released: KE only falls once the parents are gone (until a new
            # break, whose KE bound is checked above; 1e-6: rounding of the contact integration)
            assert ke <= ke_after_first * (1 + 1e-6) or len(new)
            if new:
                ke_after_first = ke
    assert seen >= 6
    assert any(event.generation > 0 for event in breakage.event_log)   # a fragment broke again
    assert sim.sibling_overlaps_applied > 6 and sim.sibling_overlaps_dropped == 0
    assert abs(breakage.total_mass() - breakage.initial_mass) <= 1e-14 * breakage.initial_mass


def test_contacts_between_a_change_of_particles_and_the_set_up(ti_arch):
    """contacts() right after add/remove (breakage does both): the last step's list, live particles only."""
    sim, m = _sim(ti_arch)
    ids = sim.add_particles([[0, 0, 0], [1.99 * R, 0, 0], [3.98 * R, 0, 0]], R, m)
    sim.step(2)
    assert len(sim.contacts()["i"]) == 2
    sim.remove_particles(ids[:1])
    sim.add_particles([[0, 5 * R, 0]], R, m)
    c, p = sim.contacts(), sim.particles()
    assert len(c["i"]) == 1
    assert sorted(p["id"][[c["i"][0], c["j"][0]]].tolist()) == ids[1:].tolist()
