"""The restitution a damped Hertz contact gives, and the damping that gives a chosen restitution.

One normal impact with the law of ``breakdem.contact.laws``,

    m* δ'' = −4/3 Y* √R* δ^(3/2) − γ_n δ',   γ_n = −2 √(5/6) β √(S_n m*),  S_n = 2 Y* √(R* δ),

becomes, with K = 4/3 Y* √R*, the length δ0 = (m* v0² / K)^(2/5) and the
time δ0 / v0 (x = δ/δ0, τ = t v0/δ0, ' = d/dτ),

    x'' = −x^(3/2) − √5 |β| x^(1/4) x',   x(0) = 0, x'(0) = 1,

because γ_n ∝ δ^(1/4) and √5 = 2 √(5/6) √(3/2).  Neither v0 nor Y*, R*,
m* is left: the restitution e = −x'(end) depends on β alone, for every
impact velocity and material (Tsuji, Tanaka & Ishida 1992 noted the
velocity independence; ``tests/contact/test_contact_laws.py`` checks it on the
dimensional equation at several velocities).

Two variants of the end of the contact (``clipped``):

- ``clipped=False`` (LIGGGHTS default, SPEC §2): the force may turn
  attractive as the spheres part; the contact ends at δ = 0.  For this
  law the LIGGGHTS relation β = ln e / √(ln² e + π²) is *exact*: the
  numerical rebound equals e to the solver's tolerance (better than 1e-8)
  over e ∈ [0.2, 1], in agreement with the closed-form solution of
  Antypov & Elliott (2011, EPL 94, 50004) for the δ^(1/4) damped Hertz
  spring.
- ``clipped=True``: the force is max(0, ·); once it reaches zero while
  unloading the bodies fly apart with the velocity they have then.  The
  rebound is higher than the LIGGGHTS β intends: e = 0.2 → 0.325 (+62 %),
  0.5 → 0.550 (+10 %), 0.8 → 0.808, 0.98 → 0.98008.  Thornton, Cummins &
  Cleary (2013, Powder Technol. 233, 30–46) discuss this and fit a
  correction; here the relation is inverted numerically
  (``damping_beta_for_restitution(e, clipped=True)``), which agrees with
  their fit within 0.1 % for e ≤ 0.9.

Both are statements about the continuous equation.  Velocity Verlet with
N = t_c/dt steps per contact adds an error of the rebound below 0.86/N
relative (measured with ``breakdem.contact.theory.simulate_sphere_plane_impact``
for N = 20…260, largest at low e, where the unclipped force is attractive
near separation): about 4 % at N = 20 (dt ≈ 0.2 T_R), under 1 % at N = 100.

The equation is integrated with scipy's ``solve_ivp`` (DOP853, rtol 1e-11)
to the separation event; the inversion root-finds on it (``scipy.optimize.brentq``,
:func:`invert_by_solving`).  That takes about 0.3 s per value (and scipy.integrate
0.6 s to import), so ``damping_beta_for_restitution`` reads e ≥ 0.01 from a table of the
inversion instead (``breakdem/data/hertz_damping_for_restitution.csv``, written by
``scripts/tabulate_damping.py`` from :func:`tabulate`): the ratio β / β_LIGGGHTS(e), smooth
in ln e, interpolated by a cubic spline, agrees with the solver to its own accuracy (1e-9
relative; tests/contact/test_contact_laws.py checks it between the nodes).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from breakdem import data

# scipy.integrate and scipy.optimize are imported where a value is solved for, not here

# √5 |β| is the dimensionless damping coefficient (see module docstring).
_SQRT5 = math.sqrt(5.0)
# Integration tolerances: the restitution comes out to ~1e-9.
_RTOL = 1e-11
_ATOL = 1e-13
# Longest dimensionless contact followed; an undamped contact lasts 3.218,
# a heavily damped one that still separates (β ≥ −0.9) under 12.
_TAU_MAX = 200.0


class DimensionlessImpact(NamedTuple):
    """Result of one dimensionless normal impact (lengths in δ0, times in δ0/v0)."""

    restitution: float      # e = −x'(end) = rebound / approach normal speed
    contact_time: float     # τ at separation (clipped: when the force reaches 0)
    max_overlap: float      # max x
    repulsive_impulse: float   # ∫ max(f, 0) dτ, in units of m* v0 (f: the contact force)
    attractive_impulse: float  # ∫ max(−f, 0) dτ ≥ 0; 0 when clipped. Net impulse = 1 + e


def _check_beta(beta):
    beta = float(beta)
    if not (beta <= 0.0 and math.isfinite(beta)):
        raise ValueError(f"damping ratio beta must be finite and <= 0, got {beta}")
    return beta


@functools.lru_cache(maxsize=4096)
def solve_dimensionless_impact(beta: float, clipped: bool) -> DimensionlessImpact:
    """Integrate x'' = −x^(3/2) − √5|β| x^(1/4) x' from x = 0, x' = 1 to separation.

    ``clipped`` True: the force x^(3/2) + √5|β| x^(1/4) x' is max(0, ·)
    and the contact ends where it reaches zero while unloading (after that
    no force acts, so x' stays constant).  ``clipped`` False: the contact
    ends at x = 0.  With ``clipped`` False and β ≤ −1 the motion is
    overdamped: the overlap creeps back to 0 without separating in finite
    time, and the restitution is reported as 0.
    """
    beta = _check_beta(beta)
    damping = _SQRT5 * abs(beta)
    if not clipped and beta <= -1.0:
        return DimensionlessImpact(0.0, math.inf, math.nan, math.nan, math.nan)

    def contact_force(overlap, rate):
        x = max(overlap, 0.0)  # the solver may step a hair past x = 0
        return x ** 1.5 + damping * x ** 0.25 * rate

    def rhs(_tau, y):
        # y = (x, x', repulsive impulse, attractive impulse)
        force = contact_force(y[0], y[1])
        if clipped:
            force = max(force, 0.0)
        return [y[1], -force, max(force, 0.0), max(-force, 0.0)]

    def separation(_tau, y):
        return y[0]

    separation.terminal = True
    separation.direction = -1

    def force_released(_tau, y):
        return contact_force(y[0], y[1])

    force_released.terminal = True
    force_released.direction = -1

    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    events = [separation, force_released] if clipped else [separation]
    solution = solve_ivp(rhs, (0.0, _TAU_MAX), [0.0, 1.0, 0.0, 0.0], method="DOP853",
                         rtol=_RTOL, atol=_ATOL, events=events, dense_output=True)
    if solution.status != 1:
        raise RuntimeError(f"the contact did not end within tau = {_TAU_MAX} "
                           f"(beta = {beta}, clipped = {clipped})")
    tau_end = float(solution.t[-1])
    rebound = -float(solution.y[1, -1])
    # the maximum overlap is where x' = 0; read it off the dense solution
    tau_max = brentq(lambda t: solution.sol(t)[1], 0.0, tau_end, xtol=1e-14)
    return DimensionlessImpact(rebound, tau_end, float(solution.sol(tau_max)[0]),
                               float(solution.y[2, -1]), float(solution.y[3, -1]))


def restitution_for_damping(beta, clipped: bool) -> float:
    """Rebound restitution e of the Hertz law with damping ratio β (≤ 0).

    Independent of impact velocity, Y*, R* and m* (module docstring).
    """
    return solve_dimensionless_impact(float(beta), bool(clipped)).restitution


def _liggghts_beta(e):
    log_e = math.log(e)
    return log_e / math.sqrt(log_e * log_e + math.pi ** 2)


@functools.lru_cache(maxsize=1024)
def invert_by_solving(e: float, clipped: bool) -> float:
    """The damping ratio β with ``restitution_for_damping(β, clipped) == e``, root-found on the
    solved impact (what the table of :func:`tabulate` holds)."""
    from scipy.optimize import brentq

    if e == 1.0:
        return 0.0
    # bracket: β = 0 gives e = 1; walk down from the LIGGGHTS value until
    # the rebound is below the target (the rebound falls monotonically with |β|)
    upper = 0.0
    lower = _liggghts_beta(e)
    while restitution_for_damping(lower, clipped) > e:
        upper = lower
        # (unclipped: at most halfway to β = −1, where the contact no longer ends)
        lower = 2.0 * lower if clipped else max(0.5 * (lower - 1.0), 2.0 * lower)
        if lower < -1e3:
            raise ValueError(f"no damping ratio found for restitution {e}")
    if restitution_for_damping(lower, clipped) == e:
        return lower
    return brentq(lambda b: restitution_for_damping(b, clipped) - e,
                  lower, upper, xtol=1e-13, rtol=1e-12)


# -- the inversion as a table -------------------------------------------------------------
TABLE_FILE = "hertz_damping_for_restitution.csv"
TABLE_COLUMNS = ("log_restitution", "restitution", "beta_unclipped", "beta_clipped")
TABLE_MIN_RESTITUTION = 0.01     # below it the inversion is solved for
TABLE_NODES = 201


def table_nodes(count: int = TABLE_NODES) -> np.ndarray:
    """ln e at the table's nodes: ``count`` evenly spaced from ln TABLE_MIN_RESTITUTION to 0
    (the ratio β / β_LIGGGHTS curves most at low e, where these nodes lie closest in β)."""
    return np.linspace(math.log(TABLE_MIN_RESTITUTION), 0.0, count)


def tabulate(nodes) -> list[dict[str, float]]:
    """Rows of the table (TABLE_COLUMNS) at ln e = ``nodes``, by :func:`invert_by_solving`."""
    rows = []
    for log_e in np.asarray(nodes, dtype=float):
        e = math.exp(float(log_e))
        rows.append({"log_restitution": float(log_e), "restitution": e,
                     "beta_unclipped": invert_by_solving(e, False), "beta_clipped": invert_by_solving(e, True)})
    return rows


@functools.lru_cache(maxsize=None)
def _table_splines():
    """Cubic splines of β / β_LIGGGHTS over ln e (1 at e = 1), per law: {clipped: spline}."""
    import csv
    import io

    from scipy.interpolate import CubicSpline

    rows = list(csv.DictReader(io.StringIO(data.read_text(TABLE_FILE))))
    log_e = np.array([float(r["log_restitution"]) for r in rows])
    liggghts = np.array([_liggghts_beta(math.exp(x)) for x in log_e])
    splines = {}
    for clipped, column in ((False, "beta_unclipped"), (True, "beta_clipped")):
        beta = np.array([float(r[column]) for r in rows])
        ratio = np.ones_like(log_e)
        damped = liggghts < 0.0
        ratio[damped] = beta[damped] / liggghts[damped]
        splines[clipped] = CubicSpline(log_e, ratio)
    return splines


def _invert(e: float, clipped: bool) -> float:
    if e == 1.0:
        return 0.0
    if e < TABLE_MIN_RESTITUTION:
        return invert_by_solving(e, clipped)
    return float(_liggghts_beta(e) * _table_splines()[clipped](math.log(e)))


def damping_beta_for_restitution(e, clipped: bool):
    """The damping ratio β (≤ 0) with which the Hertz law rebounds with restitution exactly ``e``.

    ``e`` ∈ (0, 1] (scalar or array).  ``clipped`` False is the LIGGGHTS
    law (attraction allowed at the end of the contact); there the result
    equals ``damping_beta_from_restitution(e)`` to ~1e-9.  ``clipped``
    True is the law with the normal force clipped at zero; β is then more
    negative (e = 0.2: −0.731 instead of −0.456; e = 0.5: −0.255 instead
    of −0.215), within 0.1 % of the fit of Thornton et al. (2013) for
    e ≤ 0.9.  The inversion of ``restitution_for_damping``, from its table for
    e ≥ TABLE_MIN_RESTITUTION (module docstring), else solved (:func:`invert_by_solving`).
    """
    e_array = np.asarray(e, dtype=float)
    if np.any(~((e_array > 0.0) & (e_array <= 1.0))):
        raise ValueError(f"restitution must lie in (0, 1], got {e}")
    beta = np.vectorize(lambda value: _invert(float(value), bool(clipped)), otypes=[float])(e_array)
    return beta if beta.ndim else float(beta)
