"""Breakage inside the DEM (Tavares 2022): stressing events, damage, replacement by progeny.

:class:`DemBreakage` attaches the Tavares model to a :class:`breakdem.engine.simulation.Simulation`:
the engine's fused step checks every breakable particle in every step
(:func:`breakdem.kernels.breakage.check_in_step`) and stops at a step where
one is to be replaced, which the host then does.  The definitions it implements:

Fracture energy at creation
    A breakable particle without one (``fracture_energy`` = 0: a feed
    particle, or a fragment just created) gets E = F⁻¹(u) of Eqs. 7-8 with
    the median of Eq. 10 for its own diameter, u = :func:`counter_uniform`
    (seed, particle id, 0).  Eq. 10 takes the factor 1/(1 + kp/ks) of the
    device the parameters were measured with (``test_surface``, steel by
    default), the same e the engine gives a particle against such a surface
    (the compliance split of the contact table, Eq. 9), so that in a
    particle–steel contact the share cancels in eEk/E as in the test.

Stressing event
    Every step is a check (see "Check interval" below).
    A particle's event starts at the first check where its accumulated
    normal loading work W (``normal_work_loading``: its compliance share,
    Eq. 9, of F_n dδ over every step in which a contact of it loaded, the
    DEM counterpart of Eq. 5) is above zero.  Its specific energy is
    eEk = W / m.  The event ends at the first check where the particle's
    total normal force ΣF_n (pairs + walls, last step) is at most
    ``end_fraction`` (0.1) of the event's peak, which includes "no contact
    left": one collision ends as the particle leaves; a bed loading-
    unloading cycle with several contacts ends when the load has gone.
    At the end W is reset to 0.

Outcomes
    - Body breakage: as soon as eEk ≥ E at a check during the event.  With
      ``replace_at = "fracture"`` (default) the particle is replaced at that
      check: E is the energy absorbed up to fracture (Eq. 5), and the work
      passed E inside the step, so the event's eEk is E (not the value at
      the step's end, which overshoots by up to one step's work and so
      depends on dt): its t10 is Eq. 21 at eEk = E, Eq. 22's primary
      breakage; its progeny take the rest of the event's load and can break
      again.  With
      ``replace_at = "end_of_loading"`` it is replaced at the first check
      where its loading work stopped growing (or the event ended), with eEk
      the whole loading work: the single-event reading of Eq. 21 used by the
      model's batch form (Eq. 23).  t10 = Eq. 21 at that eEk and E.
    - Otherwise, at the end of the event, when eEk ≥ ``min_event_energy``:
      D from Eq. 12 and E ← E (1 − D) (Eq. 11); ``damage`` keeps
      1 − Π(1 − D); surface breakage Eq. 15: mass m ← m (1 − ξ), radius
      r (1 − ξ)^(1/3), inertia 0.4 m r², and the mass lost kept per particle
      (fines with Eq. 19's distribution).  The mass change waits (pending)
      until the particle touches nothing: applied inside a contact that
      still carries load it deletes the contact's stored elastic energy
      (measured: 15 % of a sphere's energy at the end of a rebound at
      end_fraction 0.1) and leaves the last contact force acting for half a
      step on a contact that no longer exists (a damping artefact; tested).  In a bed that never unloads it stays pending.
    - Minimum event energy: events ending with eEk below it are dropped
      without the damage/surface evaluation (speed only; the model has no
      threshold; body breakage eEk ≥ E is checked whatever e_min).  The
      damage skipped per event is at most D(e_min/E), which
      ``skipped_damage_bound`` reports (tested: < 1e-3 at e_min = 0.01 E50).

Check interval: every step.  The check runs inside the engine's fused step
kernel, after the particle's contacts of the step were evaluated
(a ``ti.static`` branch: runs without breakage compile it out), so it adds
no kernel launch.  What cannot happen inside that parallel loop is left to
the host, which the kernel calls by a flag (``B.action``), like the
neighbour-rebuild flag: the step loop stops after that step (its x, v, ω
and forces are stored) and :meth:`DemBreakage.on_action` applies the due
surface losses (Eq. 15: other particles read a particle's mass and radius
in the same loop) and replaces the broken; fracture energies of new
particles are sampled before the next steps (:meth:`DemBreakage.before_steps`).
:meth:`DemBreakage.evaluate` runs one whole check from outside the step
(the kernel :func:`breakdem.kernels.breakage.evaluate_breakage`).  The
setting ``interval`` is accepted and ignored, so that scripts that pass it still run.
Cost on the settle benchmark with nothing breaking:
``benchmarks/results_breakage.md``.

Replacement (host, at the step where the particle broke)
    Progeny sizes for the particle's t10 (Eq. 21 -> Eqs. 16-18), cut at
    ``min_resolved_diameter`` and capped at ``max_progeny_per_parent`` and
    by ``max_particles`` (the rest: fines).  With ``rounding = "unbiased"``
    (default) the sizes are drawn per parent for the exact t10 by
    :func:`breakdem.breakage.progeny.unbiased_fragment_sizes` (stochastic
    rounding of the sphere counts with the parent's generator), so the mean
    product of a batch is B itself (``tests/breakage/test_breakage_batch.py``, and
    ``benchmarks/analysis_batch_eq23.md`` for why the deterministic families
    are not); they are placed on the fly whatever ``families`` says.  With
    ``rounding = "floor"`` the deterministic whole-sphere families come from a
    :class:`ProgenyFamilyTable` (nearest grid t10) or are built for the exact
    t10 (``families = "on_the_fly"``).  Placed inside the parent shrunk by
    its current deepest effective overlap, rotated by a random rotation
    drawn from ``numpy.random.default_rng([seed, parent id])``: no fragment
    starts in contact with the walls, striker or neighbours that were
    loading the parent, whose contact forces end with it (the elastic
    energy of those contacts is the energy the fracture consumed).
    Velocities v + ω × s (rigid motion, :mod:`breakdem.breakage.kinematics`);
    masses exactly m (D/d)³, fines = the exact remainder (added with their
    distribution to a :class:`FinesAccumulator`), so resolved + fines =
    parent; momentum conserved, ΔKE = ½ ωᵀ (I_family − I_p) ω.  Overlaps
    between siblings (and with a former sibling of the parent, when a
    fragment breaks again) are neutralised by the engine's δ0 ratchet
    (``Simulation.add_sibling_overlaps`` and ``shield_current_overlaps``;
    :func:`breakdem.breakage.placement.sibling_effective_overlap` is its
    numpy twin): such a pair feels max(δ − δ0, 0) with δ0 its overlap at
    creation, so no elastic energy is released and fragments keep their
    true radii.  The time step follows the smallest radius (engine
    set-up).  Fragments get generation + 1, parent id, family = parent id,
    fresh fracture energies before the next step (they can break again).

Determinism: all random numbers are keyed by (seed, particle id), and the
broken particles of a check are processed in id order, so a run does not
depend on thread order.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from breakdem.breakage.events import BreakageEvent
from breakdem.breakage.family_table import ProgenyFamilyTable, ScaledFamily
from breakdem.breakage.fines import FinesAccumulator
from breakdem.breakage.kinematics import fragment_velocities
from breakdem.breakage.placement import place_families, sibling_overlaps
from breakdem.breakage.progeny import (
    fragment_sizes,
    material_distribution,
    material_distributions,
    unbiased_family_sizes,
)
from breakdem.breakage.settings import (
    REPLACE_AT,
    BreakageSettings,
)
from breakdem.breakage.state import load_state, save_state
from breakdem.engine.views import contact_elastic_energies
from breakdem.kernels.breakage import (
    K_TABLE_NODES,
    MAX_BREAKAGE_MATERIALS,
    NO_EVENT,
    BreakageParameters,
    BreakageState,
    evaluate_breakage,
    prepare_breakage,
    settle_actions,
)
from breakdem.kernels.field_group import acquire, copy_into, fill, read, read_one, release, write
from breakdem.materials import DEM_BREAKAGE_FIELDS, SURFACE_BREAKAGE_FIELDS
from breakdem.model.damage import DAMAGE_TOLERANCE, damage
from breakdem.model.fracture_energy import (
    energy_share,
    stiffness_ratio,
)
from breakdem.model.sieves import root2_series
from breakdem.model.t10 import k_table

REFERENCE = ("Tavares (2022) KONA 39, 62-83: Eqs. 7-10 (fracture energy), 11-12 (damage), "
             "15/19 (surface breakage), 16-18/21 (progeny)")


def skipped_damage_bound(min_event_energy, fracture_energy, gamma):
    """Largest damage an event below ``min_event_energy`` [J/kg] would have done (Eq. 12 at e_min/E)."""
    return float(damage(min(float(min_event_energy) / float(fracture_energy), 1.0), gamma))


@dataclass
class _MaterialModel:
    material: object          # breakdem.materials.Material
    table: ProgenyFamilyTable | None = None
    surface_products: tuple | None = None   # (dA, λ) where κ > 0


class DemBreakage:
    """The Tavares model attached to a simulation (see the module docstring).

    ``sim``: a :class:`breakdem.engine.simulation.Simulation` whose particles are
    in place; ``materials``: {engine material id: :class:`breakdem.materials.Material`}
    for the breakable materials (others never break); ``settings``: a
    :class:`BreakageSettings`; ``seed``: drives every random number
    (default ``sim.seed``).  Advance with :meth:`step` / :meth:`run`
    instead of ``sim.step``.
    """

    def __init__(self, sim, materials, settings: BreakageSettings, seed=None):
        settings.check()
        self.sim = sim
        self.settings = settings
        self.seed = int(sim.seed if seed is None else seed) & 0xFFFFFFFF
        self.models: dict[int, _MaterialModel] = {}
        self.event_log: list[BreakageEvent] = []
        self.fines_body_mass = 0.0

        # containers from the engine's pool (compiled kernels are reused), given back with this object
        self._held = []
        weakref.finalize(self, _release_all, self._held)
        self.M = acquire(BreakageParameters)
        self._held.append(self.M)
        self.B = None
        parts = sim.particles()
        top = float(parts["radius"].max() * 2.0) if len(parts["radius"]) else 1.0
        sieves = settings.sieves
        if sieves is None:
            sieves = root2_series(top * (1.0 + 1e-9), settings.min_resolved_diameter / 64.0)
        self.fines = FinesAccumulator(sieves)
        self.fines_by_cell = {}      # isolation cell -> FinesAccumulator of its body-breakage fines
        M = self.M
        M.seed[None] = self.seed
        M.min_event_energy[None] = float(settings.min_event_energy)
        M.end_fraction[None] = float(settings.end_fraction)
        M.replace_at[None] = REPLACE_AT[settings.replace_at]
        M.damage_tolerance[None] = DAMAGE_TOLERANCE if sim.precision == "f64" else 1e-6
        k_rows = np.ones((MAX_BREAKAGE_MATERIALS, K_TABLE_NODES))   # Eq. 21's k per material (kernels/breakage.py)
        for material_id, material in materials.items():
            m = int(material_id)
            if not 0 <= m < MAX_BREAKAGE_MATERIALS:
                raise ValueError(f"material id must lie in 0..{MAX_BREAKAGE_MATERIALS - 1}, got {material_id!r}")
            values = material.require(*DEM_BREAKAGE_FIELDS)
            E_inf, d0, phi, sigma, gamma, A, b_prime, k = values
            kappa = material.kappa or 0.0
            surface = material.require(*SURFACE_BREAKAGE_FIELDS) if kappa > 0.0 else None
            ratio = stiffness_ratio(sim.setup.materials[m].young_modulus, sim.setup.materials[m].poisson_ratio,
                                    *settings.test_surface)
            M.breakable[m] = 1
            M.density[m] = sim.setup.materials[m].density
            M.E_inf[m], M.d0[m], M.phi[m] = E_inf, d0, phi
            M.test_energy_share[m] = float(energy_share(ratio))
            M.sigma[m], M.gamma[m], M.A[m], M.b_prime[m] = sigma, gamma, A, b_prime
            emax = material.Emax_over_E50
            M.Emax_over_E50[m] = 0.0 if emax is None or math.isinf(emax) else float(emax)
            M.k_log_ratio_first[m], M.k_log_ratio_step[m], k_rows[m] = k_table(sigma, emax, b_prime=b_prime, k=k)
            M.kappa[m] = kappa
            model = _MaterialModel(material, surface_products=surface)
            if settings.families == "table" and settings.rounding == "floor":   # else never used
                model.table = self._build_table(material, parts, m)
            self.models[m] = model
        write(M, {"k_table": k_rows})
        self.initial_mass = self.total_mass()
        self._prepared = None
        # the per-id state from the start, so the engine's first set-up already compiles its step
        # kernels with the breakage tables (the ones every later step uses)
        self._ensure_state()
        sim.attach_breakage(self)   # the engine checks breakage inside every step from now on

    # ------------------------------------------------------------------
    def _build_table(self, material, parts, m):
        s = self.settings
        of_material = parts["material"] == m
        d_max = float(2.0 * parts["radius"][of_material].max()) if np.any(of_material) else 1.0
        grid = s.t10_grid
        if grid is None:
            grid = np.linspace(0.005, min(float(material.A), 0.99), 40)
        x_min = min(s.min_resolved_diameter / d_max, 0.5)
        return ProgenyFamilyTable.for_material(material, grid, x_min, int(s.max_progeny_per_parent),
                                               bins_per_decade=s.bins_per_decade, seed=self.seed)

    def _ensure_state(self):
        """Per-id state covering every id the engine has handed out (grows by copy)."""

        needed = int(self.sim.P.next_id[None])
        if self.B is not None and self.B.id_capacity >= needed:
            return
        # power-of-two sizes from the container pool: a new run of a similar size reuses the
        # compiled kernels (kernels/field_group.py)
        size = 1 << max(12, int(math.ceil(math.log2(2 * max(needed, 1)))))
        new = acquire(BreakageState, size)
        if self.B is not None:
            copy_into(self.B, new, BreakageState.names)
            release(self.B)
            self._held.remove(self.B)
        self._held.append(new)
        self.B = new

    # ------------------------------------------------------------------
    def step(self, n=1):
        """Advance ``n`` steps; every step checks for breakage (inside the engine's step)."""
        self.sim.step(int(n))

    def run(self, duration):
        """Advance by ``duration`` seconds (whole steps)."""
        self.step(max(1, int(round(float(duration) / self.sim.dt))))

    def before_steps(self):
        """Called by the engine before a run of fused steps: per-id state for every id, fracture
        energies of particles that have none (new ones), when particles changed since last time."""

        sim = self.sim
        key = (id(sim.P), int(sim.P.next_id[None]), int(sim.P.n_live[None]))
        if key == self._prepared and self.B is not None:
            return
        self._ensure_state()
        if prepare_breakage(sim.P, self.M, self.B) < 0:
            self._ensure_state()
            prepare_breakage(sim.P, self.M, self.B)
        self._prepared = key

    def on_action(self):
        """Called by the engine at a step whose check raised ``B.action``: apply the due surface
        losses (Eq. 15), then replace the broken particles (a set-up follows)."""

        sim = self.sim
        broken = settle_actions(sim.P, sim.G, sim.L, sim.S, sim.H, self.M, self.B)
        if broken:
            self._replace(broken)
            self.B.n_broken[None] = 0
            self._ensure_state()      # room for the fragments' ids

    def evaluate(self):
        """One whole check now, from outside the step (kernel ``evaluate_breakage``): fracture
        energies, events, damage, surface loss, then replacement of the broken.  ``step`` needs
        none of this (it checks every step); a check right after a step sees no loading since
        that step's check."""

        sim = self.sim
        sim.set_up()
        if self.B is None:
            self._ensure_state()
        broken = evaluate_breakage(sim.P, sim.G, sim.L, sim.S, sim.H, self.M, self.B)
        if broken < 0:       # ids beyond the per-id state (nothing was done): grow it, check again
            self._ensure_state()
            broken = evaluate_breakage(sim.P, sim.G, sim.L, sim.S, sim.H, self.M, self.B)
        if broken:
            self._replace(broken)
            self.B.n_broken[None] = 0
            self._ensure_state()      # room for the fragments' ids

    # ------------------------------------------------------------------
    def _families(self, model, t10, diameters, masses, margins, rngs, caps):
        """The progeny of parents of one material (a :class:`ScaledFamily` each, in their order),
        sizes by ``settings.rounding``.

        ``t10`` (fractions), ``diameters`` d [m], ``masses`` [kg], ``margins`` [m] (the parents'
        deepest overlaps), ``rngs`` (each parent's own generator: rotation, sizes, placement) and
        ``caps`` one per parent.
        "unbiased" (the default of ``BreakageSettings.rounding``): sizes drawn per parent for the
        exact t10 (:func:`breakdem.breakage.progeny.unbiased_family_sizes`: the expected mass of a
        batch's progeny passing every sieve is B of Eqs. 16-18, so a batch reproduces Eq. 23 with
        Eq. 21's t10, ``tests/breakage/test_breakage_batch.py``), placed here whatever ``families``
        says (a table cannot hold them); the parents of one step are sized and placed together.
        "floor": the deterministic families (table or on the fly), each within one sphere of B but
        finer than B on average.
        """
        s = self.settings
        rotations = [_random_rotation(rng) for rng in rngs]
        if s.families == "table" and s.rounding == "floor":
            out = []
            for t, d, m, margin, rotation, cap in zip(t10, diameters, masses, margins, rotations, caps):
                plain = model.table.scaled(t, d, m, s.min_resolved_diameter, max_fragments=cap)
                if plain.count:
                    margin = min(margin, 0.5 * d - float(plain.radii.max()))
                out.append(model.table.scaled(t, d, m, s.min_resolved_diameter, margin=max(margin, 0.0),
                                              rotation=rotation, max_fragments=cap))
            return out
        d = np.asarray(diameters, dtype=float)
        if s.rounding == "unbiased":
            # unbiased sizes reach up to x = 1: keep the largest inside the parent shrunk by its overlap
            largest = np.clip(1.0 - 2.0 * np.asarray(margins) / d, 0.5, 1.0)
            sizes = unbiased_family_sizes(d, masses, material_distributions(model.material, t10, d),
                                          s.min_resolved_diameter, caps, rngs,
                                          bins_per_decade=s.bins_per_decade, largest=largest)
        else:
            sizes = [fragment_sizes(size, m, material_distribution(model.material, t, size),
                                    s.min_resolved_diameter, cap, bins_per_decade=s.bins_per_decade)
                     for t, size, m, cap in zip(t10, d, masses, caps)]
        radii = [z.diameters / 2.0 for z in sizes]
        room = [max(min(margin, 0.5 * size - float(r.max())), 0.0) if r.size else 0.0
                for margin, size, r in zip(margins, d, radii)]
        centres = place_families(radii, 0.5 * d, margins=room, rngs=rngs)
        out = []
        for t, z, r, c, rotation in zip(t10, sizes, radii, centres, rotations):
            offsets = c @ rotation.T if r.size else np.zeros((0, 3))
            pairs, overlaps = sibling_overlaps(offsets, r) if r.size else (np.zeros((0, 2), int), np.zeros(0))
            out.append(ScaledFamily(
                parent_diameter=z.parent_diameter, parent_mass=z.parent_mass, t10_requested=float(t),
                t10_family=float(t), offsets=offsets, diameters=z.diameters, masses=z.masses,
                fines_mass=z.fines_mass, fines_lump_diameters=z.fines_lump_diameters,
                fines_lump_masses=z.fines_lump_masses, fines_below_cut=z.fines_below_cut,
                cut_diameter=z.cut_diameter, cut_raised=False, built_on_the_fly=True,
                cap_reached=z.cap_reached, sibling_pairs=pairs, sibling_overlaps=overlaps))
        return out

    def _build_families(self, material, t10, radius, mass, ratio, pids, live):
        """The families of the parents broken in one step (id order), within the particle cap.

        Parents of one material are built together at the per-parent cap; a family that would
        take the run past ``settings.max_particles`` (counting the families before it) is built
        again with the room left.  Each parent draws from ``numpy.random.default_rng([seed, id])``."""
        s = self.settings
        cap = int(s.max_progeny_per_parent)
        families = [None] * len(pids)
        for m_id in np.unique(material):
            mine = np.flatnonzero(material == m_id)
            built = self._families(self.models[int(m_id)], t10[mine], 2.0 * radius[mine], mass[mine],
                                   ratio[mine] * radius[mine],
                                   [np.random.default_rng([self.seed, int(pid)]) for pid in pids[mine]],
                                   [cap] * mine.size)
            for k, family in zip(mine, built):
                families[k] = family
        if s.max_particles is not None:
            for k, pid in enumerate(pids):
                room = max(0, min(cap, int(s.max_particles) - (live - 1)))
                if families[k].count > room:
                    families[k] = self._families(self.models[int(material[k])], t10[k:k + 1],
                                                 2.0 * radius[k:k + 1], mass[k:k + 1],
                                                 ratio[k:k + 1] * radius[k:k + 1],
                                                 [np.random.default_rng([self.seed, int(pid)])], [room])[0]
                live += families[k].count - 1
        return families

    def _replace(self, count):
        sim, B, P = self.sim, self.B, self.sim.P
        broken = read(B, "broken_slot", "broken_energy", "broken_fracture_energy", "broken_t10")
        slots = broken["broken_slot"][:count]
        energy = broken["broken_energy"][:count]
        fracture = broken["broken_fracture_energy"][:count]
        t10 = broken["broken_t10"][:count]
        # host copies of the occupied slots only: past them a 32-bit field of odd capacity has one
        # padding entry that a 64-bit one lacks (kernels/field_group.py), so whole copies differ in length
        n_slots = int(P.n_live[None])
        parts = read(P, "id", "x", "v", "w", "mass", "material", "generation", "parent_id", "max_overlap_ratio",
                     "damage", "cell", rows=n_slots)
        ids = parts["id"][:n_slots][slots].astype(np.int64)
        order = np.argsort(ids, kind="stable")
        released = self._elastic_energy_of_contacts(slots)
        x = parts["x"][sim.state.parity, :n_slots]
        v, w = parts["v"][:n_slots], parts["w"][:n_slots]
        mass = parts["mass"][:n_slots]
        material, generation = parts["material"][:n_slots], parts["generation"][:n_slots]
        own_parent = parts["parent_id"][:n_slots]
        radius = self._mass_equivalent_radius(mass, material)
        ratio = parts["max_overlap_ratio"][:n_slots]
        parent = slots[order]                   # the broken, in id order
        families = self._build_families(material[parent], t10[order], radius[parent], mass[parent],
                                        ratio[parent], ids[order], sim.num_particles)
        t10_family = np.array([family.t10_family for family in families])
        fines = np.zeros((len(families), len(self.fines.classes)))
        for m_id in np.unique(material[parent]):
            mine = np.flatnonzero(material[parent] == m_id)
            fines[mine] = self.fines.family_fines(
                [families[k] for k in mine],
                material_distributions(self.models[int(m_id)].material, t10_family[mine], 2.0 * radius[parent][mine]))
        new = {k: [] for k in ("position", "radius", "mass", "velocity", "angular_velocity", "material",
                               "generation", "parent_id", "cell")}
        kinematics = []
        for family, i, pid, family_fines in zip(families, parent, ids[order], fines):
            i, pid = int(i), int(pid)
            R, m = float(radius[i]), float(mass[i])
            kin = fragment_velocities(v[i], w[i], m, R, family.offsets, family.masses, family.radii,
                                      family.fines_mass)
            kinematics.append(kin)
            cell = int(parts["cell"][i])
            self.fines.masses += family_fines
            if cell not in self.fines_by_cell:
                self.fines_by_cell[cell] = FinesAccumulator(self.fines.sieves)
            self.fines_by_cell[cell].masses += family_fines
            self.fines_body_mass = math.fsum([self.fines_body_mass, family.fines_mass])
            n = family.count
            new["position"].append(x[i] + family.offsets)
            new["radius"].append(family.radii)     # true radii: sibling overlaps go to the δ0 ratchet
            new["mass"].append(family.masses)
            new["velocity"].append(kin.velocities)
            new["angular_velocity"].append(kin.angular_velocities)
            new["material"].append(np.full(n, int(material[i])))
            new["generation"].append(np.full(n, int(generation[i]) + 1))
            new["parent_id"].append(np.full(n, pid))
            new["cell"].append(np.full(n, cell))    # fragments stay in their test's cell
        sim.remove_particles(ids[order])
        arrays = {key: np.concatenate(value) if value else np.zeros(0) for key, value in new.items()}
        total = arrays["radius"].size
        new_ids = np.zeros(0, dtype=np.int64)
        if total:
            new_ids = sim.add_particles(arrays["position"].reshape(-1, 3), arrays["radius"],
                                        arrays["material"].astype(np.int64),
                                        arrays["velocity"].reshape(-1, 3),
                                        arrays["angular_velocity"].reshape(-1, 3),
                                        cell=arrays["cell"].astype(np.int64),
                                        lineage={"mass": arrays["mass"], "generation": arrays["generation"],
                                                 "parent_id": arrays["parent_id"], "family": arrays["parent_id"]})
        start = 0
        siblings = []      # (ids a, ids b, δ0) of every family, registered at once
        for family, i, pid, k, kin in zip(families, parent, ids[order], order, kinematics):
            i, pid = int(i), int(pid)
            n = family.count
            fragment_ids = new_ids[start:start + n]
            if family.sibling_pairs.size:
                siblings.append((fragment_ids[family.sibling_pairs[:, 0]], fragment_ids[family.sibling_pairs[:, 1]],
                                 family.sibling_overlaps))
            start += n
            self.event_log.append(BreakageEvent(
                time=sim.time, particle_id=pid, diameter=2.0 * float(radius[i]), mass=float(mass[i]),
                energy=float(energy[k]), fracture_energy=float(fracture[k]), t10=float(t10[k]),
                progeny=n, fines_mass=float(family.fines_mass), generation=int(generation[i]),
                material=int(material[i]), t10_family=float(family.t10_family),
                parent_id=int(own_parent[i]),
                progeny_ids=tuple(int(j) for j in fragment_ids), velocity=tuple(v[i].tolist()),
                angular_velocity=tuple(w[i].tolist()), kinetic_energy_before=kin.kinetic_energy_before,
                kinetic_energy_after=kin.kinetic_energy_after, elastic_energy_released=float(released[k]),
                damage=float(parts["damage"][i]), cell=int(parts["cell"][i])))
        if siblings:
            sim.add_sibling_overlaps(*(np.concatenate(column) for column in zip(*siblings)))
        if total:
            # fragments can also overlap a former sibling of their parent (under its ratchet):
            # δ0 = the engine's δ for every overlap of the new ids, so none starts loaded
            sim.shield_current_overlaps(new_ids)

    # ------------------------------------------------------------------
    # read-out
    # ------------------------------------------------------------------
    def save_state(self):
        """The breakage state for a checkpoint (:func:`breakdem.breakage.state.save_state`)."""
        return save_state(self)

    def load_state(self, arrays, source="checkpoint"):
        """Restore what :meth:`save_state` returned, on a DemBreakage built from the same scene."""
        load_state(self, arrays, source)

    def reset_events(self):
        """Forget the open events and the loading work so far (e.g. after a settling phase)."""
        self.sim.reset_normal_work_loading()   # closes the events too (this object is its hook)

    def close_events(self, ids=None):
        """Close the open stressing events of particles ``ids`` (all if None) without evaluating them."""
        if self.B is None:
            return

        if ids is None:
            fill(self.B, NO_EVENT, "in_event")
            return
        state = read_one(self.B, "in_event")
        ids = np.asarray(ids, dtype=np.int64).ravel()
        state[ids[(ids >= 0) & (ids < self.B.id_capacity)]] = NO_EVENT   # (not len: it may hold a padding entry)
        write(self.B, {"in_event": state})

    def _elastic_energy_of_contacts(self, slots):
        """Elastic energy [J] stored in the contacts of each particle slot in ``slots`` (normal and
        tangential, as ``Simulation.energy``); a contact between two of them counts half to each."""

        slots = np.asarray(slots, dtype=np.int64)
        out = np.zeros(len(slots))
        if self.sim.state.setup_pending or not len(slots):
            return out
        contacts, normal, tangential = contact_elastic_energies(self.sim)
        energy = normal + tangential
        i, j = np.asarray(contacts["i"], dtype=np.int64), np.asarray(contacts["j"], dtype=np.int64)
        in_i, in_j = np.isin(i, slots), np.isin(j, slots) & (j >= 0)
        share = np.where(in_i & in_j, 0.5, 1.0) * energy
        order = np.argsort(slots)
        for side, mask in ((i, in_i), (j, in_j)):
            np.add.at(out, order[np.searchsorted(slots[order], side[mask])], share[mask])
        return out

    def elastic_energy_released(self):
        """Elastic energy [J] removed with the replaced parents' contacts so far (sum over the
        event log's ``elastic_energy_released``)."""
        return math.fsum(e.elastic_energy_released for e in self.event_log)

    def _mass_equivalent_radius(self, mass, material):
        density = np.array([m.density for m in self.sim.setup.materials])[np.asarray(material)]
        return np.cbrt(3.0 * np.asarray(mass) / (4.0 * math.pi * density))

    def sizes(self):
        """(ids, mass-equivalent diameters [m], masses [kg]) of the live particles."""
        parts = self.sim.particles()
        return parts["id"], 2.0 * self._mass_equivalent_radius(parts["mass"], parts["material"]), parts["mass"]

    def last_events(self, ids):
        """Per particle id: (events evaluated, eEk [J/kg] and E before it [J/kg] of the last one)."""
        ids = np.asarray(ids, dtype=np.int64)
        last = read(self.B, "event_count", "last_event_energy", "last_event_fracture_energy")
        return (last["event_count"][ids], last["last_event_energy"][ids], last["last_event_fracture_energy"][ids])

    def surface_mass_lost(self):
        """{material id: mass [kg] lost by surface breakage (Eq. 15) so far}."""
        if self.B is None:
            return {m: 0.0 for m in self.models}
        n = int(self.sim.P.next_id[None])
        arrays = read(self.B, "surface_mass_lost", "material_of_id")
        lost, material = arrays["surface_mass_lost"][:n], arrays["material_of_id"][:n]
        return {m: math.fsum(lost[material == m]) for m in self.models}

    def total_mass(self):
        """Resolved particles + body-breakage fines + surface-breakage fines [kg] (constant)."""
        parts = self.sim.particles()
        return math.fsum([math.fsum(parts["mass"]), self.fines.total_mass,
                          *self.surface_mass_lost().values()])

    def product_size_distribution(self, sieves=None):
        """(sieves [m], fraction passing): resolved particles + fines (body Eqs. 16-18, surface Eq. 19)."""
        product = FinesAccumulator(self.fines.sieves if sieves is None else sieves)
        if sieves is None:
            product.masses = self.fines.masses.copy()
        elif self.fines.total_mass > 0:
            raise ValueError("a sieve series other than the run's needs the fines re-binned; "
                             "give it in BreakageSettings(sieves=...)")
        for m, lost in self.surface_mass_lost().items():
            if lost > 0:
                dA, lam = self.models[m].surface_products
                product.add_surface_products(lost, dA, lam)
        _, diameters, masses = self.sizes()
        return product.product_size_distribution(diameters, masses)

    def product_masses_by_cell(self, cells):
        """Mass [kg] of each cell's product per class of the run's sieve series, shape (cells, classes):
        its resolved particles (mass-equivalent sizes), body fines (Eqs. 16-18) and surface products
        (Eq. 19) — the product of each test of a campaign (cells 0 .. ``cells`` − 1)."""
        classes = self.fines.classes
        masses = np.zeros((int(cells), len(classes)))
        for c, fines in self.fines_by_cell.items():
            masses[c] += fines.masses
        parts = self.sim.particles()
        diameters = 2.0 * self._mass_equivalent_radius(parts["mass"], parts["material"])
        np.add.at(masses, (parts["cell"], classes.class_of(np.maximum(diameters, 1e-300))), parts["mass"])
        if self.B is not None:
            n = int(self.sim.P.next_id[None])
            arrays = read(self.B, "surface_mass_lost", "material_of_id")
            lost, material, cell = arrays["surface_mass_lost"][:n], arrays["material_of_id"][:n], self.cell_of_ids(parts)
            for m in self.models:
                mine = (material == m) & (lost > 0)
                if not np.any(mine):
                    continue
                share = FinesAccumulator(self.fines.sieves)
                share.add_surface_products(1.0, *self.models[m].surface_products)   # per kg lost
                np.add.at(masses, cell[mine], lost[mine, None] * share.masses[None, :])
        return masses

    def cell_of_ids(self, parts=None):
        """The isolation cell of every particle id so far (live ones, and broken ones by their event);
        ``parts``: ``sim.particles()`` when the caller has read them already."""
        n = int(self.sim.P.next_id[None])
        cell = np.zeros(n, dtype=np.int64)
        for e in self.event_log:
            cell[e.particle_id] = e.cell
        parts = self.sim.particles() if parts is None else parts
        cell[parts["id"]] = parts["cell"]
        return cell

    def fines_at_sizes(self):
        """Unresolved fines (body + surface breakage) as (diameters [m], masses [kg]): the mass of
        each class of the run's sieve series at its geometric mean size (the pan at s_last/√2)."""
        product = FinesAccumulator(self.fines.sieves)
        product.masses = self.fines.masses.copy()
        for m, lost in self.surface_mass_lost().items():
            if lost > 0:
                dA, lam = self.models[m].surface_products
                product.add_surface_products(lost, dA, lam)
        sieves = product.sieves
        sizes = np.append(np.sqrt(sieves[:-1] * sieves[1:]), sieves[-1] / math.sqrt(2.0))
        keep = product.masses > 0
        return sizes[keep], product.masses[keep]

    def event_rows(self, start=0):
        """Events ``start:`` as dicts with the keys of :data:`breakdem.output.tables.EVENT_COLUMNS`."""
        return [{"time_s": e.time, "particle_id": e.particle_id, "parent_id": e.parent_id,
                 "generation": e.generation, "diameter_m": e.diameter, "specific_energy_J_kg": e.energy,
                 "fracture_energy_J_kg": e.fracture_energy, "outcome": "body_breakage", "t10": e.t10,
                 "progeny_count": e.progeny, "fines_mass_kg": e.fines_mass}
                for e in self.event_log[start:]]

    def feed_outcomes(self):
        """One row per particle of the feed (generation 0), broken or not, as dicts with the keys of
        :data:`breakdem.output.tables.OUTCOME_COLUMNS`, by id.

        A survivor's row has its stressing events (those that ended below E: Eqs. 11-12 and 15
        applied), the eEk of its last one, its fracture energy now and its damage; a broken
        particle's the event that broke it (time, eEk, E, t10, progeny, fines) and its damage
        before.  ``sampled_fracture_energy_J_kg`` is E / (1 − damage), the value drawn from
        Eqs. 7-10 at its creation.  ``surface_mass_lost_kg``: Eq. 15 losses of the particle itself.
        """
        rows = []
        state = read(self.B, "event_count", "last_event_energy", "surface_mass_lost")
        broken = {e.particle_id: e for e in self.event_log if e.generation == 0}
        parts = self.sim.particles()
        feed = parts["generation"] == 0
        ids, mass, material = parts["id"][feed], parts["mass"][feed], parts["material"][feed]
        diameters = 2.0 * self._mass_equivalent_radius(mass, material) if ids.size else np.zeros(0)
        energy, damage = parts["fracture_energy"][feed], parts["damage"][feed]
        row_of = {int(pid): k for k, pid in enumerate(ids)}
        for pid in sorted(set(row_of) | set(broken)):
            count, lost = int(state["event_count"][pid]), float(state["surface_mass_lost"][pid])
            if pid in broken:
                e = broken[pid]
                rows.append(dict(particle_id=pid, outcome="body_breakage", stressing_events=count + 1,
                                 last_specific_energy_J_kg=e.energy, fracture_energy_J_kg=e.fracture_energy,
                                 damage=e.damage, sampled_fracture_energy_J_kg=_undamaged(e.fracture_energy, e.damage),
                                 diameter_m=e.diameter, time_s=e.time, t10=e.t10, progeny_count=e.progeny,
                                 fines_mass_kg=e.fines_mass, surface_mass_lost_kg=lost))
                continue
            k = row_of[pid]
            rows.append(dict(particle_id=pid, outcome="unbroken", stressing_events=count,
                             last_specific_energy_J_kg=float(state["last_event_energy"][pid]) if count else 0.0,
                             fracture_energy_J_kg=float(energy[k]), damage=float(damage[k]),
                             sampled_fracture_energy_J_kg=_undamaged(float(energy[k]), float(damage[k])),
                             diameter_m=float(diameters[k]), time_s="", t10="", progeny_count="", fines_mass_kg="",
                             surface_mass_lost_kg=lost))
        return rows

    def event_table(self):
        """The event log as a dict of numpy columns (one row per body-breakage event)."""
        names = ("time", "particle_id", "diameter", "mass", "energy", "fracture_energy", "t10", "progeny",
                 "fines_mass", "generation", "material", "t10_family")
        return {name: np.array([getattr(e, name) for e in self.event_log]) for name in names}


def _undamaged(fracture_energy, damage):
    """The fracture energy before damage (Eq. 11: E = E0 (1 − D) per event, 1 − Π(1 − D) accumulated)."""
    return fracture_energy / (1.0 - damage) if damage < 1.0 else float("nan")


def _release_all(held):
    while held:
        release(held.pop())


def _random_rotation(rng):
    """A uniformly random rotation matrix (scipy), from the parent's own generator."""
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=rng).as_matrix()


def settings_from_scene(scene, sieves=None) -> BreakageSettings:
    """The :class:`BreakageSettings` of a scene's ``[breakage]`` table; ``sieves`` [m] as in :func:`from_scene`."""
    b = scene.breakage
    return BreakageSettings(min_resolved_diameter=b.min_resolved_size,
                            max_progeny_per_parent=int(b.max_progeny_per_parent),
                            max_particles=b.max_particles, min_event_energy=b.min_event_energy,
                            replace_at=b.replace_at,
                            sieves=None if sieves is None else np.asarray(sieves, dtype=float))


def from_scene(scene, sim, material_ids, sieves=None):
    """The :class:`DemBreakage` of a scene with ``[breakage] enabled = true`` (runner hook).

    Breakable: every material of a particle population that has a breakage
    model (``scene.materials[name].model``); ``sieves`` [m]: the run's output
    series (fines and product on the same sieves).  A material without the
    parameters breakage needs raises :class:`breakdem.materials.MaterialError`
    naming them.
    """
    names = scene.particle_materials()
    models = {material_ids[n]: scene.materials[n].model for n in names if scene.materials[n].model is not None}
    if not models:
        raise ValueError("breakage.enabled = true but no particle material has a breakage model "
                         "(give the material a `table`, `file` or `breakage` parameters)")
    return DemBreakage(sim, models, settings_from_scene(scene, sieves), seed=scene.simulation.seed)
