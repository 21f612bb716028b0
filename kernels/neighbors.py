"""Verlet neighbour list built from a multi-level cell grid (O(N) for polydisperse packings).

**List.** Every particle i has a row of candidate partners j with
|x_i − x_j| < r_i + r_j + skin (a *full* list: the pair appears in both
rows, so forces are gathered per particle without atomics, see
:mod:`pair_contacts`; which of the two rows evaluates a pair is set at the
rebuild by :mod:`pair_blocks`, which also puts the row's evaluated
partners first).  Rows are stored CSR-style (``row_start``), and the
contact history (tangential displacement ξ, previous overlap and normal
force, loading work) lives in flat arrays indexed by list slot.  The list
stays valid until some particle has moved more than skin/2 from where it was
at the build (the standard criterion), checked every step by the drift.

**Grid and polydispersity.** A single grid sized by the largest particle
degenerates when fragments are 10–100× smaller (hundreds of small particles
per cell).  Particles are therefore binned into *levels* by radius:
level ℓ holds r ∈ (r_ref/2^(ℓ+1), r_ref/2^ℓ] (the last level everything
smaller), and has its own cell size h_ℓ = 2 r_ref/2^ℓ + skin.  A particle
of level ℓ_i searches the 27 cells around it in its own level and in every
*coarser* level ℓ ≤ ℓ_i: since r_i ≤ r_ref/2^ℓ, the reach r_i + r_j + skin
never exceeds h_ℓ, so 27 cells suffice.  A pair of one level is found from
both sides; a pair across levels only by its smaller particle, and a serial,
deterministic pass copies it into the bigger particle's row.  Each particle
visits at most 27 × (number of levels) cells, whatever the size ratio, so
the search stays O(N).

**Buckets.** Cells map to buckets of one table of size T (a power of two,
≥ 2 × capacity): a level whose grid fits gets a range of buckets of its own
(a dense grid, particles outside it are clamped to its boundary cells);
finer levels are hashed.  Bucket collisions only add candidates (distance
and level are checked), never lose one; hashed levels skip a bucket already
visited.  Particles are sorted by bucket at every rebuild (count, blocked
prefix sum, scatter ranked by slot inside each bucket: deterministic, with
no O(N) serial loop, see :mod:`scan`), which also moves removed particles to
the end.  The cross-level pass below is still serial.

**Slot order.** A dense level numbers its cells brick by brick
(``grid.cell_rank``, written by the host from the level's ``grid.brick_width``,
:mod:`breakdem.engine.cell_order`): bricks of w × w rows of cells along x, about as
big as one pair block of :mod:`pair_blocks`, so that a block is a compact
piece of the packing (fewer pairs evaluated twice) while a particle's
partners still lie in runs of consecutive slots (sequential reads).

**History carry-over.** Before a rebuild the list is copied to ``old_*``;
each new slot (i, j) then looks for the partner id of j in the old row of
i's previous slot.  All integer counts, no float atomics.  The sibling
initial overlap δ0 (``initial_overlap``, see :mod:`pair_contacts`) is part
of the history: both slots of a pair carry the same value.
"""

import taichi as ti

from .field_group import FieldGroup, real_type
from .pair_blocks import SIBLING_FLAG
from .scan import block_count, inclusive_scan
from .schedule import loop_end

HISTORY_FIELDS = ("xi", "delta_prev", "normal_force_prev", "work", "initial_overlap")


class NeighborGrid:
    """Per-particle row bookkeeping, grid levels and the bucket table."""

    def __init__(self, capacity: int, table_size: int, max_levels: int = 8):
        self.capacity = int(capacity)
        self.table_size = int(table_size)
        self.max_levels = int(max_levels)
        real = real_type()
        g = self.group = FieldGroup()
        cap = self.capacity
        g.scalar(self, "row_start", ti.i32, cap + 1)
        g.scalar(self, "old_row_start", ti.i32, cap + 1)
        g.scalar(self, "own_count", ti.i32, cap)
        g.scalar(self, "evaluated_end", ti.i32, cap)  # end of the slots the row's particle evaluates
        g.scalar(self, "reverse_count", ti.i32, cap)
        g.scalar(self, "reverse_cursor", ti.i32, cap)
        g.scalar(self, "order", ti.i32, cap)
        g.scalar(self, "scatter", ti.i32, cap)  # bucket order before the in-bucket ranking
        g.scalar(self, "scan_block_sum", ti.i32, block_count(self.table_size + 2))
        g.scalar(self, "bucket_count", ti.i32, self.table_size + 1)
        g.scalar(self, "bucket_start", ti.i32, self.table_size + 2)
        g.scalar(self, "bucket_cursor", ti.i32, self.table_size + 1)
        g.scalar(self, "cell_size", real, self.max_levels)
        g.vector(self, "origin", real, self.max_levels)
        g.vector(self, "dims", ti.i32, self.max_levels)
        g.scalar(self, "linear", ti.i32, self.max_levels)
        g.scalar(self, "brick_width", ti.i32, self.max_levels)  # of a dense level's cell order (below)
        g.scalar(self, "cell_rank", ti.i32, self.table_size)  # bucket of a dense level's cell (below)
        g.scalar(self, "base", ti.i32, self.max_levels)
        g.scalar(self, "population", ti.i32, self.max_levels)
        g.scalar(self, "n_levels", ti.i32, ())
        g.scalar(self, "reference_radius", real, ())
        g.scalar(self, "skin", real, ())
        g.scalar(self, "old_n_live", ti.i32, ())
        g.scalar(self, "built_n_live", ti.i32, ())  # live count when the list was built
        g.scalar(self, "total_entries", ti.i32, ())
        g.scalar(self, "pair_blocks", ti.i32, ())  # K of kernels/pair_blocks.py (0: one block per slot)
        g.scalar(self, "pair_block_size", ti.i32, ())  # B of the last rebuild
        g.scalar(self, "next_block", ti.i32, ())  # the step's block counter (kernels/pair_blocks.py)
        g.finalize()


class NeighborSlots:
    """The list itself and the per-contact history, indexed by slot."""

    def __init__(self, list_capacity: int):
        self.list_capacity = int(list_capacity)
        real = real_type()
        g = self.group = FieldGroup()
        n = self.list_capacity
        g.scalar(self, "partner", ti.i32, n)
        g.scalar(self, "partner_id", ti.i32, n)
        g.vector(self, "xi", real, n)  # tangential history ξ [m]
        g.scalar(self, "delta_prev", real, n)  # overlap at the previous step [m]
        g.scalar(self, "normal_force_prev", real, n)  # F_n at the previous step [N]
        g.scalar(self, "work", real, n)  # normal loading work of the contact [J]
        g.scalar(self, "initial_overlap", real, n)  # sibling δ0 of the pair [m] (0: an ordinary pair)
        g.vector(self, "tangential_force", real, n)  # last F_t on the row's particle [N]
        g.scalar(self, "role", ti.i32, n)  # who evaluates the pair (kernels/pair_blocks.py)
        g.scalar(self, "mirror", ti.i32, n)  # slot of the same pair in the partner's row
        g.scalar(self, "old_partner_id", ti.i32, n)
        g.vector(self, "old_xi", real, n)
        g.scalar(self, "old_delta_prev", real, n)
        g.scalar(self, "old_normal_force_prev", real, n)
        g.scalar(self, "old_work", real, n)
        g.scalar(self, "old_initial_overlap", real, n)
        g.finalize()

    old_names = (
        "old_partner_id",
        "old_xi",
        "old_delta_prev",
        "old_normal_force_prev",
        "old_work",
        "old_initial_overlap",
    )


# ---------------------------------------------------------------------------
# grid geometry (ti.func)
# ---------------------------------------------------------------------------


@ti.func
def level_of_radius(grid: ti.template(), radius) -> ti.i32:
    """Grid level of a sphere: the largest ℓ with r ≤ r_ref/2^ℓ, clipped to the levels in use.

    Found by halving (no log or pow: exact, and SPIR-V has no 64-bit log).
    """
    level = 0
    bound = 0.5 * grid.reference_radius[None]
    while level < grid.n_levels[None] - 1 and radius <= bound:
        level += 1
        bound *= 0.5
    return level


@ti.func
def cell_of(grid: ti.template(), level, position):
    c = ti.floor((position - grid.origin[level]) / grid.cell_size[level])
    return ti.cast(c, ti.i32)


@ti.func
def bucket_of_cell(grid: ti.template(), level, cell):
    """Bucket of a cell: its rank in brick order for a dense level, hash otherwise (−1: outside a dense grid)."""
    bucket = -1
    dims = grid.dims[level]
    if grid.linear[level] == 1:
        if 0 <= cell[0] < dims[0] and 0 <= cell[1] < dims[1] and 0 <= cell[2] < dims[2]:
            bucket = grid.cell_rank[grid.base[level] + cell[0] + dims[0] * (cell[1] + dims[1] * cell[2])]
    else:
        h = (
            (ti.cast(cell[0], ti.u32) * ti.u32(73856093))
            ^ (ti.cast(cell[1], ti.u32) * ti.u32(19349663))
            ^ (ti.cast(cell[2], ti.u32) * ti.u32(83492791))
            ^ (ti.cast(level, ti.u32) * ti.u32(2654435761))
        )
        bucket = ti.cast(h & ti.u32(grid.table_size - 1), ti.i32)
    return bucket


@ti.func
def home_bucket(grid: ti.template(), level, position):
    """Bucket a particle is filed under (dense levels clamp it into the grid)."""
    cell = cell_of(grid, level, position)
    if grid.linear[level] == 1:
        dims = grid.dims[level]
        for d in ti.static(range(3)):
            cell[d] = ti.max(0, ti.min(cell[d], dims[d] - 1))
    return bucket_of_cell(grid, level, cell)


@ti.func
def search_cell(grid: ti.template(), level, position):
    """Cell around which a particle searches in a level (clamped like its home cell)."""
    cell = cell_of(grid, level, position)
    if grid.linear[level] == 1:
        dims = grid.dims[level]
        for d in ti.static(range(3)):
            cell[d] = ti.max(0, ti.min(cell[d], dims[d] - 1))
    return cell


@ti.func
def stencil_offset(k):
    return ti.Vector([k % 3 - 1, (k // 3) % 3 - 1, k // 9 - 1])


# ---------------------------------------------------------------------------
# rebuild kernels (called by the host only when the list is stale)
# ---------------------------------------------------------------------------


@ti.kernel
def snapshot_history(particles: ti.template(), grid: ti.template(), pair_list: ti.template()):
    """Copy the current list and history into ``old_*`` (read by the carry-over)."""
    n = grid.built_n_live[None]
    grid.old_n_live[None] = n
    for i in range(loop_end(n + 1, particles.capacity + 1)):
        if i < n + 1:
            grid.old_row_start[i] = grid.row_start[i]
    entries = grid.row_start[n]
    for s in range(loop_end(entries, pair_list.list_capacity)):
        if s < entries:
            pair_list.old_partner_id[s] = pair_list.partner_id[s]
            pair_list.old_xi[s] = pair_list.xi[s]
            pair_list.old_delta_prev[s] = pair_list.delta_prev[s]
            pair_list.old_normal_force_prev[s] = pair_list.normal_force_prev[s]
            pair_list.old_work[s] = pair_list.work[s]
            pair_list.old_initial_overlap[s] = pair_list.initial_overlap[s]


@ti.kernel
def bin_particles_by_bucket(particles: ti.template(), grid: ti.template(), parity: ti.i32):
    """Write each particle's level and bucket (removed ones: bucket T), count per bucket, and put
    the slots in bucket order (``order``; slot order inside a bucket).

    The in-bucket ranking costs k per particle of a bucket of k (cells hold a
    few particles; the removed ones share bucket T).  ``bucket_start[T + 1]``
    = n afterwards: the host checks it (:meth:`Simulation._rebuild`).
    """
    n = particles.n_live[None]
    for b in range(grid.table_size + 1):
        grid.bucket_count[b] = 0
        grid.bucket_cursor[b] = 0
    for l in range(grid.max_levels):
        grid.population[l] = 0
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            bucket = grid.table_size
            if particles.alive[i] == 1:
                level = level_of_radius(grid, particles.radius[i])
                particles.level[i] = level
                bucket = home_bucket(grid, level, particles.x[parity, i])
                ti.atomic_add(grid.population[level], 1)
            particles.bucket[i] = bucket
            ti.atomic_add(grid.bucket_count[bucket], 1)
    # bucket_start[b + 1] = particles in buckets ≤ b (blocked scan: T is O(capacity))
    for b in range(grid.table_size + 1):
        grid.bucket_start[b + 1] = grid.bucket_count[b]
    grid.bucket_start[0] = 0
    inclusive_scan(grid.bucket_start, 1, grid.table_size + 1, grid.scan_block_sum)
    # file each particle in its bucket (any order), then rank it among the bucket's
    # particles by slot: the final order inside a bucket is slot order (deterministic)
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            b = particles.bucket[i]
            grid.scatter[grid.bucket_start[b] + ti.atomic_add(grid.bucket_cursor[b], 1)] = i
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            b = particles.bucket[i]
            rank = 0
            for q in range(grid.bucket_start[b], grid.bucket_start[b + 1]):
                if grid.scatter[q] < i:
                    rank += 1
            grid.order[grid.bucket_start[b] + rank] = i


@ti.kernel
def sort_particles_by_bucket(particles: ti.template(), grid: ti.template(), parity: ti.i32):
    """Permute every per-particle field into bucket order; removed particles end up behind n_live."""
    n = particles.n_live[None]
    for a in range(loop_end(n, particles.capacity)):
        if a < n:
            old = grid.order[a]
            for src, tmp in ti.static(particles.sorted_pairs):
                tmp[a] = src[old]
            for src, tmp in ti.static(particles.sorted_parity_pairs):
                tmp[a] = src[parity, old]
    for a in range(loop_end(n, particles.capacity)):
        if a < n:
            for dst, tmp in ti.static(particles.sorted_pairs):
                dst[a] = tmp[a]
            for dst, tmp in ti.static(particles.sorted_parity_pairs):
                dst[parity, a] = tmp[a]
            particles.old_slot[a] = grid.order[a]
            particles.alive[a] = ti.select(a < grid.bucket_start[grid.table_size], 1, 0)
    particles.n_live[None] = grid.bucket_start[grid.table_size]


@ti.func
def record_room(pair_list: ti.template(), n):
    """Finds of one row the count pass records for the fill (rows of this many slots of
    ``pair_list.partner_id``, which is free from the snapshot to the fill: :func:`count_neighbors`)."""
    return pair_list.list_capacity // ti.max(n, 1)


@ti.func
def visit_candidates(
    particles: ti.template(), grid: ti.template(), pair_list: ti.template(), parity, a, fill: ti.template()
):
    """Find a's partners in its own and coarser levels; count and record them (fill=False) or write
    them into a's row (fill=True)."""
    room = record_room(pair_list, particles.n_live[None])
    xa = particles.x[parity, a]
    ra = particles.radius[a]
    la = particles.level[a]
    skin = grid.skin[None]
    found = 0
    for level in range(la + 1):
        if grid.population[level] > 0:
            centre = search_cell(grid, level, xa)
            hashed = grid.linear[level] == 0
            for k in range(27):
                bucket = bucket_of_cell(grid, level, centre + stencil_offset(k))
                duplicate = 0
                if hashed and bucket >= 0:
                    for k2 in range(k):  # a hashed level may map two cells to one bucket
                        if bucket == bucket_of_cell(grid, level, centre + stencil_offset(k2)):
                            duplicate = 1
                if bucket >= 0 and duplicate == 0:
                    for q in range(grid.bucket_start[bucket], grid.bucket_start[bucket + 1]):
                        # particles of different isolation cells never touch (kernels/particles.py)
                        if q != a and particles.level[q] == level and particles.cell[q] == particles.cell[a]:
                            d = xa - particles.x[parity, q]
                            reach = ra + particles.radius[q] + skin
                            if d.dot(d) < reach * reach:
                                if ti.static(fill):
                                    pair_list.partner[grid.row_start[a] + found] = q
                                elif found < room:
                                    pair_list.partner_id[a * room + found] = q
                                found += 1
    return found


@ti.kernel
def count_neighbors(particles: ti.template(), grid: ti.template(), pair_list: ti.template(), parity: ti.i32):
    """Own row lengths (finds in own and coarser levels) and the row offsets; total in ``total_entries``.

    The finds are also recorded, in find order, for :func:`fill_neighbors`
    (up to :func:`record_room` per row, in ``pair_list.partner_id``: the snapshot has
    copied it to ``old_partner_id`` and the carry-over rewrites it), so that
    the fill copies them instead of searching again (the search was half the
    rebuild's time at N = 64 000, benchmarks/results_settle.md).

    No atomics here: on Vulkan (Taichi 1.7.4) an atomic inside the search
    loop made the stores of the same task vanish.  The finds of smaller
    particles are credited to the bigger one by :func:`count_reverse_neighbors`.
    """
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            grid.reverse_count[i] = 0
            grid.reverse_cursor[i] = 0
            grid.own_count[i] = visit_candidates(particles, grid, pair_list, parity, i, False)
    row_offsets(particles, grid)


@ti.func
def row_offsets(particles: ti.template(), grid: ti.template()):
    """Row offsets: row_start[i + 1] = Σ_{k ≤ i} (own + reverse row lengths) (blocked scan)."""
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            grid.row_start[i + 1] = grid.own_count[i] + grid.reverse_count[i]
    grid.row_start[0] = 0
    inclusive_scan(grid.row_start, 1, n, grid.scan_block_sum)
    grid.total_entries[None] = grid.row_start[n]


@ti.kernel
def count_reverse_neighbors(particles: ti.template(), grid: ti.template(), pair_list: ti.template()):
    """After a fill of the own rows: count, for each particle, the smaller ones that found it (serial,
    deterministic), then recompute the row offsets with room for them.

    Serial on purpose: the parallel form with ``ti.atomic_add`` lost counts on
    Vulkan over lavapipe (in a fragment scene it kept 36 of 45 reverse
    entries, while cpu kept all).  Its one loop runs n × (own row) iterations, so on
    lavapipe (65 535 iterations per invocation, :mod:`scan`) a multi-level list
    of more than a few thousand particles would stop short: not yet met in a
    test, and a real GPU has no such limit (there this pass is slow, not wrong).
    """
    n = particles.n_live[None]
    ti.loop_config(serialize=True)
    for i in range(n):
        for s in range(grid.row_start[i], grid.row_start[i] + grid.own_count[i]):
            j = pair_list.partner[s]
            if particles.level[j] < particles.level[i]:
                grid.reverse_count[j] = grid.reverse_count[j] + 1
    row_offsets(particles, grid)


@ti.kernel
def fill_neighbors(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    parity: ti.i32,
    multilevel: ti.i32,
    recorded: ti.i32,
):
    """Write the rows, then (serially, deterministic) copy cross-level pairs into the bigger particle's row
    (serial for the reason given at :func:`count_reverse_neighbors`).

    ``recorded`` = 1: ``pair_list`` holds the finds of :func:`count_neighbors` (the
    list was not regrown since); a row that fitted its record room is copied
    from it, the others are searched again (the same finds in the same
    order either way)."""
    n = particles.n_live[None]
    room = record_room(pair_list, n)
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            if recorded == 1 and grid.own_count[i] <= room:
                for k in range(grid.own_count[i]):
                    pair_list.partner[grid.row_start[i] + k] = pair_list.partner_id[i * room + k]
            else:
                visit_candidates(particles, grid, pair_list, parity, i, True)
    ti.loop_config(serialize=True)
    for i in range(n * multilevel):
        for s in range(grid.row_start[i], grid.row_start[i] + grid.own_count[i]):
            j = pair_list.partner[s]
            if particles.level[j] < particles.level[i]:
                pair_list.partner[grid.row_start[j] + grid.own_count[j] + grid.reverse_cursor[j]] = i
                grid.reverse_cursor[j] = grid.reverse_cursor[j] + 1


@ti.kernel
def carry_over_history(particles: ti.template(), grid: ti.template(), pair_list: ti.template(), parity: ti.i32):
    """Give each new slot the history of the same (particle id, partner id) pair in the old list."""
    n = particles.n_live[None]
    for a in range(loop_end(n, particles.capacity)):
        if a < n:
            old = particles.old_slot[a]
            for s in range(grid.row_start[a], grid.row_start[a + 1]):
                pid = particles.id[pair_list.partner[s]]
                pair_list.partner_id[s] = pid
                pair_list.xi[s] = ti.Vector([0.0, 0.0, 0.0])
                pair_list.delta_prev[s] = 0.0
                pair_list.normal_force_prev[s] = 0.0
                pair_list.work[s] = 0.0
                pair_list.initial_overlap[s] = 0.0
                pair_list.tangential_force[s] = ti.Vector([0.0, 0.0, 0.0])
                if old < grid.old_n_live[None]:
                    for t in range(grid.old_row_start[old], grid.old_row_start[old + 1]):
                        if pair_list.old_partner_id[t] == pid:
                            pair_list.xi[s] = pair_list.old_xi[t]
                            pair_list.delta_prev[s] = pair_list.old_delta_prev[t]
                            pair_list.normal_force_prev[s] = pair_list.old_normal_force_prev[t]
                            pair_list.work[s] = pair_list.old_work[t]
                            pair_list.initial_overlap[s] = pair_list.old_initial_overlap[t]
                            if pair_list.old_initial_overlap[t] != 0.0:
                                pair_list.role[s] = (
                                    pair_list.role[s] | SIBLING_FLAG
                                )  # (no atomic |=: see count_neighbors)
            particles.x_build[a] = particles.x[parity, a]
    grid.built_n_live[None] = n


@ti.kernel
def set_initial_overlaps(
    pair_list: ti.template(),
    grid: ti.template(),
    slot: ti.types.ndarray(),
    partner_id: ti.types.ndarray(),
    value: ti.types.ndarray(),
    found: ti.types.ndarray(),
):
    """Write sibling δ0 ``value[k]`` [m] into the slot of row ``slot[k]`` whose partner has id ``partner_id[k]``.

    ``found[k]`` = 1 where the row holds that partner, else 0 (the record is
    then dropped by the caller).  Each (row, partner) appears once in the
    input (the host merges duplicates), so every slot is written at most
    once: deterministic without atomics.  The host passes each pair twice,
    once per row, with the same value, so both slots hold the same δ0.
    """
    for k in range(slot.shape[0]):
        found[k] = 0
        for s in range(grid.row_start[slot[k]], grid.row_start[slot[k] + 1]):
            if pair_list.partner_id[s] == partner_id[k]:
                pair_list.initial_overlap[s] = value[k]
                pair_list.role[s] = pair_list.role[s] | SIBLING_FLAG
                found[k] = 1


@ti.kernel
def shield_current_overlaps(
    particles: ti.template(), grid: ti.template(), pair_list: ti.template(), parity: ti.i32, flagged: ti.types.ndarray()
):
    """δ0 ← max(δ0, δ) for every overlapping pair with a particle flagged 1 in ``flagged`` (by slot).

    δ [m] is computed exactly as in :func:`pair_contacts.pair_contact_forces`
    (same expression on the same numbers), so a shielded pair has δ_eff = 0
    exactly.  Each row writes only its own slots, and the two rows of a pair
    compute the same δ: deterministic, both slots equal.
    """
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            xi = particles.x[parity, i]
            ri = particles.radius[i]
            for s in range(grid.row_start[i], grid.row_start[i + 1]):
                j = pair_list.partner[s]
                if flagged[i] == 1 or flagged[j] == 1:
                    d = xi - particles.x[parity, j]
                    reach = ri + particles.radius[j]
                    dist2 = d.dot(d)
                    if dist2 < reach * reach:
                        overlap = reach - ti.sqrt(dist2)
                        pair_list.initial_overlap[s] = ti.max(pair_list.initial_overlap[s], overlap)
                        pair_list.role[s] = pair_list.role[s] | SIBLING_FLAG
