"""Fragment centres inside the broken parent, and the sibling overlaps this creates.

The choice: fragments keep the material density and overlap
-----------------------------------------------------------
A family that conserves mass at the parent's density has a total sphere
volume of (1 − fines fraction) of the parent's volume, typically 70-95 %.
Spheres of a polydisperse family pack to roughly 64-75 % at best, so they
cannot fit inside the parent without overlapping each other.  The options:

(a) keep the density, place the fragments inside the parent with overlaps as
    small as possible, and have the engine neutralise the initial sibling
    overlaps so that no elastic energy is released (chosen here);
(b) place without overlap and lose mass (Apollonian-type packings, e.g.
    Ciantia et al. 2015: mass not conserved, rejected by this project's
    rule that fines are never lost), raise the fragment density (changes
    the inertia and the contact stiffness per mass), or start the fragments
    small and let them grow to full size over some steps (mass/volume not
    conserved during growth, and growth pushes on neighbours).
The published spherical implementation of this model (Tavares & Chagas 2021;
Tavares et al. 2021 in Altair EDEM) replaces the parent instantaneously by a
family of spheres prepared for a range of t10 and says it eliminates mass
loss; its placement details are not public, so (a) is this project's own
choice, not a copy of it.

Placement (what :func:`place_fragments` does)
---------------------------------------------
Largest first.  Fragment k (radius r_k) may have its centre anywhere in the
ball |c| ≤ R − margin − r_k, so it lies inside the parent (radius R) by at
least ``margin`` (e.g. the parent's current overlap with a wall or a
striker, so that fragments do not start deeper in it than the parent).
Among ``candidates`` seeded random points of that ball (half on its
surface, pushing big fragments outward) the one with the least
Σ overlap² with the fragments already placed is taken (ties: the one
farthest from the centre).  Then ``relaxation_iterations`` Jacobi sweeps
move every overlapping pair apart along the line of centres (each by its
share of the overlap in proportion to the other's mass), projecting back
into the allowed balls; the sweep with the smallest Σ overlap² is kept.
Finally the family is shifted towards the parent centre (by as much of its
mass-weighted centre offset as containment allows).  The relaxation stops
early when 20 sweeps lowered Σ overlap² by less than 0.1 %.  Cost: O(N²) per sweep
(dense pair distances), fine for the few hundred fragments of a family
prepared ahead (:mod:`breakdem.breakage.family_table`).

What the engine must do (for the engine-integration work)
----------------------------------------------------------
1. Create the fragments at parent position + rotation · offset (a seeded
   random rotation per broken parent, so that the prepared families do not
   all point the same way), with the radii and masses of the family (same
   density as the parent), velocities from
   :func:`breakdem.breakage.kinematics.fragment_velocities`, and one family
   label (e.g. the parent's id and a generation counter) per family.
2. For every sibling pair returned by :func:`sibling_overlaps` store the
   initial overlap δ0 > 0 with the pair (a sibling-contact record, keyed by
   the two particle ids).  In the normal force of such a pair use the
   effective overlap δ_eff = δ − δ0 instead of δ, where after each step
   δ0 ← min(δ0, max(δ, 0)) (a ratchet): at creation δ_eff = 0, so the pair
   exerts no force and releases no stored elastic energy; as the siblings
   move apart δ0 follows δ down and the force stays zero; if they are
   pressed together again they repel from the overlap they had reached, like
   a fresh contact.  Damping, the tangential spring (starting at zero) and
   rolling resistance use δ_eff too, so they also vanish at creation.  When
   δ ≤ 0 the record is deleted and the pair is an ordinary contact from then
   on.  :func:`sibling_effective_overlap` is the numpy twin of this rule
   for the kernel to be tested against.  Storage: one record per pair from
   :func:`sibling_overlaps` (0.3-3 per fragment in
   ``benchmarks/results_progeny.md``), freed as the family disperses.
3. Siblings that are not in the list do not overlap and need nothing.
   Pass the parent's deepest current overlap δ with any neighbour or wall as
   ``margin``: a fragment inside the ball R − δ cannot reach a sphere or a
   plane that penetrates the parent by δ, so no fragment starts in contact
   with them (the parent's contact forces end with the parent, as at
   fracture).
4. Fines (:attr:`FragmentSizes.fines_mass`) leave the DEM: add them to the
   run's :class:`breakdem.breakage.fines.FinesAccumulator`.
"""

from __future__ import annotations

import math

import numpy as np

DEFAULT_CANDIDATES = 48
DEFAULT_RELAXATION_ITERATIONS = 50
STALL_SWEEPS = 20        # relaxation stops when 20 sweeps …
STALL_GAIN = 1e-3        # … lowered Σ overlap² by less than 0.1 %
DEFAULT_SEED = 20221  # placement is seeded even when the caller gives no Generator


def _radii_array(radii) -> np.ndarray:
    try:
        r = np.asarray(radii, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"radii must be an array of numbers, got {radii!r}") from None
    if not np.all(np.isfinite(r)) or np.any(r <= 0.0):
        raise ValueError("radii must be > 0 and finite")
    return r


def allowed_radius(radii, container_radius, margin=0.0) -> np.ndarray:
    """Largest centre distance |c_k| that keeps fragment k inside R − margin [m]."""
    r = _radii_array(radii)
    R = float(container_radius)
    if not (R > 0.0 and math.isfinite(R)):
        raise ValueError(f"container_radius must be > 0 and finite, got {container_radius!r}")
    margin = float(margin)
    if not (margin >= 0.0 and math.isfinite(margin)):
        raise ValueError(f"margin must be ≥ 0 and finite, got {margin!r}")
    room = R - margin - r
    if r.size and room.min() < -1e-12 * R:
        raise ValueError(f"margin {margin!r} m leaves no room for the largest fragment "
                         f"(radius {r.max()!r} m) inside the parent (radius {R!r} m); "
                         f"the margin must be ≤ {R - r.max()!r} m")
    return np.maximum(room, 0.0)


def place_fragments(radii, container_radius, *, margin=0.0, rng: np.random.Generator | None = None,
                    candidates: int = DEFAULT_CANDIDATES,
                    relaxation_iterations: int = DEFAULT_RELAXATION_ITERATIONS) -> np.ndarray:
    """Centres [m] (shape (N, 3), relative to the parent centre) of fragments of ``radii`` [m].

    Every fragment lies inside the parent of radius ``container_radius`` R by
    at least ``margin``: |c_k| + r_k ≤ R − margin (to round-off).  Algorithm
    and what the engine does with the remaining overlaps: module docstring.
    ``rng`` seeds the candidate points (None: a fixed seed); same input and
    seed → same positions.  Returned in the order of ``radii``.
    """
    generator = np.random.default_rng(DEFAULT_SEED) if rng is None else rng
    return place_families([radii], [container_radius], margins=[margin], rngs=[generator],
                          candidates=candidates, relaxation_iterations=relaxation_iterations)[0]


def place_families(radii, container_radii, *, margins=None, rngs, candidates: int = DEFAULT_CANDIDATES,
                   relaxation_iterations: int = DEFAULT_RELAXATION_ITERATIONS) -> list[np.ndarray]:
    """:func:`place_fragments` for many families at once: a list of centres [m], one (N_p, 3) per family.

    ``radii`` a list of per-family fragment radii [m], ``container_radii`` the
    parents' radii R [m], ``margins`` [m] (default 0), ``rngs`` one seeded
    ``numpy.random.Generator`` per family.  A family's centres depend on its
    own arguments and generator only: the families are padded to a common
    size and placed and relaxed together, one array operation per step for
    the whole batch (families of similar size go together).
    """
    families = len(radii)
    if len(container_radii) != families or len(rngs) != families:
        raise ValueError(f"one container radius and one rng per family ({families}), "
                         f"got {len(container_radii)} and {len(rngs)}")
    if int(candidates) < 1:
        raise ValueError(f"candidates must be ≥ 1, got {candidates!r}")
    margins = [0.0] * families if margins is None else list(margins)
    r = [_radii_array(value) for value in radii]
    allowed = [allowed_radius(value, R, margin) for value, R, margin in zip(r, container_radii, margins)]
    out = [np.zeros((value.size, 3)) for value in r]
    sizes = np.array([value.size for value in r])
    # families of similar size together: 1, 2, 3-4, 5-8, … fragments
    group = np.where(sizes > 0, np.ceil(np.log2(np.maximum(sizes, 1))).astype(int), -1)
    for g in np.unique(group[group >= 0]):
        members = np.flatnonzero(group == g)
        placed = _place_padded([r[p] for p in members], [allowed[p] for p in members],
                               [rngs[p] for p in members], int(candidates), int(relaxation_iterations))
        for p, centres in zip(members, placed):
            out[p] = centres
    return out


def _place_padded(radii, allowed, rngs, candidates, iterations):
    """Greedy placement, relaxation and centring of families padded to one size (see module docstring)."""
    families, n = len(radii), max(value.size for value in radii)
    size = np.array([value.size for value in radii])
    r, room = np.zeros((families, n)), np.zeros((families, n))
    order = np.tile(np.arange(n), (families, 1))       # padding keeps its own slots
    direction = np.zeros((families, n, candidates, 3))
    radial = np.zeros((families, n, candidates))
    for p, (value, ball, generator) in enumerate(zip(radii, allowed, rngs)):
        r[p, :value.size], room[p, :value.size] = value, ball
        order[p, :value.size] = np.argsort(-value, kind="stable")
        # per fragment, largest first: candidate directions, then candidate radii
        direction[p, :value.size] = generator.normal(size=(value.size, candidates, 3))
        radial[p, :value.size] = generator.random((value.size, candidates))
    valid = np.arange(n)[None, :] < size[:, None]
    direction /= np.where(valid[..., None, None], np.linalg.norm(direction, axis=3, keepdims=True), 1.0)
    radial = radial ** (1.0 / 3.0)                       # uniform in the ball …
    radial[..., : candidates // 2] = 1.0                 # … and half on its surface
    rows = np.arange(families)
    # largest first: fragment k goes to the candidate point with the least Σ overlap² with those placed
    ranked = np.zeros((families, n, 3))                  # centres in the order of placement
    ranked_r = np.take_along_axis(r, order, axis=1)
    ranked_room = np.take_along_axis(room, order, axis=1)
    for k in range(n):
        points = direction[:, k] * (ranked_room[:, k, None] * radial[:, k])[..., None]     # (families, C, 3)
        if k == 0:
            ranked[:, 0] = points[:, 0]
            continue
        apart = points[:, :, None, :] - ranked[:, None, :k, :]
        distance = np.sqrt(np.einsum("fckx,fckx->fck", apart, apart))
        overlap = np.maximum(ranked_r[:, k, None, None] + ranked_r[:, None, :k] - distance, 0.0)
        energy = np.einsum("fck,fck->fc", overlap, overlap)
        # least energy; among equal energies the point farthest from the centre (then the first)
        farthest = np.where(energy == energy.min(axis=1, keepdims=True), np.linalg.norm(points, axis=2), -np.inf)
        best = np.argmax(farthest, axis=1)
        ranked[:, k] = np.where((k < size)[:, None], points[rows, best], 0.0)
    positions = np.zeros((families, n, 3))
    np.put_along_axis(positions, order[..., None], ranked, axis=1)
    positions = np.where(valid[..., None], positions, 0.0)
    positions = _relax(positions, r, room, valid, iterations, rngs)
    positions = _centre(positions, r, room, valid)
    return [positions[p, :size[p]] for p in range(families)]


def _project(positions, allowed):
    """Pull every centre back into its ball |c| ≤ allowed (arrays (…, N, 3) and (…, N))."""
    norm = np.linalg.norm(positions, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(norm > allowed, allowed / norm, 1.0)
    return positions * scale[..., None]


def _overlap_matrix(positions, radii, valid=None):
    """Pair differences, distances and overlaps (≥ 0, none on the diagonal or with padding) of
    centres (…, N, 3) and radii (…, N)."""
    difference = positions[..., :, None, :] - positions[..., None, :, :]
    distance = np.sqrt(np.einsum("...k,...k->...", difference, difference))
    overlap = radii[..., :, None] + radii[..., None, :] - distance
    n = radii.shape[-1]
    overlap[..., np.arange(n), np.arange(n)] = 0.0
    if valid is not None:
        overlap = np.where(valid[..., :, None] & valid[..., None, :], overlap, 0.0)
    return difference, distance, np.maximum(overlap, 0.0)


def overlap_energy(positions, radii) -> float:
    """Σ over pairs of overlap² [m²], the quantity placement minimises."""
    _, _, overlap = _overlap_matrix(np.asarray(positions, float), _radii_array(radii))
    return 0.5 * float(np.sum(overlap ** 2))


def _relax(positions, radii, allowed, valid, iterations, rngs):
    """Jacobi sweeps of every family until it has no overlap or stalls; the best sweep of each is kept."""
    families = positions.shape[0]
    mass = radii ** 3
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(valid[:, :, None] & valid[:, None, :],
                         mass[:, None, :] / (mass[:, :, None] + mass[:, None, :]), 0.0)  # i moves by m_j/(m_i + m_j)
    best = positions.copy()
    best_energy = np.full(families, math.inf)
    history = np.zeros((families, iterations + 1))
    active = np.ones(families, dtype=bool)
    for sweep in range(iterations + 1):
        a = np.flatnonzero(active)
        if a.size == 0:
            break
        difference, distance, overlap = _overlap_matrix(positions[a], radii[a], valid[a])
        energy = 0.5 * np.einsum("aij,aij->a", overlap, overlap)
        better = energy < best_energy[a]
        best[a[better]], best_energy[a[better]] = positions[a[better]], energy[better]
        history[a, sweep] = best_energy[a]
        stalled = (sweep >= STALL_SWEEPS) & (best_energy[a] > (1.0 - STALL_GAIN) * history[a, max(sweep - STALL_SWEEPS, 0)])
        finished = (energy == 0.0) | stalled     # no overlap left, or the last sweeps gained too little
        active[a[finished]] = False
        moving = ~finished
        coincident = ((distance == 0.0) & (overlap > 0.0)).any(axis=2)
        for q in np.flatnonzero(moving & coincident.any(axis=1)):   # no line of centres: nudge one at random
            i = np.flatnonzero(coincident[q])[0]
            positions[a[q], i] += rngs[a[q]].normal(size=3) * 1e-6 * radii[a[q], i]
            moving[q] = False
        # Jacobi sweep, half the full correction: stable when a fragment has many overlaps; each
        # overlapping pair pushes along its line of centres (difference / distance)
        with np.errstate(invalid="ignore", divide="ignore"):
            push = np.where(distance > 0.0, share[a] * overlap / distance, 0.0)
        step = 0.5 * np.einsum("aij,aijk->aik", push, difference)
        m = a[moving]
        positions[m] = _project(positions[m] + step[moving], allowed[m])
    return best


def _centre(positions, radii, allowed, valid):
    """Shift each family towards the parent centre, as far as containment allows."""
    mass = np.where(valid, radii ** 3, 0.0)
    offset = (mass[..., None] * positions).sum(axis=1) / mass.sum(axis=1)[:, None]
    out = positions.copy()
    pending = np.ones(positions.shape[0], dtype=bool)
    for fraction in (1.0, 0.5, 0.25, 0.125):
        shifted = positions - fraction * offset[:, None, :]
        inside = np.all((np.linalg.norm(shifted, axis=2) <= allowed) | ~valid, axis=1) & pending
        out[inside] = shifted[inside]
        pending &= ~inside
    return np.where(valid[..., None], out, 0.0)


def sibling_overlaps(positions, radii):
    """Sibling pairs that overlap, and their overlaps: ``(pairs (P, 2) int, overlaps (P,) [m])``.

    ``pairs[p] = (i, j)`` with i < j; overlap r_i + r_j − |c_i − c_j| > 0.
    The engine stores these as the initial overlaps δ0 of the sibling
    contacts (module docstring).
    """
    c = np.asarray(positions, dtype=float)
    r = _radii_array(radii)
    if c.shape != (r.size, 3):
        raise ValueError(f"positions must have shape ({r.size}, 3), got {c.shape}")
    _, _, overlap = _overlap_matrix(c, r)
    i, j = np.nonzero(np.triu(overlap, k=1) > 0.0)
    return np.stack([i, j], axis=1), overlap[i, j]


def sibling_effective_overlap(overlap, initial_overlap):
    """Effective overlap of a sibling pair and its updated initial overlap (the ratchet rule).

    ``overlap`` δ [m] of the pair now (r_i + r_j − distance; negative when
    apart), ``initial_overlap`` δ0 [m] stored for it.  Returns
    ``(effective, updated_initial, ended)``: δ_eff = max(δ − δ0, 0) enters the
    contact law in place of δ; δ0 ← min(δ0, max(δ, 0)) is stored for the next
    step; ``ended`` (δ ≤ 0) says the record can be deleted.  So a pair created
    with δ = δ0 exerts no force, separating siblings never push (no elastic
    energy is released), and siblings pressed together again repel from the
    overlap they had reached.  Arrays broadcast together.
    """
    delta = np.asarray(overlap, dtype=float)
    delta0 = np.asarray(initial_overlap, dtype=float)
    if np.any(delta0 < 0.0):
        raise ValueError("initial_overlap must be ≥ 0")
    effective = np.maximum(delta - delta0, 0.0)
    updated = np.minimum(delta0, np.maximum(delta, 0.0))
    return effective, updated, delta <= 0.0
