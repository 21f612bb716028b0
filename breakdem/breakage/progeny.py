"""Fragment sizes of one broken parent: whole spheres that reproduce B(x), plus fines.

A parent of diameter d [m] and mass m [kg] breaks into progeny whose
cumulative mass distribution is B(x), the mass fraction finer than x = D/d
(Tavares 2022, Eqs. 16-18; :func:`breakdem.model.progeny.progeny_cdf` at the
t10 of Eq. 21).  A DEM can only hold whole spheres no smaller than the
scene's minimum resolved diameter d_min, and a bounded number of them.  This
module turns B into such a family and puts everything else into unresolved
fines, so that

    Σ resolved masses + fines mass = m      (fines are the exact remainder).

Discretisation (what :func:`fragment_sizes` does)
--------------------------------------------------
1. Size bins on a geometric series of relative sizes with ``bins_per_decade``
   bins per decade, anchored at the parent: edges x_j = 10^(-j/N), j = 0, 1, …
   down to x_min = d_min/d (the last bin is cut at x_min).  With N integer
   the t10 sieve x = 1/10 is an edge (j = N), so the family's t10 is measured
   exactly on its own series.  Bin k holds sizes in (x_k, x_{k-1}] (a
   particle of size s passes a sieve of aperture a when s ≤ a, as in
   :class:`breakdem.model.sieves.SizeClasses`).
2. Bin k receives the mass the distribution puts there, m·[B(x_{k-1}) − B(x_k)]
   (B(x_0) := 1: nothing is coarser than the parent), plus the carry from
   the coarser bins.  It is filled with as many whole spheres as fit into that
   mass; the remainder (less than one sphere) is carried to the next finer
   bin.  Sphere size: the geometric mean of the bin edges, or, with a seeded
   ``rng``, a log-uniform size in the bin drawn for each sphere (filling stops
   at the first drawn sphere that does not fit).
3. The carry left below x_min, and the distribution below x_min, are fines.

Why this reproduces B as closely as whole spheres allow: at every edge x_k
the family's cumulative distribution F is exactly

    F(x_k) = B(x_k) + c_k / m,   0 ≤ c_k < m_max,k,

with c_k the mass carried out of bin k and m_max,k the mass of the largest
sphere bin k can hold (same density as the parent): m·(x_rep,k)³ with
x_rep,k = √(x_{k-1} x_k), or m·(x_{k-1})³ with jitter.  (Proof: the spheres of
bins 1…k take their mass from what B puts above x_k plus nothing else, and
after bin k less than one sphere of it is left over.)  Every sphere's mass
comes from mass the distribution put in its own bin or coarser, so the error
is one-sided (the family is slightly finer than B) and no larger than one
sphere of the bin just above the sieve.  This is the bound
:func:`distribution_measure` reports and the tests check.  No fragment exceeds
the parent (x ≤ 1) or is smaller than d_min.

Batch mean (``rounding``).  The bound above is one-sided: averaged over a
batch of parents the floor families are finer than B, most near the top
size, where a bin's sphere outweighs the mass B puts there (Table 4's
granulite at t10 ≈ 3 %: 0.61 of the product passes 0.84 d instead of 0.42,
``benchmarks/analysis_batch_eq23.md``), so a DEM batch would not reproduce
Eq. 23.  ``rounding = "unbiased"`` (:func:`unbiased_fragment_sizes`, with a
seeded ``rng`` per parent) draws the counts by stochastic rounding and the
sizes from each bin's own law, so that the *expected* mass passing every
aperture is m·B; each parent keeps its exact mass, but not the one-sphere
bound.  ``breakdem.breakage.coupling`` uses it by default.

Cap on the number of progeny: bins are filled coarse to fine; if the cap
would be exceeded in bin k, bin k and all finer bins become fines
(``cap_reached``; the effective cut moves up to the edge x_{k-1}).  The
finest resolved sizes go first, never the coarse ones, so the coarse end of
the distribution (what matters for the DEM) keeps the bound above.  Because
the filling runs coarse to fine, a capped family is exactly the uncapped one
truncated at an edge.

Fines: ``fines_mass`` (the authoritative total, the exact remainder) is the
carry out of the last resolved bin, c_cut, which is mass that belongs to
coarser sizes but could not make a whole sphere (``fines_lump_masses``, put
at the cut size ``fines_lump_diameters``), plus ``fines_below_cut``, the
m·B(x_cut) below the cut, distributed as B there (with the cap, the bins
turned into fines all lie below the new cut, so this holds in both cases).
:mod:`breakdem.breakage.fines` adds both to a sieve series.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from breakdem.model.progeny import progeny_cdf

CumulativePassing = Callable[[np.ndarray], np.ndarray]

# bins of the progeny size series per decade of size: the unbiased sizes' residual bias where B puts
# most of the mass into the top bins (t10 ≲ 3 %) falls with finer bins: at t10 = 1.8 % the mass
# below 0.06 d is +42 % of B's with 20, +5 % with 80, for about 3 and 6 ms per family
# (benchmarks/analysis_family_bias.py, benchmarks/analysis_batch_eq23.md)
DEFAULT_BINS_PER_DECADE = 80
T10_SIEVE = 0.1     # relative size of the t10 sieve (d/10)
ROUNDINGS = ("floor", "unbiased")
SUBBINS = 8         # sub-intervals per bin of the unbiased scheme's size law


@dataclass(frozen=True)
class FragmentSizes:
    """Resolved fragments and fines of one broken parent (SI units).

    ``diameters`` [m] descending, ``masses`` [kg] (parent density: m·(D/d)³),
    ``bin_index`` (the size bin of each fragment, 1 = coarsest),
    ``edges`` [m]: the family's sieve series d = x_0 > x_1 > … (bin edges down
    to the cut ``cut_diameter``, the smallest edge still resolved),
    ``carry`` [kg]: mass carried out of each bin (c_k above; ``carry[0]`` = 0
    at the parent size), ``fines_mass`` [kg] = parent mass − Σ masses,
    ``fines_lump_diameters``/``fines_lump_masses``: fines at a definite size,
    ``fines_below_cut`` [kg] the rest, distributed as B below ``cut_diameter``
    (the smallest edge resolved; for unbiased sizes the series' smallest edge,
    d_min, also where the cap cut the family short: its lumps hold the bins
    between).
    """

    parent_diameter: float
    parent_mass: float
    diameters: np.ndarray
    masses: np.ndarray
    bin_index: np.ndarray
    edges: np.ndarray
    carry: np.ndarray
    fines_mass: float
    fines_lump_diameters: np.ndarray
    fines_lump_masses: np.ndarray
    fines_below_cut: float
    cut_diameter: float
    cap_reached: bool
    max_sphere_mass: np.ndarray   # per bin: mass of the largest sphere the bin can hold [kg]

    @property
    def count(self) -> int:
        return int(self.diameters.size)

    @property
    def resolved_mass(self) -> float:
        return math.fsum(self.masses)


def _check_positive(value, name: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (number > 0.0 and math.isfinite(number)):
        raise ValueError(f"{name} must be > 0 and finite, got {value!r}")
    return number


def _check_cap(max_fragments) -> int:
    if isinstance(max_fragments, bool) or not isinstance(max_fragments, (int, np.integer)) \
            or max_fragments < 0:
        raise ValueError(f"max_fragments must be an integer ≥ 0, got {max_fragments!r}")
    return int(max_fragments)


def relative_edges(min_relative_size: float, bins_per_decade: int = DEFAULT_BINS_PER_DECADE):
    """Bin edges 1 = x_0 > x_1 > … > x_K = x_min, x_j = 10^(-j/N) (relative sizes)."""
    if isinstance(bins_per_decade, bool) or not isinstance(bins_per_decade, (int, np.integer)) \
            or bins_per_decade < 1:
        raise ValueError(f"bins_per_decade must be an integer ≥ 1, got {bins_per_decade!r}")
    x_min = _check_positive(min_relative_size, "min_relative_size")
    if x_min >= 1.0:
        return np.array([1.0])
    # number of whole-decade steps strictly above x_min (1e-9 guards x_min on an edge)
    count = math.floor(-math.log10(x_min) * bins_per_decade + 1e-9)
    edges = 10.0 ** (-np.arange(count + 1) / bins_per_decade)
    if edges[-1] > x_min * (1.0 + 1e-9):
        edges = np.append(edges, x_min)
    else:
        edges[-1] = x_min     # x_min lies on the series: use it exactly
    return edges


def _evaluate_distribution(cumulative_passing: CumulativePassing, x: np.ndarray) -> np.ndarray:
    try:
        values = np.asarray(cumulative_passing(x), dtype=float)
    except Exception as error:    # a callable from the user: say which argument failed
        raise ValueError(f"cumulative_passing(x) failed on relative sizes {x[:3]}…: {error}") from error
    if values.shape != x.shape:
        raise ValueError(f"cumulative_passing(x) must return one value per x (shape {x.shape}), "
                         f"got shape {values.shape}")
    if not np.all(np.isfinite(values)) or np.any(values < 0.0) or np.any(values > 1.0 + 1e-12):
        raise ValueError("cumulative_passing(x) must return fractions in [0, 1] (not %), got "
                         f"{values[(values < 0) | (values > 1) | ~np.isfinite(values)][:3]}")
    if np.any(np.diff(values[..., ::-1], axis=-1) < -1e-12):   # x descending: values must not increase
        raise ValueError("cumulative_passing(x) must not decrease with x (it is a cumulative "
                         "distribution)")
    return np.minimum(values, 1.0)


def fragment_sizes(parent_diameter, parent_mass, cumulative_passing: CumulativePassing,
                   min_diameter, max_fragments, *, bins_per_decade: int = DEFAULT_BINS_PER_DECADE,
                   rng: np.random.Generator | None = None, rounding: str = "floor",
                   largest: float = 1.0) -> FragmentSizes:
    """Resolved fragment diameters and fines of one parent (discretisation: module docstring).

    ``parent_diameter`` d [m], ``parent_mass`` m [kg], ``cumulative_passing``
    B(x): fraction of the progeny mass finer than x = D/d (vectorised over a
    numpy array; e.g. ``lambda x: progeny_cdf(x, t10)`` or
    :func:`material_distribution`), ``min_diameter`` d_min [m] (no fragment
    is smaller), ``max_fragments`` the cap (finest bins become fines first),
    ``bins_per_decade`` N of the size series, ``rng`` a seeded
    ``numpy.random.Generator`` for sizes jittered inside the bins (None:
    bin geometric means, fully deterministic).  Same input and seed → same
    result.  ``rounding``: "floor" (above: one-sided, F ≥ B at every edge) or
    "unbiased" (needs ``rng``; :func:`unbiased_fragment_sizes`: E[F] = B;
    ``largest`` relative size, for it only).
    """
    if rounding not in ROUNDINGS:
        raise ValueError(f"rounding must be one of {ROUNDINGS}, got {rounding!r}")
    if rounding == "unbiased":
        if rng is None:
            raise ValueError('rounding = "unbiased" draws random numbers: give a seeded rng')
        return unbiased_fragment_sizes(parent_diameter, parent_mass, cumulative_passing, min_diameter,
                                       max_fragments, rng, bins_per_decade=bins_per_decade,
                                       largest=largest)
    d = _check_positive(parent_diameter, "parent_diameter")
    m = _check_positive(parent_mass, "parent_mass")
    d_min = _check_positive(min_diameter, "min_diameter")
    cap = _check_cap(max_fragments)
    edges = relative_edges(d_min / d, bins_per_decade)
    passing = _evaluate_distribution(cumulative_passing, edges)
    passing[0] = 1.0                               # nothing is coarser than the parent
    # m [B(x_{k-1}) − B(x_k)], bins k = 1..K; ≥ 0 also where B's round-off dips by ~1e-12
    bin_mass = m * np.maximum(-np.diff(passing), 0.0)
    bins = edges.size - 1

    sizes: list[np.ndarray] = []
    bin_of: list[np.ndarray] = []
    carry = np.zeros(edges.size)
    max_sphere = np.zeros(edges.size)
    available = 0.0
    count = 0
    cut = bins                                     # index of the last resolved edge
    cap_reached = False
    for k in range(1, bins + 1):
        upper, lower = edges[k - 1], edges[k]
        available = available + bin_mass[k - 1]
        if rng is None:
            representative = math.sqrt(upper * lower)
            sphere = m * representative ** 3
            max_sphere[k] = sphere
            number = math.floor(available / sphere)
            # the rounded quotient can be one off either way: keep 0 ≤ carry < sphere exactly
            while number > 0 and number * sphere > available:
                number -= 1
            while (number + 1) * sphere <= available:
                number += 1
            if count + number > cap:
                cap_reached, cut = True, k - 1
                break
            drawn = np.full(number, representative)
            used = number * sphere
        else:
            max_sphere[k] = m * upper ** 3
            drawn, used = _fill_with_jitter(rng, upper, lower, available, m, cap - count + 1)
            if count + drawn.size > cap:
                cap_reached, cut = True, k - 1
                break
        count += drawn.size
        sizes.append(drawn)
        bin_of.append(np.full(drawn.size, k))
        available = max(available - used, 0.0)
        carry[k] = available

    relative, bin_index, masses, fines = _spheres_largest_first(sizes, bin_of, m)

    # Fines: the carry out of the last resolved bin sits at the cut size; the rest is
    # m·B(x_cut), distributed as B below the cut (with the cap, the bins it turned into
    # fines all lie below the cut, so this holds in both cases).
    lump = min(carry[cut], fines)
    lump_sizes_arr = np.array([edges[cut] * d]) if lump > 0.0 else np.zeros(0)
    lump_masses_arr = np.array([lump]) if lump > 0.0 else np.zeros(0)
    below_cut = max(fines - lump, 0.0)
    carry = carry[:cut + 1]
    return FragmentSizes(
        parent_diameter=d, parent_mass=m, diameters=relative * d, masses=masses,
        bin_index=bin_index, edges=edges[:cut + 1] * d, carry=carry,
        fines_mass=fines, fines_lump_diameters=lump_sizes_arr, fines_lump_masses=lump_masses_arr,
        fines_below_cut=below_cut, cut_diameter=float(edges[cut] * d), cap_reached=cap_reached,
        max_sphere_mass=max_sphere[:cut + 1])


def _fill_with_jitter(rng, upper, lower, available, parent_mass, limit):
    """Spheres of log-uniform size in (lower, upper] until the next one does not fit.

    Returns (relative sizes, their mass).  Draws in batches; at most ``limit``
    spheres are drawn (one more than the cap allows is enough to see it hit).
    """
    sizes: list[np.ndarray] = []
    used = 0.0
    smallest = parent_mass * lower ** 3
    total = 0
    while total < limit:
        batch = int(min(limit - total, max(1, math.ceil((available - used) / smallest)) + 1))
        # u in [0, 1) → size in (lower, upper]
        drawn = upper * (lower / upper) ** rng.random(batch)
        cumulative = used + np.cumsum(parent_mass * drawn ** 3)
        fits = int(np.searchsorted(cumulative, available, side="right"))
        if fits:
            sizes.append(drawn[:fits])
            used = float(cumulative[fits - 1])
            total += fits
        if fits < batch:
            break
    drawn_all = np.concatenate(sizes) if sizes else np.zeros(0)
    return drawn_all, used


def _removed_layer(masses, smallest_sphere, amount, left):
    """The part L (total ``amount``) of the finer target that an extra sphere displaces, per row.

    ``masses`` (rows, sizes) the finer target of each row, coarse to fine, ``smallest_sphere``
    the smallest sphere each size can hold, ``amount`` and ``left`` per row.  First, in
    proportion, what no sphere could take once ``left`` [kg] is all that remains (entries whose
    smallest sphere outweighs it), then the coarsest of the rest: the finer target left after
    the extra sphere is its finest part (small fragments follow a big one), and the target added
    without it (f L/(1 − f)) is spread over the sizes only that case can fill.
    """
    unaffordable = np.where(smallest_sphere > np.maximum(left, 0.0)[:, None], masses, 0.0)
    total = unaffordable.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(total > 0.0, amount / total, 1.0)
    proportional = unaffordable * scale[:, None]
    rest = masses - unaffordable
    before = np.cumsum(rest, axis=1) - rest            # what the coarser entries of the row hold
    coarsest = np.clip((amount - total)[:, None] - before, 0.0, rest)
    return np.where((total >= amount)[:, None], proportional, unaffordable + coarsest)


def unbiased_fragment_sizes(parent_diameter, parent_mass, cumulative_passing: CumulativePassing,
                            min_diameter, max_fragments, rng: np.random.Generator, *,
                            bins_per_decade: int = DEFAULT_BINS_PER_DECADE,
                            largest: float = 1.0) -> FragmentSizes:
    """Fragment sizes of one parent whose *expected* mass passing every aperture is m·B.

    :func:`unbiased_family_sizes` for one parent (``cumulative_passing`` B(x) of it,
    ``rng`` its generator); arguments and scheme there.
    """
    return unbiased_family_sizes([parent_diameter], [parent_mass],
                                 lambda x: np.asarray(cumulative_passing(x[0]), dtype=float)[None],
                                 min_diameter, [max_fragments], [rng], bins_per_decade=bins_per_decade,
                                 largest=[largest])[0]


def unbiased_family_sizes(parent_diameters, parent_masses, cumulative_passing, min_diameter,
                          max_fragments, rngs, *, bins_per_decade: int = DEFAULT_BINS_PER_DECADE,
                          largest=None) -> list[FragmentSizes]:
    """Fragment sizes of a batch of parents, each family's *expected* mass passing every aperture m·B.

    ``parent_diameters`` d [m] and ``parent_masses`` m [kg] (one per parent),
    ``cumulative_passing(x)``: B of every parent at once, x an array (parents,
    sizes) of relative sizes, row p those of parent p (e.g.
    :func:`material_distributions`), ``min_diameter`` d_min [m],
    ``max_fragments`` the cap per parent (an int or one per parent), ``rngs``
    one seeded ``numpy.random.Generator`` per parent (e.g.
    ``numpy.random.default_rng([seed, parent id])``), ``largest`` the largest
    relative size x a fragment of each parent may have (e.g. 1 − 2 δ/d, so
    that it fits inside the parent shrunk by its overlap δ; default 1); B's
    mass above it is given to spheres of exactly that size (only apertures
    between ``largest`` and 1 see the difference).  A parent's family depends
    on its own arguments and generator only (the batch shares the arithmetic,
    not the random numbers); the families come back in the order of the
    parents.

    Same bins, cap and fines as :func:`fragment_sizes`.  Each bin is split
    into ``SUBBINS`` log-spaced sub-intervals, and the scheme keeps a target
    ρ: the mass still to be placed in every sub-interval finer than the
    current bin, plus the fines' share below the cut (at the start ρ = m ΔB,
    and m B(x_cut)); ρ always totals R, the parent mass not yet in spheres.
    Bin k, with target μ_k (ρ in bin k), mean sphere mass X̄_k of its size
    law (sub-interval j with probability ∝ ρ_j/⟨x³⟩_j, log-uniform inside)
    and ν = μ_k/X̄_k = n₀ + f:

    - n = n₀ + 1 spheres with probability f, else n₀, so E[n] X̄_k = μ_k;
    - the finer target ρ' changes with the outcome: with n₀ + 1 spheres the
      coarsest (1 − f) X̄_k of ρ' is removed (L, the layer that can no
      longer be afforded: what is left is the finest part, so a big sphere
      is followed by small ones), with n₀ the same layer is added with
      weight f/(1 − f); so E[ρ'] = f(ρ' − L) + (1 − f)(ρ' + f L/(1 − f)) = ρ'
      and the totals match the mass left, R − n X̄_k;
    - the sizes are drawn independently of n; ρ' is rescaled to the mass
      actually left (E[scale | n] = 1).

    By induction every sub-interval's expected resolved mass is its share of
    m B, and the fines' expected mass m B(x_cut): E[F(a)] = B(a) at every
    sub-edge (inside a sub-interval of 1/8 of a bin the law is log-uniform
    in number: a departure far below 1e-3 in the tests).  Mass is conserved
    per parent with no debt.  The bias left: where the removed layer is
    larger than ρ' (n₀ + 1 spheres outweigh all that is left: what is left
    then takes the shape ρ' had), or spheres drawn outweigh R (the last go
    back to the target).  Both happen where B puts most of the mass into
    the top bins (t10 ≲ 3 %): measured in ``benchmarks/analysis_batch_eq23.md``
    (Table 4's granulite at eEk = 1.5 E50: +0.003 of the product, +8 %,
    below 0.3 d; none seen at t10 ≥ 0.1).  A single parent's
    family is not within one sphere of B (unlike "floor"): the scheme
    trades that bound for an unbiased batch mean.  Fines: the fines target
    (distributed as B below the cut) and, where the cap cut the family
    short, the target of the bins turned into fines (at their sub-interval
    sizes).

    The bins run in one loop for the whole batch (each step an array
    operation over the parents), so a batch costs about what one parent
    does.  Random numbers, drawn per parent before the loop: one uniform
    per bin (the rounding of n) and two per sphere (sub-interval and size)
    for at most ``max_fragments`` spheres.
    """
    d = np.array([_check_positive(value, "parent_diameter") for value in np.ravel(parent_diameters)])
    m = np.array([_check_positive(value, "parent_mass") for value in np.ravel(parent_masses)])
    families = d.size
    if m.size != families or len(rngs) != families:
        raise ValueError(f"one parent mass and one rng per parent diameter ({families}), "
                         f"got {m.size} and {len(rngs)}")
    d_min = _check_positive(min_diameter, "min_diameter")
    cap = np.array([_check_cap(c) for c in np.broadcast_to(np.asarray(max_fragments, dtype=object),
                                                           (families,))], dtype=np.int64)
    top = np.ones(families) if largest is None else np.broadcast_to(np.asarray(largest, float),
                                                                    (families,)).copy()
    if np.any(~(top > 0.0) | (top > 1.0)):
        raise ValueError(f"largest must be a relative size in (0, 1], got {largest!r}")
    if families == 0:
        return []
    edges = [relative_edges(d_min / size, bins_per_decade) for size in d]
    bins = np.array([e.size - 1 for e in edges])
    K = max(int(bins.max()), 1)
    rows = np.arange(families)
    # sub-interval edges (families, bins, SUBBINS + 1), padded past a family's bins with its last edge
    fraction = np.arange(SUBBINS + 1) / SUBBINS
    sub = np.empty((families, K, SUBBINS + 1))
    for p, e in enumerate(edges):
        b = bins[p]
        sub[p] = e[-1]
        if b:
            sub[p, :b] = e[:-1, None] * (e[1:, None] / e[:-1, None]) ** fraction[None, :]
            sub[p, :b, 0], sub[p, :b, -1] = e[:-1], e[1:]
    passing = _evaluate_distribution(cumulative_passing, sub.reshape(families, -1)).reshape(sub.shape)
    passing[:, 0, 0] = 1.0                                # nothing is coarser than the parent
    passing[:, 1:, 0] = passing[:, :-1, -1]               # the same edge, the same value
    rho = m[:, None, None] * np.maximum(passing[..., :-1] - passing[..., 1:], 0.0)    # target [kg]
    rho[bins == 0] = 0.0
    fines_target = m * np.where(bins > 0, passing[rows, np.maximum(bins - 1, 0), -1], 1.0)
    hi = np.minimum(sub[..., :-1], top[:, None, None])
    lo = np.minimum(sub[..., 1:], top[:, None, None])
    with np.errstate(divide="ignore", invalid="ignore"):     # ⟨m x³⟩, log-uniform (x³ where hi = lo)
        mean_cube = m[:, None, None] * np.where(hi > lo, (hi ** 3 - lo ** 3) / (3.0 * np.log(hi / lo)),
                                                hi ** 3)
    smallest_sphere = m[:, None, None] * lo ** 3
    # the random numbers of each parent, from its own generator
    rounding_draw = np.ones((families, K))
    sphere_draw = np.zeros((families, max(int(cap.max()), 1), 2))
    for p, rng in enumerate(rngs):
        rounding_draw[p, :bins[p]] = rng.random(bins[p])
        sphere_draw[p, :cap[p]] = rng.random((cap[p], 2))
    drawn_so_far = np.zeros(families, dtype=np.int64)
    available = cap.copy()      # spheres whose numbers are drawn (more are drawn where spheres were put back)

    kept_family, kept_size, kept_bin = [], [], []
    carry = np.zeros((families, K + 1))
    remaining = m.copy()
    count = np.zeros(families, dtype=np.int64)
    cut = bins.copy()
    running = np.ones(families, dtype=bool)
    for r in range(K):
        live = running & (r < bins)
        if not live.any():
            break
        mu = rho[:, r].sum(axis=1)
        work = np.flatnonzero(live & (mu > 0.0))
        if work.size:
            mu_w, target, cube = mu[work], rho[work, r], mean_cube[work, r]
            allowed = np.ones((work.size, SUBBINS), dtype=bool)
            while True:
                # the bin's target on its allowed sub-intervals (all, unless n₀ + 1 spheres of the mean
                # size would outweigh the mass left: then its coarsest ones go)
                share = np.where(allowed, target, 0.0)
                total = share.sum(axis=1)
                with np.errstate(divide="ignore", invalid="ignore"):
                    share = np.where((total > 0.0)[:, None], share * (mu_w / total)[:, None],
                                     allowed * (mu_w / allowed.sum(axis=1))[:, None])
                number = share / cube
                expected = number.sum(axis=1)
                mean_mass = mu_w / expected                              # X̄_k
                n0 = np.floor(expected)
                f = expected - n0
                fits = ((n0 + 1.0) * mean_mass <= remaining[work] * (1.0 + 1e-12)) | (allowed.sum(axis=1) == 1)
                if fits.all():
                    break
                narrow = np.flatnonzero(~fits)
                allowed[narrow, np.argmax(allowed[narrow], axis=1)] = False
            up = rounding_draw[work, r] < f
            n = n0.astype(np.int64) + up
            over = count[work] + n > cap[work]
            if over.any():                     # the cap: this bin and the finer ones become fines
                stopped = work[over]
                running[stopped], cut[stopped] = False, r
            go = ~over
            g = work[go]
            if g.size:
                f, up, n, mean_mass, number = f[go], up[go], n[go], mean_mass[go], number[go]
                rest = np.concatenate([rho[g, r + 1:].reshape(g.size, -1), fines_target[g, None]], axis=1)
                rest_sphere = np.concatenate([smallest_sphere[g, r + 1:].reshape(g.size, -1),
                                              np.zeros((g.size, 1))], axis=1)
                layer = _removed_layer(rest, rest_sphere, (1.0 - f) * mean_mass,
                                       remaining[g] - (n0[go] + 1.0) * mean_mass)
                before = rest
                rest = np.where(up[:, None], rest - layer, rest + (f / (1.0 - f))[:, None] * layer)
                # the spheres: sub-interval j with probability ∝ number_j, log-uniform inside
                owner = np.repeat(np.arange(g.size), n)
                need = drawn_so_far[g] + n
                for q, wanted in zip(g[need > available[g]], need[need > available[g]]):
                    if wanted > sphere_draw.shape[1]:
                        sphere_draw = np.concatenate(
                            [sphere_draw, np.zeros((families, wanted - sphere_draw.shape[1], 2))], axis=1)
                    sphere_draw[q, available[q]:wanted] = rngs[q].random((wanted - available[q], 2))
                    available[q] = wanted
                if owner.size:
                    start = np.cumsum(n) - n
                    index = drawn_so_far[g][owner] + np.arange(owner.size) - start[owner]
                    u = sphere_draw[g[owner], index]
                    cumulative = np.cumsum(number, axis=1) / number.sum(axis=1)[:, None]
                    j = np.minimum(np.sum(cumulative[owner] <= u[:, 0:1], axis=1), SUBBINS - 1)
                    size = hi[g[owner], r, j] * (lo[g[owner], r, j] / hi[g[owner], r, j]) ** u[:, 1]
                    mass = m[g[owner]] * size ** 3
                    within = np.cumsum(mass) - (np.cumsum(mass) - mass)[start[owner]]
                    keep = within <= remaining[g][owner]        # never more than the mass left (rare: bias)
                    kept_family.append(g[owner[keep]])
                    kept_size.append(size[keep])
                    kept_bin.append(np.full(int(keep.sum()), r + 1))
                    placed = np.bincount(owner[keep], weights=mass[keep], minlength=g.size)
                    count[g] += np.bincount(owner[keep], minlength=g.size)
                else:
                    placed = np.zeros(g.size)
                drawn_so_far[g] += n
                remaining[g] = np.maximum(remaining[g] - placed, 0.0)
                total = rest.sum(axis=1)
                empty = total <= 0.0     # the extra sphere took more than the finer target: B's shape
                rest = np.where(empty[:, None], before, rest)
                total = np.where(empty, before.sum(axis=1), total)
                last = np.zeros_like(rest)
                last[:, -1] = 1.0
                with np.errstate(divide="ignore", invalid="ignore"):
                    rest = np.where((total > 0.0)[:, None], rest * (remaining[g] / total)[:, None],
                                    last * remaining[g][:, None])
                rho[g, r + 1:] = rest[:, :-1].reshape(g.size, K - r - 1, SUBBINS)
                fines_target[g] = rest[:, -1]
        done = live & running
        rho[done, r] = 0.0
        carry[done, r + 1] = remaining[done] - m[done] * passing[done, r, -1]    # (F(x_k) − B(x_k)) m

    family = np.concatenate(kept_family) if kept_family else np.zeros(0, dtype=np.int64)
    size = np.concatenate(kept_size) if kept_size else np.zeros(0)
    bin_of = np.concatenate(kept_bin) if kept_bin else np.zeros(0, dtype=np.int64)
    out = []
    for p in range(families):
        mine = family == p
        relative, bin_index, masses, fines = _spheres_largest_first([size[mine]], [bin_of[mine]], m[p])
        c, b = int(cut[p]), int(bins[p])
        # fines: the target of bins the cap turned into fines at their sub-interval sizes (lumps),
        # the fines target below the cut distributed as B there
        lump_masses = rho[p, c:b].ravel()
        lump_sizes = np.sqrt(hi[p, c:b] * lo[p, c:b]).ravel() * d[p]
        keep = lump_masses > 0.0
        lump_masses, lump_sizes = lump_masses[keep], lump_sizes[keep]
        lump = min(math.fsum(lump_masses), fines)
        if lump < math.fsum(lump_masses):
            lump_masses = lump_masses * (lump / math.fsum(lump_masses))
        e = edges[p]
        max_sphere = np.zeros(c + 1)
        max_sphere[1:] = m[p] * e[:c] ** 3
        # the rest is the fines target below the series' smallest edge (d_min): distributed as B there,
        # also when the cap cut the family short (the bins between are the lumps)
        out.append(FragmentSizes(
            parent_diameter=float(d[p]), parent_mass=float(m[p]), diameters=relative * d[p], masses=masses,
            bin_index=bin_index, edges=e[:c + 1] * d[p], carry=carry[p, :c + 1],
            fines_mass=fines, fines_lump_diameters=lump_sizes, fines_lump_masses=lump_masses,
            fines_below_cut=max(fines - lump, 0.0), cut_diameter=float(e[-1] * d[p]),
            cap_reached=bool(c < b), max_sphere_mass=max_sphere))
    return out


def material_distribution(material, t10, parent_diameter=None) -> CumulativePassing:
    """B(x; t10) of a :class:`breakdem.materials.Material` (Tavares 2022, Eqs. 16-18).

    Uses the material's Eq. 16 parameters (``tn_n``, ``tn_alpha``, ``tn_beta``)
    through :func:`breakdem.model.progeny.progeny_cdf`.  Where the material
    has D* and η (Eq. 18, non-normalizable fine end) and ``parent_diameter``
    [m] is given, the fine end follows Eq. 18; without ``parent_diameter``
    only Eq. 17 is used (exact for relative sizes above D*/d).
    ``t10`` a fraction.
    """
    t = float(t10)
    if not 0.0 <= t <= 1.0:
        raise ValueError(f"t10 must be a fraction in [0, 1] (not %), got {t10!r}")
    options = dict(n=material.tn_n, alpha=material.tn_alpha, beta=material.tn_beta)
    if parent_diameter is not None and material.D_star is not None and material.eta is not None:
        options.update(parent_size=float(parent_diameter), D_star=material.D_star,
                       eta=material.eta)
    return lambda x: progeny_cdf(x, t, **options)


@dataclass(frozen=True)
class DistributionMeasure:
    """How well a finite family reproduces B on a sieve series.

    ``sieves`` [m] (by default the family's bin edges below the parent size,
    down to the cut), ``family_passing`` F and ``target_passing`` B there
    (fractions; fines count as passing every sieve), ``lower_bound`` and
    ``bound`` per sieve: lower_bound ≤ F − B < bound from the discreteness
    (module docstring and :func:`distribution_measure`),
    ``max_abs_difference`` = max |F − B|, ``t10_family``/``t10_target``
    (fraction passing d/10; NaN when d/10 is not among the sieves) and
    ``t10_bound``.
    """

    sieves: np.ndarray
    family_passing: np.ndarray
    target_passing: np.ndarray
    lower_bound: np.ndarray
    bound: np.ndarray
    max_abs_difference: float
    t10_family: float
    t10_target: float
    t10_bound: float


def material_distributions(material, t10, parent_diameters=None) -> CumulativePassing:
    """B(x; t10) of many parents of one material at once (:func:`material_distribution` for each).

    ``t10`` (fractions) and ``parent_diameters`` [m] one per parent; the
    callable takes relative sizes x of shape (parents, sizes), row p those of
    parent p, and returns B there (the batch form :func:`unbiased_family_sizes`
    and :meth:`breakdem.breakage.fines.FinesAccumulator.family_fines` take).
    """
    t = np.asarray(t10, dtype=float).ravel()
    if np.any(~((t >= 0.0) & (t <= 1.0))):
        raise ValueError(f"t10 must be fractions in [0, 1] (not %), got {t10!r}")
    options = {"n": material.tn_n, "alpha": material.tn_alpha, "beta": material.tn_beta}
    if parent_diameters is not None and material.D_star is not None and material.eta is not None:
        options.update(parent_size=np.asarray(parent_diameters, dtype=float).reshape(-1, 1),
                       D_star=material.D_star, eta=material.eta)
    return lambda x: progeny_cdf(x, t[:, None], **options)


def family_passing(sizes: FragmentSizes, sieves) -> np.ndarray:
    """Cumulative mass fraction of a family finer than each sieve [m] (fines pass every sieve).

    A fragment of diameter D passes a sieve of aperture a when D ≤ a.
    """
    apertures = np.asarray(sieves, dtype=float)
    ascending = np.sort(sizes.diameters)
    cumulative = np.concatenate([[0.0], np.cumsum(sizes.masses[np.argsort(sizes.diameters)])])
    passed = np.searchsorted(ascending, apertures, side="right")
    return (cumulative[passed] + sizes.fines_mass) / sizes.parent_mass


def distribution_measure(sizes: FragmentSizes, cumulative_passing: CumulativePassing,
                         sieves=None) -> DistributionMeasure:
    """Family cumulative distribution F vs B on a sieve series, with bounds, and the t10.

    ``sieves`` [m]: by default the family's own series (its bin edges), where
    0 ≤ F − B < m_max,k/m exactly (module docstring).  Any other apertures a
    in [cut, d] (e.g. a √2 series) lie in some bin k, x_k ≤ a/d ≤ x_{k-1};
    F and B both grow with size, so with F(x_j) = B(x_j) + c_j/m at the edges

        F(a) − B(a) ≥ F(x_k) − B(x_{k-1}) ≥ −ΔB_k,
        F(a) − B(a) ≤ F(x_{k-1}) − B(x_k) < ΔB_k + m_max,k-1/m,

    with ΔB_k = B(x_{k-1}) − B(x_k) (a bin's share of B: the price of a sieve
    that cuts through a bin of equal spheres) and m_max,0 = 0.  An aperture
    on an edge gets the edge bound.
    """
    d, m = sizes.parent_diameter, sizes.parent_mass
    edges = sizes.edges / d
    own = sieves is None
    apertures = sizes.edges[1:] if own else np.asarray(sieves, dtype=float).ravel()
    x = apertures / d
    if x.size and (x.min() < edges[-1] * (1 - 1e-12) or x.max() > 1.0):
        raise ValueError(f"sieves must lie between the family's cut ({sizes.cut_diameter!r} m) "
                         f"and the parent size ({d!r} m)")
    family = family_passing(sizes, apertures)
    target = np.asarray(cumulative_passing(x), dtype=float) if x.size else np.zeros(0)
    sphere = sizes.max_sphere_mass / m              # per edge index (bin k ends at edge k)
    ascending = edges[::-1]
    # index j of an edge equal to x (to 1e-12), else the bin k with x_k < x < x_{k-1}
    position = np.searchsorted(ascending, x * (1 - 1e-12), side="left")
    on_edge = (position < edges.size) & np.isclose(
        ascending[np.minimum(position, edges.size - 1)], x, rtol=1e-12, atol=0.0)
    edge_index = edges.size - 1 - np.minimum(position, edges.size - 1)
    bin_k = np.clip(edges.size - position, 1, max(edges.size - 1, 1))
    b_edges = _evaluate_distribution(cumulative_passing, edges) if edges.size > 1 else np.ones(1)
    b_edges[0] = 1.0
    share = b_edges[np.maximum(bin_k - 1, 0)] - b_edges[np.minimum(bin_k, edges.size - 1)]
    upper_sphere = np.where(bin_k - 1 >= 1, sphere[np.maximum(bin_k - 1, 0)], 0.0)
    lower_bound = np.where(on_edge, 0.0, -share)
    bound = np.where(on_edge, sphere[edge_index], share + upper_sphere)
    t10_index = np.flatnonzero(np.isclose(x, T10_SIEVE, rtol=1e-12, atol=0.0))
    if t10_index.size:
        i = int(t10_index[0])
        t10_family, t10_target, t10_bound = float(family[i]), float(target[i]), float(bound[i])
    else:
        t10_family = t10_target = t10_bound = math.nan
    return DistributionMeasure(
        sieves=apertures, family_passing=family, target_passing=target, lower_bound=lower_bound,
        bound=bound, max_abs_difference=float(np.max(np.abs(family - target))) if x.size else 0.0,
        t10_family=t10_family, t10_target=t10_target, t10_bound=t10_bound)


def _spheres_largest_first(sizes, bin_of, m):
    """The drawn relative sizes (per bin) as one list, largest first, with their masses m x³ [kg]
    and the fines m − Σ masses [kg]; should round-off of the sums make the fines negative, the
    smallest sphere becomes fines.  Returns (relative, bin_index, masses, fines)."""
    relative = np.concatenate(sizes) if sizes else np.zeros(0)
    bin_index = np.concatenate(bin_of) if bin_of else np.zeros(0, dtype=int)
    order = np.argsort(-relative, kind="stable")
    relative, bin_index = relative[order], bin_index[order]
    masses = m * relative ** 3
    fines = m - math.fsum(masses)
    while fines < 0.0:
        relative, masses, bin_index = relative[:-1], masses[:-1], bin_index[:-1]
        fines = m - math.fsum(masses)
    return relative, bin_index, masses, fines
