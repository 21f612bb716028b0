"""Breakage inside the DEM: the Tavares (2022) laws as ``@ti.func`` and the event kernel.

The laws here are line-for-line copies of the numpy model
(:mod:`breakdem.model`), which is the oracle they are tested against
(``tests/breakage/test_breakage_kernel_laws.py``):

- :func:`fracture_energy_inverse_cdf` Eqs. 7-8 inverted (sampling at creation),
  with :func:`standard_normal_quantile` (Acklam's rational approximation,
  relative error < 1.2e-9 in the quantile; scipy's ``ndtri`` in the twin);
- :func:`median_fracture_energy` Eq. 10; :func:`damage` Eq. 12 (safeguarded
  Newton, the twin of :func:`breakdem.model.damage`); :func:`t10_particle`
  Eq. 21; :func:`surface_mass_loss` Eq. 15;
- :func:`counter_uniform`: a counter-based uniform number keyed by
  (seed, particle id, counter), so a sampled fracture energy depends on the
  particle, never on thread order (numpy twin:
  :func:`breakdem.breakage.coupling.counter_uniform`).

The per-particle event bookkeeping of one check (event start, peak ΣF_n,
loading test, will-break, event end with Eqs. 11-12 and the Eq. 15 pending
surface loss) is :func:`advance_event`.  It runs

- inside the fused step (:func:`check_in_step`, called from
  ``kernels/step.compute_forces_and_advance`` when ``has_breakage``), every
  step: it changes only per-id event state and i's own ``fracture_energy``,
  ``damage`` and ``normal_work_loading``, which no other particle reads in
  that loop.  What must not happen there is left to the host: a particle to
  replace, or a pending surface loss now due (a mass/radius change, read by
  the other particles of the same loop), raises ``breakage_state.action``; the host then
  stops the step loop at that step and calls :func:`settle_actions`
  (surface losses, the broken list) and replaces the broken;
- in :func:`evaluate_breakage`, a whole check launched by the host
  (``DemBreakage.evaluate``: a check now, outside the step).

Fracture energies of new particles are sampled by :func:`prepare_breakage`
(host-launched after particles were added) or :func:`evaluate_breakage`.
What a stressing event is, and what happens at its end, is documented in
:mod:`breakdem.breakage.coupling`.
"""

import taichi as ti

from .field_group import FieldGroup, real_type
from .schedule import loop_end

MAX_BREAKAGE_MATERIALS = 32
K_TABLE_NODES = 128  # = breakdem.model.t10.K_TABLE_NODES
DAMAGE_MAX_ITERATIONS = 60  # = breakdem.model.damage.DAMAGE_MAX_ITERATIONS
DAMAGE_TOLERANCE = 1e-13  # = breakdem.model.damage.DAMAGE_TOLERANCE (f64)

# what evaluate_breakage decided for a particle (per id, read by the host)
NO_EVENT, IN_EVENT = 0, 1
REPLACE_AT_FRACTURE, REPLACE_AT_END_OF_LOADING = 0, 1


@ti.data_oriented
class BreakageParameters:
    """Per-material model parameters (written by the host only) and run settings.

    ``k_table[m, j]`` is Eq. 21's k at ln(eEk/E50) = ``k_log_ratio_first[m] + j k_log_ratio_step[m]``
    (:func:`breakdem.model.t10.k_table`), read by :func:`eq21_k`.
    """

    def __init__(self):
        real = real_type()
        g = self.group = FieldGroup()
        m = MAX_BREAKAGE_MATERIALS
        g.scalar(self, "breakable", ti.i32, m)
        for name in (
            "density",
            "E_inf",
            "d0",
            "phi",
            "test_energy_share",
            "sigma",
            "Emax_over_E50",
            "gamma",
            "A",
            "b_prime",
            "kappa",
            "k_log_ratio_first",
            "k_log_ratio_step",
        ):
            g.scalar(self, name, real, m)
        # Eq. 21's k against ln(eEk/E50) per material (breakdem.model.t10.k_table; constant for a fixed k)
        g.scalar(self, "k_table", real, (m, K_TABLE_NODES))
        g.scalar(self, "seed", ti.u32, ())
        g.scalar(self, "min_event_energy", real, ())  # J/kg: events below are not evaluated
        g.scalar(self, "end_fraction", real, ())  # event ends when ΣF_n ≤ end_fraction · peak
        g.scalar(self, "replace_at", ti.i32, ())
        g.scalar(self, "damage_tolerance", real, ())
        g.finalize()


@ti.data_oriented
class BreakageState:
    """Event state per particle **id** (ids are stable; slots move at every rebuild).

    ``in_event``, ``peak_force`` [N] (largest ΣF_n of the event),
    ``work_at_last_check`` [J] (to see whether loading goes on),
    ``will_break`` (eEk reached E; replaced at the end of loading),
    ``event_count`` (events evaluated), ``last_event_energy`` eEk and
    ``last_event_fracture_energy`` E before it [J/kg] of the last evaluated
    event, ``surface_mass_lost`` [kg] (Eq. 15,
    summed per particle so the total needs no float atomics),
    ``material_of_id``.  The broken list (slot, id, eEk, E, t10) is filled
    from ``replace_now`` through an integer atomic counter in a task of its
    own (:func:`collect_broken`); the host sorts it by id.
    """

    def __init__(self, id_capacity: int):
        self.id_capacity = int(id_capacity)
        real = real_type()
        g = self.group = FieldGroup()
        cap = self.id_capacity
        for name in ("in_event", "will_break", "event_count", "material_of_id"):
            g.scalar(self, name, ti.i32, cap)
        for name in (
            "peak_force",
            "work_at_last_check",
            "surface_mass_lost",
            "last_event_energy",
            "last_event_fracture_energy",
        ):
            g.scalar(self, name, real, cap)
        g.scalar(self, "n_broken", ti.i32, ())
        g.scalar(self, "broken_slot", ti.i32, cap)
        for name in ("broken_energy", "broken_fracture_energy", "broken_t10"):
            g.scalar(self, name, real, cap)
        g.scalar(self, "id_overflow", ti.i32, ())
        # set by advance_event, read by settle_actions (never copied: cleared at every hand-over)
        g.scalar(self, "replace_now", ti.i32, cap)  # 1: replace this id at this check
        g.scalar(self, "replace_energy", real, cap)  # its eEk then [J/kg]
        g.scalar(self, "action", ti.i32, ())  # 1: the host must call settle_actions
        g.finalize()

    names = (
        "in_event",
        "will_break",
        "event_count",
        "material_of_id",
        "peak_force",
        "work_at_last_check",
        "surface_mass_lost",
        "last_event_energy",
        "last_event_fracture_energy",
    )


# ---------------------------------------------------------------------------
# transcendental functions
# ---------------------------------------------------------------------------
def transcendentals_in_f32() -> bool:
    """True on backends whose shaders have no 64-bit log/exp/pow (Vulkan's GLSL.std.450).

    There ``log_``, ``exp_`` and ``pow_`` evaluate in f32 (relative error
    ~1e-7), which the kernel-vs-twin tests allow for on those backends.
    """
    arch = ti.lang.impl.current_cfg().arch
    return arch in (ti.vulkan, ti.metal, ti.opengl) or real_type() == ti.f32


@ti.func
def log_(x):
    result = 0.0
    if ti.static(transcendentals_in_f32()):
        result = ti.log(ti.cast(x, ti.f32))
    else:
        result = ti.log(x)
    return result


@ti.func
def exp_(x):
    result = 0.0
    if ti.static(transcendentals_in_f32()):
        result = ti.exp(ti.cast(x, ti.f32))
    else:
        result = ti.exp(x)
    return result


@ti.func
def pow_(x, y):
    result = 0.0
    if ti.static(transcendentals_in_f32()):
        result = ti.pow(ti.cast(x, ti.f32), ti.cast(y, ti.f32))
    else:
        result = ti.pow(x, y)
    return result


# ---------------------------------------------------------------------------
# random numbers
# ---------------------------------------------------------------------------
@ti.func
def hash_u32(x):
    """Chris Wellons' ``lowbias32`` integer hash (32-bit, wrapping arithmetic)."""
    h = ti.cast(x, ti.u32)
    h ^= h >> ti.u32(16)
    h *= ti.u32(0x7FEB352D)
    h ^= h >> ti.u32(15)
    h *= ti.u32(0x846CA68B)
    h ^= h >> ti.u32(16)
    return h


@ti.func
def counter_uniform(seed, particle_id, counter):
    """A uniform number in (0, 1) from (seed, particle id, counter): (k + ½) 2⁻⁵² with k the
    52 bits of two hashes (every operation exact in f64, so every backend gives the same bits)."""
    key = hash_u32(ti.cast(seed, ti.u32) ^ hash_u32(ti.cast(particle_id, ti.u32)))
    high = hash_u32(key ^ hash_u32(ti.u32(2) * ti.cast(counter, ti.u32)))
    low = hash_u32(key ^ hash_u32(ti.u32(2) * ti.cast(counter, ti.u32) + ti.u32(1)))
    hi = ti.cast(high >> ti.u32(6), ti.f64)
    lo = ti.cast(low >> ti.u32(6), ti.f64)
    return (hi * 67108864.0 + lo + 0.5) * (1.0 / 4503599627370496.0)


# ---------------------------------------------------------------------------
# laws (Tavares 2022)
# ---------------------------------------------------------------------------
@ti.func
def standard_normal_quantile(p):
    """z with Φ(z) = p, 0 < p < 1: Acklam's algorithm (relative error < 1.15e-9)."""
    a0, a1, a2 = -3.969683028665376e01, 2.209460984245205e02, -2.759285104469687e02
    a3, a4, a5 = 1.383577518672690e02, -3.066479806614716e01, 2.506628277459239e00
    b0, b1, b2 = -5.447609879822406e01, 1.615858368580409e02, -1.556989798598866e02
    b3, b4 = 6.680131188771972e01, -1.328068155288572e01
    c0, c1, c2 = -7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e00
    c3, c4, c5 = -2.549732539343734e00, 4.374664141464968e00, 2.938163982698783e00
    d0, d1, d2, d3 = 7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00, 3.754408661907416e00
    p_low = 0.02425
    z = 0.0
    if p < p_low:
        q = ti.sqrt(-2.0 * log_(p))
        z = (((((c0 * q + c1) * q + c2) * q + c3) * q + c4) * q + c5) / ((((d0 * q + d1) * q + d2) * q + d3) * q + 1.0)
    elif p <= 1.0 - p_low:
        q = p - 0.5
        r = q * q
        z = (
            (((((a0 * r + a1) * r + a2) * r + a3) * r + a4) * r + a5)
            * q
            / (((((b0 * r + b1) * r + b2) * r + b3) * r + b4) * r + 1.0)
        )
    else:
        q = ti.sqrt(-2.0 * log_(1.0 - p))
        z = -(((((c0 * q + c1) * q + c2) * q + c3) * q + c4) * q + c5) / ((((d0 * q + d1) * q + d2) * q + d3) * q + 1.0)
    return z


@ti.func
def fracture_energy_inverse_cdf(probability, E50, sigma, Emax_over_E50):
    """E [J/kg] where Eqs. 7-8 reach ``probability``: E* = E50 exp(σ z), E = E*/(1 + E*/Emax).

    ``Emax_over_E50`` ≤ 0 means no upper truncation (the plain lognormal).
    Twin: :func:`breakdem.model.fracture_energy_inverse_cdf`.
    """
    e_star = E50 * exp_(sigma * standard_normal_quantile(probability))
    energy = e_star
    if Emax_over_E50 > 0.0:
        energy = e_star / (1.0 + e_star / (Emax_over_E50 * E50))
    return energy


@ti.func
def median_fracture_energy(size, E_inf, d0, phi, energy_share):
    """E50(d) = E∞ e [1 + (d0/d)^φ] [J/kg], e = 1/(1 + kp/ks) of the test device (Tavares 2022, Eq. 10)."""
    return E_inf * energy_share * (1.0 + pow_(d0 / size, phi))


@ti.func
def damage(energy_ratio, gamma, tolerance):
    """Damage D of one event, root of Eq. 12 (Tavares 2022): twin of :func:`breakdem.model.damage`.

    r = eEk/E in [0, 1); D = 0 for r ≤ 0 or where the first iterate
    (p r/(p + 1))^p underflows, 1 for r ≥ 1.  Safeguarded Newton on
    h(D) = ln D − p ln(p r) + p ln(p + 1 − D), p = 2γ/5, from below.
    """
    p = 0.4 * gamma
    r = energy_ratio
    result = 0.0
    if r >= 1.0:
        result = 1.0
    elif r > 0.0:
        lo = pow_(p * r / (p + 1.0), p)
        if lo > 0.0:
            log_pr = log_(p * r)
            hi = 1.0
            d = lo
            for _ in range(DAMAGE_MAX_ITERATIONS):
                h = log_(d) - p * log_pr + p * log_(p + 1.0 - d)
                dh = 1.0 / d - p / (p + 1.0 - d)
                if h < 0.0:
                    lo = d
                if h > 0.0:
                    hi = d
                newton = d - h / dh
                d_next = 0.5 * (lo + hi)
                if newton >= lo and newton < hi:
                    d_next = newton
                step = ti.abs(d_next - d)
                d = d_next
                if step <= tolerance * d:
                    break
            result = d
    return result


@ti.func
def one_minus_exp(x):
    """1 − exp(−x) for x ≥ 0 without cancellation: Taylor series below x = 0.01.

    Series to x⁵ (relative error < x⁵/720 = 1.4e-13 at 0.01); above, the
    cancellation in 1 − exp(−x) costs at most ε/x = 1e-14.
    """
    result = 0.0
    if x < 0.01:
        result = x * (1.0 - x * (0.5 - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x / 120.0))))
    else:
        result = 1.0 - exp_(-x)
    return result


@ti.func
def t10_particle(absorbed_specific_energy, fracture_energy, A, b_prime, k):
    """t10 = A [1 − exp(−b' k eEk / E)] (fraction), Tavares 2022 Eq. 21 (per particle)."""
    return A * one_minus_exp(b_prime * k * absorbed_specific_energy / fracture_energy)


@ti.func
def eq21_k(breakage_parameters: ti.template(), m, absorbed_specific_energy, E50):
    """Eq. 21's k of material m at eEk [J/kg] for a particle of median fracture energy E50 [J/kg]:
    linear in ln(eEk/E50) between the nodes of ``k_table``, end values held outside.
    Twin: :func:`breakdem.model.t10.k_from_table`."""
    first, step = breakage_parameters.k_log_ratio_first[m], breakage_parameters.k_log_ratio_step[m]
    x = (log_(absorbed_specific_energy / E50) - first) / step
    x = ti.min(ti.max(x, 0.0), K_TABLE_NODES - 1.0)
    j = ti.min(ti.cast(ti.floor(x), ti.i32), K_TABLE_NODES - 2)
    f = x - j
    return (1.0 - f) * breakage_parameters.k_table[m, j] + f * breakage_parameters.k_table[m, j + 1]


@ti.func
def surface_mass_loss(size, absorbed_specific_energy, kappa):
    """ξ = κ d[mm] eEk / 100, capped at 1 (Tavares 2022, Eq. 15 as read in docs/model.md); d in m."""
    return ti.min(kappa * size * 1000.0 * absorbed_specific_energy / 100.0, 1.0)


# ---------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------
@ti.func
def total_normal_force(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    walls: ti.template(),
    wall_history: ti.template(),
    i,
):
    """Σ max(F_n, 0) over particle i's contacts of the last step [N] (pairs and walls)."""
    total = 0.0
    for s in range(grid.row_start[i], grid.row_start[i + 1]):
        if pair_list.delta_prev[s] > 0.0:
            total += ti.max(pair_list.normal_force_prev[s], 0.0)
    for w in range(walls.n_walls[None]):
        if wall_history.delta_prev[w, i] > 0.0:
            total += ti.max(wall_history.normal_force_prev[w, i], 0.0)
    return total


@ti.func
def particle_size(particles: ti.template(), breakage_parameters: ti.template(), i, m):
    """Mass-equivalent diameter [m]: 2 r to rounding (radius and mass change together, Eq. 15
    included); from the mass so that the size the model sees follows the mass exactly."""
    return pow_(6.0 * particles.mass[i] / (3.141592653589793 * breakage_parameters.density[m]), 1.0 / 3.0)


@ti.func
def particle_median_fracture_energy(particles: ti.template(), breakage_parameters: ti.template(), i, m):
    """E50 [J/kg] of particle i's size and material m (Eq. 10 with the test device's energy share)."""
    return median_fracture_energy(
        particle_size(particles, breakage_parameters, i, m),
        breakage_parameters.E_inf[m],
        breakage_parameters.d0[m],
        breakage_parameters.phi[m],
        breakage_parameters.test_energy_share[m],
    )


@ti.func
def assign_fracture_energy(
    particles: ti.template(), breakage_parameters: ti.template(), breakage_state: ti.template(), i, m
):
    """Record i's material by id; sample its fracture energy (Eqs. 7-10) if it has none yet."""
    pid = particles.id[i]
    breakage_state.material_of_id[pid] = m
    if particles.fracture_energy[i] <= 0.0:
        u = counter_uniform(breakage_parameters.seed[None], pid, 0)
        e50 = particle_median_fracture_energy(particles, breakage_parameters, i, m)
        particles.fracture_energy[i] = fracture_energy_inverse_cdf(
            u, e50, breakage_parameters.sigma[m], breakage_parameters.Emax_over_E50[m]
        )


@ti.func
def surface_loss_due(particles: ti.template(), breakage_state: ti.template(), i, pid, work, force):
    """1 if particle i's (id ``pid``) pending Eq. 15 loss is to be applied now: no open event, no loading work
    ``work`` [J], and no contact carrying load (ΣF_n ``force`` [N] = 0: a smaller radius inside a
    loaded contact would delete its stored elastic energy and leave the last, stale, contact
    force acting for half a step)."""
    due = 0
    if (
        particles.pending_surface_loss[i] > 0.0
        and breakage_state.in_event[pid] == NO_EVENT
        and work == 0.0
        and force == 0.0
    ):
        due = 1
    return due


@ti.func
def apply_surface_loss(particles: ti.template(), breakage_state: ti.template(), i, pid):
    """Eq. 15: m ← m (1 − ξ), r ← r (1 − ξ)^(1/3), I ← 0.4 m r²; the lost mass kept per id."""
    xi = particles.pending_surface_loss[i]
    mass = particles.mass[i]
    new_mass = mass * (1.0 - xi)
    radius = particles.radius[i] * pow_(1.0 - xi, 1.0 / 3.0)
    breakage_state.surface_mass_lost[pid] += mass - new_mass
    particles.mass[i] = new_mass
    particles.radius[i] = radius
    # I = 0.4 m r² with m × (1 − ξ) and r² × (1 − ξ)^(2/3)
    particles.inertia[i] = particles.inertia[i] * (1.0 - xi) * pow_(1.0 - xi, 2.0 / 3.0)
    particles.pending_surface_loss[i] = 0.0


@ti.func
def advance_event(
    particles: ti.template(), breakage_parameters: ti.template(), breakage_state: ti.template(), i, pid, m, work, force
):
    """One check of particle i's stressing event, loading work ``work`` [J] so far, ΣF_n ``force`` [N]
    (Σ max(F_n, 0) over its contacts of the last step, pairs and walls).

    Starts an event (W > 0), tracks the peak ΣF_n, marks ``will_break``
    (eEk ≥ E), and returns 1 when i is to be replaced now (``replace_now``
    and ``replace_energy`` set, the event closed: E itself at fracture, the
    whole loading work at the end of loading); at an event end below E:
    Eq. 12 damage, Eq. 11 E ← E (1 − D), accumulated ``damage``, Eq. 15
    pending surface loss, W reset.  Writes only id ``pid``'s state and
    i's fracture_energy, damage and normal_work_loading.
    """
    replace = 0
    if breakage_state.in_event[pid] == NO_EVENT and work > 0.0:
        breakage_state.in_event[pid] = IN_EVENT
        breakage_state.peak_force[pid] = 0.0
        breakage_state.work_at_last_check[pid] = 0.0
        breakage_state.will_break[pid] = 0
    if breakage_state.in_event[pid] == IN_EVENT:
        breakage_state.peak_force[pid] = ti.max(breakage_state.peak_force[pid], force)
        energy = work / particles.mass[i]  # eEk [J/kg] of the event so far
        E = particles.fracture_energy[i]
        loading = work > breakage_state.work_at_last_check[pid]
        breakage_state.work_at_last_check[pid] = work
        if energy >= E:
            breakage_state.will_break[pid] = 1
        ended = force <= breakage_parameters.end_fraction[None] * breakage_state.peak_force[pid]
        if breakage_state.will_break[pid] == 1 and (
            breakage_parameters.replace_at[None] == REPLACE_AT_FRACTURE or not loading or ended
        ):
            replace = 1
            breakage_state.replace_now[pid] = 1
            # at fracture eEk = E: the loading work grows within a step and passed E inside this one
            # (its value at the step's end overshoots E by up to a step's work, which depends on dt)
            breakage_state.replace_energy[pid] = ti.select(
                breakage_parameters.replace_at[None] == REPLACE_AT_FRACTURE, E, energy
            )
            breakage_state.in_event[pid] = NO_EVENT
        elif ended:
            if energy >= breakage_parameters.min_event_energy[None]:
                breakage_state.last_event_energy[pid] = energy
                breakage_state.last_event_fracture_energy[pid] = E
                D = damage(energy / E, breakage_parameters.gamma[m], breakage_parameters.damage_tolerance[None])
                # Eq. 11; kept > 0 (0 means "not assigned yet") should D round to 1
                particles.fracture_energy[i] = ti.max(E * (1.0 - D), E * 1e-30)
                particles.damage[i] = 1.0 - (1.0 - particles.damage[i]) * (1.0 - D)  # accumulated
                xi = surface_mass_loss(
                    particle_size(particles, breakage_parameters, i, m), energy, breakage_parameters.kappa[m]
                )
                q = particles.pending_surface_loss[i]
                particles.pending_surface_loss[i] = 1.0 - (1.0 - q) * (1.0 - xi)
                breakage_state.event_count[pid] += 1
            particles.normal_work_loading[i] = 0.0
            particles.normal_work_net[i] = 0.0
            breakage_state.in_event[pid] = NO_EVENT
    return replace


@ti.func
def check_in_step(
    particles: ti.template(), breakage_parameters: ti.template(), breakage_state: ti.template(), i, work, force
):
    """The check of particle i inside the fused step, after its contacts of this step were evaluated
    (``work``: its ``normal_work_loading`` [J] now, ``force``: its ΣF_n [N] of this step, the terms
    of :func:`total_normal_force`, the pair part summed in the order of :mod:`pair_blocks`: the
    check compares it with 0 and with the event's own peak, both from this sum).  Replacement and a due surface loss are left to
    the host (``breakage_state.action``); a particle without a fracture energy yet (not prepared) is skipped.

    The same decisions as :func:`surface_loss_due` then :func:`advance_event`, ordered so that a
    particle doing no loading work reads only per-slot fields, in slot order (this runs for every
    particle in every step; the per-id tables, in id order, would be read far apart).  An open
    event always has W > 0: W grows during it and is reset only where the event closes (see
    :meth:`breakdem.engine.simulation.Simulation.reset_normal_work_loading`).  So with W = 0 no event is
    open or starts, and only a pending Eq. 15 loss can be due (ΣF_n = 0).
    """
    m = particles.material[i]
    if breakage_parameters.breakable[m] == 1:
        if work > 0.0:  # an event open or starting; a surface loss is never due with W > 0
            pid = particles.id[i]
            if pid < breakage_state.id_capacity and particles.alive[i] == 1 and particles.fracture_energy[i] > 0.0:
                if advance_event(particles, breakage_parameters, breakage_state, i, pid, m, work, force) == 1:
                    breakage_state.action[None] = 1
        elif force == 0.0 and particles.pending_surface_loss[i] > 0.0:
            pid = particles.id[i]
            if pid < breakage_state.id_capacity and particles.alive[i] == 1 and particles.fracture_energy[i] > 0.0:
                if surface_loss_due(particles, breakage_state, i, pid, work, force) == 1:
                    breakage_state.action[None] = 1


@ti.func
def collect_broken(particles: ti.template(), breakage_parameters: ti.template(), breakage_state: ti.template()):
    """The broken list (slot, eEk, E, t10) from ``replace_now`` (atomic counter: its own task); t10 by
    Eq. 21 with the k of eEk/E50 at the particle's size (Eq. 10, :func:`eq21_k`)."""
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            pid = particles.id[i]
            if pid < breakage_state.id_capacity and particles.alive[i] == 1:
                if breakage_state.replace_now[pid] == 1:
                    m = particles.material[i]
                    energy = breakage_state.replace_energy[pid]
                    E = particles.fracture_energy[i]
                    e50 = particle_median_fracture_energy(particles, breakage_parameters, i, m)
                    k = eq21_k(breakage_parameters, m, energy, e50)
                    row = ti.atomic_add(breakage_state.n_broken[None], 1)
                    breakage_state.broken_slot[row] = i
                    breakage_state.broken_energy[row] = energy
                    breakage_state.broken_fracture_energy[row] = E
                    breakage_state.broken_t10[row] = t10_particle(
                        energy, E, breakage_parameters.A[m], breakage_parameters.b_prime[m], k
                    )
                    breakage_state.replace_now[pid] = 0


@ti.func
def ids_fit(particles: ti.template(), breakage_state: ti.template()):
    breakage_state.id_overflow[None] = 0
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            if particles.id[i] >= breakage_state.id_capacity:
                breakage_state.id_overflow[None] = 1


@ti.kernel
def prepare_breakage(
    particles: ti.template(), breakage_parameters: ti.template(), breakage_state: ti.template()
) -> ti.i32:
    """Fracture energies of particles without one and the material of every id (before stepping).

    Returns 0, or −1 (and nothing changed) if an id is beyond ``breakage_state``'s capacity.
    """
    ids_fit(particles, breakage_state)
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            m = particles.material[i]
            if (
                breakage_state.id_overflow[None] == 0
                and particles.alive[i] == 1
                and breakage_parameters.breakable[m] == 1
            ):
                assign_fracture_energy(particles, breakage_parameters, breakage_state, i, m)
    return -breakage_state.id_overflow[None]


@ti.kernel
def settle_actions(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    walls: ti.template(),
    wall_history: ti.template(),
    breakage_parameters: ti.template(),
    breakage_state: ti.template(),
) -> ti.i32:
    """What the step's check left to the host: the due surface losses (Eq. 15), then the broken
    list.  Returns the number of broken particles listed; clears ``breakage_state.action``."""
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            m = particles.material[i]
            if breakage_parameters.breakable[m] == 1 and particles.alive[i] == 1:
                pid = particles.id[i]
                if pid < breakage_state.id_capacity:
                    work = particles.normal_work_loading[i]
                    if (
                        surface_loss_due(
                            particles,
                            breakage_state,
                            i,
                            pid,
                            work,
                            total_normal_force(particles, grid, pair_list, walls, wall_history, i),
                        )
                        == 1
                    ):
                        apply_surface_loss(particles, breakage_state, i, pid)
    collect_broken(particles, breakage_parameters, breakage_state)
    breakage_state.action[None] = 0
    return breakage_state.n_broken[None]


@ti.kernel
def evaluate_breakage(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    walls: ti.template(),
    wall_history: ti.template(),
    breakage_parameters: ti.template(),
    breakage_state: ti.template(),
) -> ti.i32:
    """One whole check outside the step: fracture energies of new particles, stressing events,
    damage, surface loss; the broken list.

    Inputs: particles ``particles``, list ``grid``/``pair_list``, walls ``walls``/``wall_history``, parameters
    ``breakage_parameters``.  Writes: ``particles.fracture_energy`` (sampled where 0: Eqs. 7-10 with
    the particle's diameter), ``particles.damage``, ``particles.mass``/``radius``/``inertia``
    (Eq. 15), ``particles.normal_work_loading`` (reset at each event end), the
    per-id event state and the broken list of ``breakage_state``.  Returns the number of
    broken particles listed, or −1 (and nothing changed) if an id is beyond
    ``breakage_state``'s capacity: the host grows it and calls again.
    """
    ids_fit(particles, breakage_state)
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            m = particles.material[i]
            if (
                breakage_state.id_overflow[None] == 0
                and particles.alive[i] == 1
                and breakage_parameters.breakable[m] == 1
            ):
                pid = particles.id[i]
                assign_fracture_energy(particles, breakage_parameters, breakage_state, i, m)
                work = particles.normal_work_loading[i]
                # i changes only its own mass and radius here, and nothing else in this loop reads them
                force = total_normal_force(particles, grid, pair_list, walls, wall_history, i)
                if surface_loss_due(particles, breakage_state, i, pid, work, force) == 1:
                    apply_surface_loss(particles, breakage_state, i, pid)
                advance_event(particles, breakage_parameters, breakage_state, i, pid, m, work, force)
    collect_broken(particles, breakage_parameters, breakage_state)
    result = breakage_state.n_broken[None]
    if breakage_state.id_overflow[None] == 1:
        result = -1
    return result
