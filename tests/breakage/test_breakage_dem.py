"""Breakage inside the DEM: events through real contacts, damage, replacement, statistics.

Every energy here reaches a particle through a DEM contact (a sphere hitting a
steel plane at the speed Eq. 1 gives for the wanted eEk, with the particle's
share e of Eq. 9), never by calling the model directly.  Statistical checks
use the binomial interval of Tavares 2022 Eq. 4 at z = 3.09 (α = 0.002 per
energy: with 5 energies, under 1 % chance that a correct implementation fails
one; the seeds are fixed, so each outcome is deterministic anyway).
"""

import math

import numpy as np
import pytest

from support.breakage_scenes import (
    CAPACITY, POISSON, RADIUS, YOUNG, Z, arch_under_test, broken_parents, cpu_only, granulite, impact_scene, law_rtol, median_energy, settings, stir)

from breakdem import model
from support.materials import STEEL

pytestmark = pytest.mark.taichi

# ---------------------------------------------------------------------------
def test_one_impact_below_fracture_energy_damages_by_eq12_and_loses_surface_mass_by_eq15(ti_arch):
    material = granulite()
    e50 = median_energy(material)
    ek = 0.2 * e50
    # a fracture energy far above ek for every particle: σ small makes E ≈ E50
    sim, breakage, ids = impact_scene(material.with_values(sigma=0.05), [ek] * 4, settings())
    breakage.evaluate()
    before = sim.particles()
    order = np.argsort(before["id"])
    E0 = before["fracture_energy"][order]
    mass0 = before["mass"][order]
    breakage.step(600)
    after = sim.particles()
    order = np.argsort(after["id"])
    count, measured, E_before = breakage.last_events(ids)
    assert np.all(count == 1) and len(breakage.event_log) == 0
    np.testing.assert_array_equal(E_before, E0)
    # the engine's loading work of one impact is ½ m v² e up to its time discretisation: 1.45 %
    # low at dt = 0.1 Rayleigh times (0.58 % at 0.05, observed); the model laws below use it
    np.testing.assert_allclose(measured, ek, rtol=0.025)
    D = model.damage(measured / E0, material.gamma)
    # Eq. 11 with Eq. 12 solved in the kernel: equal to the numpy model to round-off (f64 math)
    np.testing.assert_allclose(after["fracture_energy"][order], E0 * (1.0 - D), rtol=law_rtol())
    np.testing.assert_allclose(after["damage"][order], D, rtol=law_rtol())
    xi = model.surface_mass_loss(2 * RADIUS, measured, material.kappa)
    np.testing.assert_allclose(after["mass"][order], mass0 * (1.0 - xi), rtol=1e-14 if law_rtol() < 1e-6 else 1e-9)
    np.testing.assert_allclose(after["radius"][order], RADIUS * (1.0 - xi) ** (1 / 3), rtol=law_rtol())
    # mass: resolved + surface fines constant to round-off
    assert abs(breakage.total_mass() - breakage.initial_mass) <= 1e-14 * breakage.initial_mass


@cpu_only
def test_minimum_event_energy_skips_only_negligible_damage(ti_arch):
    from breakdem.breakage.coupling import skipped_damage_bound

    material = granulite(sigma=0.05)
    e50 = median_energy(material)
    ek = 0.004 * e50
    results = {}
    for e_min in (0.0, 0.01 * e50):
        sim, breakage, ids = impact_scene(material, [ek] * 3, settings(min_event_energy=e_min))
        breakage.evaluate()
        E0 = np.sort(sim.particles()["fracture_energy"])
        breakage.step(600)
        results[e_min] = (E0, np.sort(sim.particles()["fracture_energy"]))
    E0, skipped = results[0.01 * e50]
    np.testing.assert_array_equal(skipped, E0)                    # below e_min: not evaluated
    _, evaluated = results[0.0]
    change = 1.0 - evaluated / E0
    assert np.all(change > 0.0)                                   # the event did damage …
    bound = skipped_damage_bound(0.01 * e50, E0.min(), material.gamma)
    assert np.all(change <= bound) and bound < 1e-3               # … less than the stated bound


@cpu_only
@pytest.mark.parametrize("mode", ["end_of_loading", "fracture"])
def test_proportion_broken_follows_eq7_through_dem_impacts(ti_arch, mode):
    material = granulite()
    e50 = median_energy(material)
    probabilities = np.array([0.1, 0.3, 0.5, 0.7, 0.9]) if mode == "end_of_loading" else np.array([0.3, 0.7])
    per_energy = 200 if mode == "end_of_loading" else 100
    ek = model.fracture_energy_inverse_cdf(probabilities, e50, material.sigma)
    # fracture mode: fragments keep moving into the plane; a larger cut keeps them few
    extra = {} if mode == "end_of_loading" else dict(min_resolved_diameter=1.2 * RADIUS, max_progeny_per_parent=4)
    sim, breakage, ids = impact_scene(material, np.repeat(ek, per_energy),
                                      settings(replace_at=mode, **extra))
    breakage.step(400)
    broken = broken_parents(breakage, ids).reshape(probabilities.size, per_energy).mean(axis=1)
    # the parents' loading work is e v²/2 to 1.5 % (see above): P moves by < 0.007 from that
    expected = model.fracture_energy_cdf(ek, e50, material.sigma)
    half_width = Z * np.sqrt(expected * (1 - expected) / per_energy)      # Eq. 4
    assert np.all(np.abs(broken - expected) <= half_width), (broken, expected, half_width)
    table = breakage.event_table()
    first = table["generation"] == 0
    # body breakage only where eEk ≥ E, and never with more than the impact brought
    assert np.all(table["energy"] >= table["fracture_energy"])
    assert np.all(table["energy"][first] <= 1.01 * np.repeat(ek, per_energy).max())
    if mode == "fracture":
        # replaced as soon as eEk ≥ E (every step is a check): within what a step or two of loading add
        assert np.median(table["energy"][first] / table["fracture_energy"][first]) < 1.2
    # mass: resolved + fines constant to round-off through every event
    assert first.sum() > 0.3 * probabilities.size * per_energy
    assert abs(breakage.total_mass() - breakage.initial_mass) <= 1e-13 * breakage.initial_mass


def test_replacement_conserves_mass_and_momentum_and_bounds_kinetic_energy(ti_arch):
    """A spinning, moving sphere broken by its own contact: the fragments take over its motion."""
    material = granulite(sigma=0.2)
    e50 = median_energy(material)
    ek = 4.0 * e50                          # P(4 E50) = 1 - 3e-12 at σ = 0.2: all break
    sim, breakage, ids = impact_scene(material, [ek] * 6, settings(min_resolved_diameter=0.3 * RADIUS,
                                                                   max_progeny_per_parent=30,
                                                                   replace_at="fracture"),
                                      spacing=6.0)
    stir(sim)          # a sideways velocity and a spin each, so v + ω × r matters
    breakage.evaluate()
    for _ in range(2000):
        if len(breakage.event_log) >= 6:
            break
        events = len(breakage.event_log)
        breakage.step(1)
        if len(breakage.event_log) == events:
            continue
        after = sim.particles()
        for event in breakage.event_log[events:]:
            kids = after["parent_id"] == event.particle_id
            # (one fragment plus fines is a possible family: the unbiased sizes follow B up to x = 1)
            assert kids.sum() == event.progeny >= 1
            mk = after["mass"][kids]
            # mass: resolved + fines = parent (fines are the exact remainder)
            assert math.fsum(mk) + event.fines_mass == pytest.approx(event.mass, rel=1e-15, abs=0)
            # momentum: fragments + fines (moving with v) = parent
            v = np.array(event.velocity)
            momentum = (mk[:, None] * after["velocity"][kids]).sum(axis=0) + event.fines_mass * v
            np.testing.assert_allclose(momentum, event.mass * v, rtol=1e-12, atol=1e-12 * event.mass)
            # velocities inherit the rigid motion: ω of the parent for every fragment
            np.testing.assert_allclose(after["angular_velocity"][kids], np.tile(event.angular_velocity,
                                                                                 (kids.sum(), 1)))
            # KE just after ≤ KE before + 1 % of the event's energy (ΔKE = ½ ωᵀ(I_f − I_p)ω)
            assert event.kinetic_energy_after <= event.kinetic_energy_before + 0.01 * event.energy * event.mass
            assert np.all(after["generation"][kids] == 1) and np.all(after["family"][kids] == event.particle_id)
    assert len(breakage.event_log) >= 6
    assert abs(breakage.total_mass() - breakage.initial_mass) <= 1e-14 * breakage.initial_mass
    # no sibling starts in contact (the interim treatment: reduced contact radii) and none
    # touches the plane (placed inside the parent shrunk by its overlap), so no elastic energy
    # is released: the total KE only falls afterwards (contacts dissipate, gravity is off)
    ke = lambda p: 0.5 * np.sum(p["mass"] * np.sum(p["velocity"] ** 2, axis=1))
    start = ke(sim.particles())
    for _ in range(4):
        breakage.step(5)
        assert ke(sim.particles()) <= start * (1 + 1e-6)


def _break_all_at_once(material, energy, count, rounding=None, **extra):
    """count identical spheres hit the plane together; step until all parents broke."""
    chosen = settings(families="on_the_fly", **({} if rounding is None else {"rounding": rounding}),
                      **extra)
    sim, breakage, ids = impact_scene(material, [energy] * count, chosen)
    for _ in range(400):
        breakage.step(1)
        if broken_parents(breakage, ids).all():
            break
    return sim, breakage, ids


@cpu_only
def test_progeny_t10_follows_eq21_and_sizes_follow_eqs16_17(ti_arch):
    from breakdem.breakage.progeny import material_distribution, relative_edges

    material = granulite(sigma=0.2, b_prime=0.3)        # b' 0.3: t10 ≈ 25 %, a wide distribution
    e50 = median_energy(material)
    d = 2 * RADIUS
    # the deterministic families ("floor"): each within one sphere of B, the bound checked here
    # (the default "unbiased" sizes are right on average instead: tests/breakage/test_breakage_batch.py)
    sim, breakage, ids = _break_all_at_once(material, 3.0 * e50, 24, min_resolved_diameter=0.08 * d,
                                            max_progeny_per_parent=400, rounding="floor")
    assert broken_parents(breakage, ids).all()
    ident, diameters, masses = breakage.sizes()
    parent_of = dict(zip(sim.particles()["id"], sim.particles()["parent_id"]))
    edges = relative_edges(0.08, 20)
    t10_seen = []
    for event in breakage.event_log:
        # the kernel's t10 is Eq. 21 at the event's eEk and the particle's own E, with the k the
        # material's table gives at eEk/E50 (the consistent k: the numpy twin of the kernel's reading)
        k = model.eq21_k(event.energy, median_energy(material, event.diameter), material.sigma,
                         material.Emax_over_E50, b_prime=material.b_prime, k=material.k)
        assert event.t10 == pytest.approx(float(model.t10_particle(event.energy, event.fracture_energy,
                                                                   material.A, material.b_prime, k)),
                                          rel=law_rtol())
        kids = np.array([parent_of[i] == event.particle_id for i in ident])
        x = diameters[kids] / event.diameter
        m = masses[kids]
        # F at the family's sieves (fines pass every sieve) vs B of Eqs. 16-17 at that t10:
        # whole spheres make F exceed B by less than one sphere of the bin above (progeny docs)
        passing = np.array([(math.fsum(m[x <= e * (1 + 1e-12)]) + event.fines_mass) / event.mass
                            for e in edges[1:]])
        target = material_distribution(material, event.t10, event.diameter)(edges[1:])
        bound = edges[:-1] ** 3
        assert np.all(passing - target >= -1e-12) and np.all(passing - target < bound)
        t10_seen.append(passing[19])                 # edges[20] = 1/10: the t10 sieve
    t10_seen = np.array(t10_seen)
    expected = np.array([e.t10 for e in breakage.event_log])
    assert np.all((t10_seen - expected >= -1e-12) & (t10_seen - expected < edges[19] ** 3))
    assert expected.mean() > 0.15                    # the case tests a wide distribution


@cpu_only
def test_deterministic_for_a_fixed_seed(ti_arch):
    material = granulite()
    e50 = median_energy(material)
    runs = []
    for seed in (3, 3, 4):
        sim, breakage, ids = impact_scene(material, np.linspace(0.5, 3.0, 40) * e50,
                                          settings(replace_at="fracture", min_resolved_diameter=1.2 * RADIUS,
                                                   max_progeny_per_parent=4), seed=seed)
        breakage.step(200)
        p = sim.particles()
        order = np.argsort(p["id"])
        runs.append((breakage.event_table(), {k: v[order] for k, v in p.items()}))
    (t1, p1), (t2, p2), (t3, p3) = runs
    assert len(t1["time"]) > 5
    for key in t1:
        np.testing.assert_array_equal(t1[key], t2[key])
    for key in p1:
        np.testing.assert_array_equal(p1[key], p2[key])
    assert not np.array_equal(p1["fracture_energy"][:40], p3["fracture_energy"][:40])


@cpu_only
def test_repeated_impacts_follow_eqs13_14(ti_arch):
    material = granulite()
    e50 = median_energy(material)
    ek = float(model.fracture_energy_inverse_cdf(0.2, e50, material.sigma))   # sub-median
    count, impacts = 300, 4
    # elastic bounces (restitution 1) between two steel planes: the same energy at every impact
    sim, breakage, ids = impact_scene(material, [ek] * count, settings(), ceiling=True,
                                      restitution=1.0)
    observed = []
    for k in range(1, impacts + 1):
        for _ in range(2000):
            breakage.step(10)
            broken = broken_parents(breakage, ids)
            events, _, _ = breakage.last_events(ids)
            if np.all(events[~broken] >= k):
                break
        observed.append(broken.mean())
    _, measured, _ = breakage.last_events(ids[~broken])
    energy = float(np.mean(measured))                     # within 1.5 % of ek, see above
    expected = model.proportion_broken_repeated_impacts(
        impacts, energy, lambda E: model.fracture_energy_cdf(E, e50, material.sigma), material.gamma)
    half_width = Z * np.sqrt(expected * (1 - expected) / count)
    assert np.all(np.abs(np.array(observed) - expected) <= half_width), (observed, expected)
    assert expected[-1] > expected[0] + 3 * half_width[0] / Z   # damage matters in this case


# Batch consistency (one impact each vs Eq. 23 within statistical error): tests/breakage/test_breakage_batch.py


@cpu_only
def test_surface_mass_loss_in_a_loaded_contact_releases_no_energy(ti_arch):
    """A sphere resting on a plane is struck from above; its event ends while it still
    rebounds from the plane.  Eq. 15 waits until it touches nothing, so no contact energy is
    deleted and no stale contact force acts."""
    from breakdem.breakage.coupling import DemBreakage
    from breakdem.engine.simulation import Simulation

    import gc

    gc.collect()
    material = granulite(sigma=0.05, kappa=0.01)        # κ ×25: a visible radius change
    sim = Simulation(arch=arch_under_test(), capacity=CAPACITY, dt_safety=0.1, seed=2)
    m = sim.add_material("granulite", material.density, YOUNG, POISSON)
    steel = sim.add_material(*STEEL)
    for a, b in ((m, steel), (m, m), (steel, steel)):
        sim.set_contact(a, b, restitution=0.3)
    sim.add_plane((0, 0, 0), (0, 0, 1), steel)
    sim.add_particles([[0, 0, RADIUS]], RADIUS, m)
    breakage = DemBreakage(sim, {m: material}, settings())
    breakage.step(3000)                                  # settle onto the plane
    rest = sim.particles()
    assert abs(rest["velocity"][0, 2]) < 1e-3
    breakage.reset_events()                              # settling is not the event under test
    sim.add_particles([[0, 0, 3.02 * RADIUS]], RADIUS, steel, velocity=[[0, 0, -3.0]])
    total = lambda: sum(v for k, v in sim.energy().items() if k != "total")
    changed = False
    for _ in range(3000):
        mass_before = sim.particles()["mass"].copy()
        before = total()
        on_plane = np.any(sim.contacts()["j"] < 0)
        events = breakage.last_events([0])[0][0]
        breakage.step(1)
        if breakage.last_events([0])[0][0] > events:
            ended_on_plane = on_plane and np.any(sim.contacts()["j"] < 0)
        p = sim.particles()
        if p["mass"][p["material"] == m][0] < mass_before[p["material"] == m][0]:
            changed = True
            # applied with no contact on the sphere (a free flight) …
            index = int(np.flatnonzero(p["material"] == m)[0])
            c = sim.contacts()
            assert not (np.any(c["i"] == index) or np.any(c["j"] == index))
            # … the energy falls only by the lost mass's share (it leaves with the fines) and
            # never rises afterwards (contacts only dissipate; round-off of the sums allowed)
            assert total() <= before * (1 + 1e-12)
            after = total()
            for _ in range(500):
                breakage.step(1)
                assert total() <= after * (1 + 1e-9) + 1e-15
            break
    assert changed
    # the event itself ended while the sphere was still loaded by the plane
    assert ended_on_plane


@cpu_only
def test_mass_is_conserved_through_thousands_of_breakage_events(ti_arch):
    """Generations of breakage in place (every particle loaded beyond E), counted to round-off."""
    material = granulite()
    sim, breakage, ids = impact_scene(material, [1.0] * 150, settings(min_resolved_diameter=0.2 * RADIUS,
                                                                      max_progeny_per_parent=4),
                                      spacing=4.0)
    for generation in range(3):
        P = sim.P
        n = int(P.n_live[None])
        work = P.normal_work_loading.to_numpy()
        work[:n] = P.mass.to_numpy()[:n] * 1e7          # eEk = 1e7 J/kg ≥ every E
        P.normal_work_loading.from_numpy(work)
        breakage.evaluate()
        assert abs(breakage.total_mass() - breakage.initial_mass) <= 1e-13 * breakage.initial_mass
    assert len(breakage.event_log) > 2000
    # by the third generation every fragment is finer than d_min: the mass is all in the fines
    assert breakage.fines.total_mass > 0.9 * breakage.initial_mass


def test_elastic_energy_released_at_replacement_is_logged(ti_arch):
    """In fracture mode a parent is replaced while its contact with the plane is loaded; the
    fragments start unloaded, so the stored elastic energy drops by what the event log records
    (``elastic_energy_released``), to round-off; the energy table reports the running sum."""
    material = granulite(sigma=0.2)
    ek = 4.0 * median_energy(material)     # all break, on their first impact
    sim, breakage, _ = impact_scene(material, [ek] * 3, settings(min_resolved_diameter=0.3 * RADIUS,
                                                                 replace_at="fracture"))
    elastic = lambda: (lambda e: e["elastic_normal"] + e["elastic_tangential"])(sim.energy())
    drops = []
    original = breakage._replace

    def replace(count):
        before = elastic()
        original(count)
        sim.set_up()                         # the fragments' contacts, shielded by the ratchet
        drops.append((before, elastic(), breakage.event_log[-count:]))

    breakage._replace = replace
    for _ in range(400):
        breakage.step(1)
        if len(breakage.event_log) == 3:
            break
    assert len(breakage.event_log) == 3 and drops
    for before, after, events in drops:
        released = math.fsum(e.elastic_energy_released for e in events)
        assert released > 0.0
        # the parents' contacts with the plane held all the stored energy (the spheres are apart)
        assert before - after == pytest.approx(released, rel=1e-9, abs=1e-12 * before)
        # ≈ what the fracture took: a fraction of the impact energy m eEk, not more
        assert released < math.fsum(e.energy * e.mass for e in events)
    # the running sum (the energy table's column) is the sum of the measured drops
    assert breakage.elastic_energy_released() == pytest.approx(
        math.fsum(before - after for before, after, _ in drops), rel=1e-9)
