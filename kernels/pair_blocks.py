"""Which side of a particle pair evaluates its contact: blocks of slots evaluated serially.

The neighbour list is full (every pair in both rows, :mod:`neighbors`).
Evaluating each pair from both sides needs no float atomics but does the
contact arithmetic twice.  Here the slots ``0 .. n−1`` are cut into blocks
of B consecutive slots (block b holds slots b B .. b B + B − 1; slots are
sorted by grid cell in brick order, :mod:`neighbors`, so a block is a
compact piece of the packing).  The
fused step (:mod:`kernels.step`) runs the blocks in parallel and the rows of
one block one after the other, in slot order.  A pair (i, j) is evaluated

- **once** when i and j are in the same block: by the row of the smaller
  slot, which adds the reaction to the partner's ``particles.pair_reaction``; the
  partner's row comes later in the same serial block and starts from it;
- **twice** otherwise, by both rows, each for itself, as in the full-list
  scheme.

The slot roles (``pair_list.role``) are set at every neighbour rebuild: ``OWNER``
evaluates and scatters, ``SKIP`` leaves the pair to its owner slot,
``BOTH`` evaluates for its own particle only.  Each row lists the slots it
evaluates first (up to ``grid.evaluated_end``), so a skipped slot costs the
step nothing.

**No races, no atomics on floats, the same result for any thread count.**
A block writes reaction sums of its own slots only, and its rows run
serially, so every sum is formed in one fixed order: the result depends on
B (the grouping of the sums), not on the number of threads or on which
thread runs a block.  Every particle reads its sum after all contributions
(they come from earlier rows of its block).  The flag ``particles.has_pair_reaction``
says whether a sum holds anything: the first contribution is written, later
ones added, and the particle clears the flag when it reads the sum, so every
flag is 0 between launches and a sum is never zeroed (the memory traffic of
the step matters at N = 64 000, see benchmarks/results_settle.md).

The two sides of a pair compute exactly negated forces (the argument at
:mod:`pair_contacts`), so the reaction the owner adds is the force the
partner's own evaluation would give and Newton's third law holds exactly;
only the order of the sums differs from a full-list evaluation (last-digit
differences).  A skipped slot's history is not updated in the step;
:func:`mirror_pair_history` copies the owner's into it (ξ and F_t negated)
before the host looks (``Simulation._raise_on_events``, after every stepping
call) and before a rebuild, so that outside the step both slots of a pair
carry the same history, as before.

**Block size.**  B = ⌈n / K⌉ for ``Simulation(pair_blocks=K)``.  K = 16 on
the CPU: at the settle benchmark's N = 64 000 this evaluates 0.565 contacts
per list entry in the dense phase and 0.543 in the early one with the brick
cell order (0.619 and 0.576 with row-by-row order; 1 for the full list, 0.5
the least possible); smaller K evaluates fewer twice but gives the threads
fewer blocks to share.  K = 0 gives B = 1: every pair is evaluated
twice, all particles in parallel: the scheme for GPUs.
"""

import taichi as ti

from .schedule import loop_end

SKIP, OWNER, BOTH = 0, 1, 2
ROLE_MASK = 3  # pair_list.role & ROLE_MASK is the role; the bit above it:
SIBLING_FLAG = 4  # the slot may hold a sibling δ0 (pair_list.initial_overlap ≠ 0): set wherever one is written
#                   (carry-over, set_initial_overlaps, shield_current_overlaps, Simulation.load_state),
#                   cleared by the rebuild; the step reads δ0 of flagged slots only (one array less
#                   streamed per step: ordinary packings have none)
DEFAULT_CPU_BLOCKS = 16
# The blocks differ in cost (contacts per particle), and Taichi 1.7.4's CPU range-for gives
# each thread one contiguous share of the iterations (below ~1024 iterations all to one thread;
# measured, with or without loop_config(block_dim)).  So the step runs BLOCK_WORKERS workers, each
# ITERATIONS_PER_WORKER iterations long of which the first works, claiming blocks from an atomic
# counter until none is left: dynamic load balance for up to BLOCK_WORKERS threads.  Which worker
# takes a block does not change any result (the blocks are independent).
BLOCK_WORKERS = 16
ITERATIONS_PER_WORKER = 512


@ti.func
def block_size(grid: ti.template(), n):
    """B: slots per block for n live particles (1 when ``pair_blocks`` is 0)."""
    blocks = grid.pair_blocks[None]
    size = 1
    if blocks > 0:
        size = ti.max(1, (n + blocks - 1) // blocks)
    return size


@ti.func
def block_count(n, size):
    """Number of blocks of ``size`` slots that hold n slots."""
    return (n + size - 1) // size


@ti.func
def pair_role(i, j, size):
    """Role of the slot of row i whose partner is j (module docstring)."""
    role = BOTH
    if i // size == j // size:
        role = ti.select(i < j, OWNER, SKIP)
    return role


@ti.kernel
def order_rows_by_role(particles: ti.template(), grid: ti.template(), pair_list: ti.template()):
    """After the list fill, before the history carry-over: the role of every slot, and in every row
    the partners i evaluates (``OWNER``, ``BOTH``) first, then the skipped ones, each group in find
    order; ``grid.evaluated_end[i]`` ends the first group (the step loops over it only: a skipped slot
    costs no load and no unpredictable branch).  ``pair_list.partner_id`` is the scratch (the carry-over
    rewrites it from ``partner``)."""
    n = particles.n_live[None]
    size = block_size(grid, n)
    grid.pair_block_size[None] = size
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            start = grid.row_start[i]
            end = grid.row_start[i + 1]
            k = start
            for s in range(start, end):
                j = pair_list.partner[s]
                role = pair_role(i, j, size)
                if role != SKIP:
                    pair_list.partner_id[k] = j
                    pair_list.role[k] = role
                    k += 1
            grid.evaluated_end[i] = k
            for s in range(start, end):
                j = pair_list.partner[s]
                if pair_role(i, j, size) == SKIP:
                    pair_list.partner_id[k] = j
                    pair_list.role[k] = SKIP
                    k += 1
            for s in range(start, end):
                pair_list.partner[s] = pair_list.partner_id[s]


@ti.kernel
def link_mirror_slots(particles: ti.template(), grid: ti.template(), pair_list: ti.template()):
    """After the carry-over: for every ``OWNER`` slot, the slot of the same pair in the partner's row
    (among that row's skipped slots); −1 elsewhere."""
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            for s in range(grid.row_start[i], grid.evaluated_end[i]):
                mirror = -1
                if pair_list.role[s] & ROLE_MASK == OWNER:
                    j = pair_list.partner[s]
                    for t in range(grid.evaluated_end[j], grid.row_start[j + 1]):
                        if pair_list.partner[t] == i:
                            mirror = t
                pair_list.mirror[s] = mirror
            for s in range(grid.evaluated_end[i], grid.row_start[i + 1]):
                pair_list.mirror[s] = -1


@ti.kernel
def mirror_pair_history(grid: ti.template(), pair_list: ti.template()):
    """Copy each owner slot's history into the skipped slot of the same pair (ξ, F_t negated: the
    partner's view), so that both slots agree outside the step."""
    entries = grid.row_start[grid.built_n_live[None]]
    for s in range(loop_end(entries, pair_list.list_capacity)):
        t = -1
        if s < entries:
            t = pair_list.mirror[s]
        if t >= 0:  # (an owner slot: link_mirror_slots)
            pair_list.xi[t] = -pair_list.xi[s]
            pair_list.tangential_force[t] = -pair_list.tangential_force[s]
            pair_list.delta_prev[t] = pair_list.delta_prev[s]
            pair_list.normal_force_prev[t] = pair_list.normal_force_prev[s]
            pair_list.work[t] = pair_list.work[s]
            pair_list.initial_overlap[t] = pair_list.initial_overlap[s]
