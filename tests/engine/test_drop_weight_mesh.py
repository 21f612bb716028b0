"""Drop weight with mesh strikers: energy balance and normal-work bookkeeping through the engine.

One simulation, two columns side by side (one kernel compilation): a
granulite sphere (the 28.9 mm particle of scenes/drop_weight_single.toml)
resting on the bundled anvil mesh, on the vertex shared by six triangles,
struck by a 5 kg rigid striker guided along z (free_axes (0, 0, 1)) that
starts touching it with the drop speed of 36 J/kg: in column 1 the flat-faced
cylinder striker, in column 2 the triangulated ball striker (flat facets:
R* = r), in column 3 an exact sphere surface of the same radius (R* = r R_s/(r + R_s)).  Steel has a
finite modulus, so the loading work is split between particle and steel by
the compliance shares.

Checks, every step through the compression and the rebound:

- energy balance: kinetic + gravitational + elastic (from the contacts'
  overlaps and tangential springs; the engine's ``energy()`` agrees) +
  damping dissipation (integrated here from the contacts' normal force
  minus its Hertz part, ∫ F_damp dδ) equals its initial value.  At peak
  compression this says: stored energy = drop energy (initial kinetic
  energy + the weight's work) − dissipation − residual kinetic energy;
- the particle's ``normal_work_loading`` equals the largest value so far of
  the sum over its contacts of share × the contact's normal work, each
  contact's work equals the kernels' (kernels/contact_response.py, the
  kinetic energy the contact takes in each step, signed) computed here from
  the sampled forces, overlaps and velocities, and at the peak it is the
  particle's share of the drop energy.
"""


import numpy as np
import pytest

from breakdem.contact import laws
from support.paths import REPO
from support.materials import STEEL

MESHES = REPO / "scenes" / "meshes"
RADIUS = 0.01445
STRIKER_MASS = 5.0
SPECIFIC_ENERGY = 36.0  # J/kg (Tavares 2022, Eq. 2: E = M g h / m_p)
G = 9.81


def normal_work_increment(delta, delta_prev, fn, fn_prev, rate, m_eff, dt):
    """The kernels' normal work of one step (kernels/contact_response.py), on the host."""
    force, force_prev = max(fn, 0.0), max(fn_prev, 0.0)
    travel = max(dt * rate, delta) if delta_prev == 0.0 else delta - delta_prev
    return 0.5 * (force + force_prev) * travel - dt * dt * (force ** 2 - force_prev ** 2) / (8.0 * m_eff)


@pytest.fixture(scope="module")
def drop(ti_arch):
    from breakdem.engine.simulation import Simulation

    # dt = 0.3 T_R (the largest allowed): ~230 steps per impact keeps the per-step read-outs short
    sim = Simulation(arch=ti_arch, precision="f64", gravity=(0.0, 0.0, -G), capacity=8, dt_safety=0.3)
    rock = sim.add_material("granulite", density=2700.0, young_modulus=7.0e10, poisson_ratio=0.25)
    steel = sim.add_material(*STEEL)
    sim.set_contact(rock, steel, restitution=0.5, friction=0.5)
    sim.set_contact(rock, rock, restitution=0.5, friction=0.5)
    columns = (0.0, 0.3, 0.6)
    ball_radius = 0.025
    particle_mass = 4.0 / 3.0 * np.pi * RADIUS ** 3 * 2700.0
    speed = np.sqrt(2.0 * SPECIFIC_ENERGY * particle_mass / STRIKER_MASS)  # ½ M v² = E m_p
    strikers = []
    for x, name, offset in ((columns[0], "flat_striker_d60mm.stl", 0.0), (columns[1], "ball_striker_r25mm.stl", 0.025)):
        sim.add_mesh(MESHES / "anvil_plate_80mm.stl", steel, translation=(x, 0.0, 0.0), contacts_per_particle=1)
        strikers.append(sim.add_mesh(MESHES / name, steel, kinematics="rigid", mass=STRIKER_MASS,
                                     free_axes=(0, 0, 1), velocity=(0.0, 0.0, -speed),
                                     translation=(x, 0.0, 2.0 * RADIUS + offset), contacts_per_particle=1))
    sim.add_mesh(MESHES / "anvil_plate_80mm.stl", steel, translation=(columns[2], 0.0, 0.0), contacts_per_particle=1)
    ball = sim.add_sphere((columns[2], 0.0, 2.0 * RADIUS + ball_radius), ball_radius, steel, kinematics="rigid",
                          mass=STRIKER_MASS, free_axes=(0, 0, 1), velocity=(0.0, 0.0, -speed))
    strikers.append(ball)
    ball_contact = -1 - ball.index  # the j of its contacts
    # every contact starts at zero overlap, so the bookkeeping here starts from zero too
    ids = sim.add_particles(np.array([[x, 0.0, RADIUS] for x in columns]), RADIUS, rock)

    Y = laws.effective_youngs_modulus(7.0e10, 0.25, STEEL[2], STEEL[3])
    G_eff = laws.effective_shear_modulus(7.0e10, 0.25, STEEL[2], STEEL[3])
    share = laws.energy_share(7.0e10, 0.25, STEEL[2], STEEL[3])  # the particle's share of a rock–steel contact
    previous = {}        # (particle id, wall) -> (overlap, normal force, damping force)
    host_work = {}       # (particle id, wall) -> loading work (the kernels' formula)
    gravity = np.array([0.0, 0.0, -G])
    dt = sim.dt
    dissipated = 0.0
    rows = []
    engine_energy = []   # (engine energy(), the same computed here) every 10 steps
    for step in range(900):
        sim.step(1)
        p = sim.particles()
        c = sim.contacts()
        bodies = [sim.body(s) for s in strikers]
        # the half-step velocities the step's forces saw: v(t + dt) = v_half + ½ dt a(t + dt)
        half = p["velocity"] - 0.5 * dt * (p["force"] / p["mass"][:, None] + gravity)
        striker_half = {}
        for s, b in zip(strikers, bodies):
            for wall in getattr(s, "walls", (s,)):      # a mesh's contact-slot walls, or the sphere
                striker_half[-1 - wall.index] = b["velocity"] - 0.5 * dt * (b["force"] / STRIKER_MASS + gravity) \
                    * (0, 0, 1)
        elastic = 0.0
        for k in range(len(c["i"])):
            key = (int(p["id"][c["i"][k]]), int(c["j"][k]))
            delta, fn = float(c["overlap"][k]), float(c["normal_force"][k])
            R_eff = RADIUS * ball_radius / (RADIUS + ball_radius) if key[1] == ball_contact else RADIUS
            # stored energy: 8/15 Y* √R* δ^(5/2) (normal) + ½ k_t |ξ|² (tangential spring)
            xi = np.asarray(c["tangential_history"][k])
            elastic += 8.0 / 15.0 * Y * np.sqrt(R_eff) * delta ** 2.5 \
                + 0.5 * float(laws.mindlin_tangential_stiffness(G_eff, R_eff, delta)) * float(xi @ xi)
            f_damp = fn - float(laws.hertz_normal_force(Y, R_eff, delta))
            d0, f0, fd0 = previous.get(key, (0.0, 0.0, 0.0))
            dissipated += 0.5 * (f_damp + fd0) * (delta - d0)
            i, n = int(c["i"][k]), np.asarray(c["normal"][k])
            m_i = float(p["mass"][i])
            wall_half = striker_half.get(key[1], np.zeros(3))
            m_eff = m_i * STRIKER_MASS / (STRIKER_MASS + n[2] ** 2 * m_i) if key[1] in striker_half else m_i
            rate = -float((half[i] - wall_half) @ n)
            host_work[key] = host_work.get(key, 0.0) + normal_work_increment(delta, d0, fn, f0, rate, m_eff, dt)
            previous[key] = (delta, fn, f_damp)
        for key in set(previous) - {(int(p["id"][c["i"][k]]), int(c["j"][k])) for k in range(len(c["i"]))}:
            d0, f0, fd0 = previous.pop(key)  # contact ended: it unloaded to δ = 0 within this step
            dissipated += 0.5 * fd0 * (0.0 - d0)
            host_work.pop(key, None)
        striker_energy = sum(0.5 * STRIKER_MASS * b["velocity"][2] ** 2 + STRIKER_MASS * G * b["position"][2]
                             for b in bodies)
        m, v, w = p["mass"], p["velocity"], p["angular_velocity"]
        particle_energy = float(np.sum(0.5 * m * np.sum(v * v, axis=1)
                                       + 0.5 * 0.4 * m * p["radius"] ** 2 * np.sum(w * w, axis=1)
                                       + m * G * p["position"][:, 2]))
        mechanical = particle_energy + elastic + striker_energy
        if step % 10 == 0:
            e = sim.energy()
            engine_energy.append((e["elastic_normal"] + e["elastic_tangential"], elastic))
        work_by_particle = {}
        for k in range(len(c["i"])):
            pid = int(p["id"][c["i"][k]])
            work_by_particle[pid] = work_by_particle.get(pid, 0.0) + float(c["normal_work_loading_i"][k])
        order = np.argsort(p["id"])
        rows.append(dict(
            mechanical=mechanical, dissipated=dissipated, elastic=elastic,
            striker_velocity=[b["velocity"][2] for b in bodies],
            normal_work_loading=p["normal_work_loading"][order],
            contact_work_sum=np.array([work_by_particle.get(int(i), 0.0) for i in ids]),
            contact_counts=np.bincount(c["i"], minlength=len(ids))[order],
            engine_work={(int(p["id"][c["i"][k]]), int(c["j"][k])): float(c["work"][k]) for k in range(len(c["i"]))},
            host_work=dict(host_work)))
        if all(v > 0.0 for v in rows[-1]["striker_velocity"]) and len(rows) > 50 \
                and rows[-1]["contact_counts"].max() < 2:
            break
    return dict(rows=rows, speed=speed, particle_mass=particle_mass, share=share, dt=sim.dt,
                engine_energy=np.array(engine_energy))


@pytest.mark.taichi
def test_striker_rebounds_and_each_particle_has_one_contact_per_surface(drop):
    rows = drop["rows"]
    counts = np.array([r["contact_counts"] for r in rows])
    assert counts.max() == 2  # anvil + striker, never a second one from a shared edge or vertex
    assert all(v > 0.0 for v in rows[-1]["striker_velocity"])  # both strikers bounced back


@pytest.mark.taichi
def test_energy_balance_with_damping(drop):
    rows = drop["rows"]
    drop_energy = 3 * SPECIFIC_ENERGY * drop["particle_mass"]  # three columns
    initial = rows[0]["mechanical"] + rows[0]["dissipated"]
    balance = np.array([r["mechanical"] + r["dissipated"] - initial for r in rows])
    elastic = np.array([r["elastic"] for r in rows])
    dissipated = np.array([r["dissipated"] for r in rows])
    peak = int(np.argmax(elastic))
    # the test is not trivial: at peak compression most of the drop energy is
    # stored (measured 97 %, with the weight's work during the compression) and
    # some has been dissipated (4 % at the peak, 8 % in all: e = 0.5, but the
    # damping of a wall contact scales with the particle mass, not the striker's)
    assert elastic[peak] > 0.5 * drop_energy and dissipated[peak] > 0.02 * drop_energy
    # stored energy at peak compression = drop energy (initial kinetic energy +
    # the weight's work down to the peak) − dissipation − residual kinetic energy
    # is the balance below evaluated at the peak
    # Velocity Verlet conserves energy to O((dt/t_c)²) and the trapezoid sums of
    # the dissipation have an error of the same order; with ~110 steps to
    # the peak that is ~1e-4 of the drop energy (measured: 4.3e-5).  5e-4 is the bound.
    assert np.abs(balance).max() < 5e-4 * drop_energy, np.abs(balance).max() / drop_energy
    # the engine's energy() (which takes R* of the sphere surface from
    # breakdem.engine.surfaces) reports the same stored energy as the sum here
    engine, here = drop["engine_energy"].T
    assert here.max() > 0.5 * drop_energy
    np.testing.assert_allclose(engine, here, rtol=1e-12, atol=1e-12 * drop_energy)


@pytest.mark.taichi
def test_normal_work_bookkeeping_sums_to_the_contact_work(drop):
    rows = drop["rows"]
    checked = 0
    running = np.zeros(3)
    for r in rows:
        if r["contact_counts"].sum() == 0:
            continue
        # the engine's per-particle loading work is the largest sum so far of share × contact work
        # of the contacts alive now, as long as no contact has ended (the anvil and striker
        # contacts persist through the compression)
        if r["contact_counts"].min() == 2:
            running = np.maximum(running, r["contact_work_sum"])
            np.testing.assert_allclose(r["normal_work_loading"], running, rtol=1e-12, atol=1e-15)
            checked += 1
        # each contact's loading work equals the kernels' formula on the sampled forces and velocities
        for key, work in r["engine_work"].items():
            assert work == pytest.approx(r["host_work"].get(key, 0.0), rel=1e-9, abs=1e-15)
    assert checked > 20
    # the share is the particle's compliance fraction, (1-ν²)/E of granulite over the sum
    assert 0.5 < drop["share"] < 1.0


@pytest.mark.taichi
def test_the_loading_work_of_the_drop_is_the_particles_share_of_its_energy(drop):
    """The particle, squeezed between striker and anvil, absorbs at the peak of its loading the
    drop energy (½ M v², plus the weight's work down to the peak, 2e-4 of it here) less the
    kinetic energy left in the particle and striker at that moment, split by the compliance
    share: eEk = e Ek within 2.5 % at dt = 0.3 T_R (measured −0.7 % to −0.9 % over the three
    strikers; the shortfall is second order in dt: −0.9 % at 0.2 T_R, −0.06 % at 0.05 T_R
    between flat planes, benchmarks/results_loading_work.md).  Summing only the loading steps
    of each contact would count the load the two contacts pass back and forth again and again."""
    rows = drop["rows"]
    peak = np.max([r["normal_work_loading"] for r in rows], axis=0)
    expected = drop["share"] * SPECIFIC_ENERGY * drop["particle_mass"]
    np.testing.assert_allclose(peak, expected, rtol=2.5e-2)
