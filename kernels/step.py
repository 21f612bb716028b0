"""The kernels a time step is made of.

A step of velocity Verlet is: kick + drift, (neighbour rebuild if stale),
forces, kick.  To launch few kernels (each launch and each parallel loop
costs tens of µs on the CPU backend, comparable to the whole step of a
few thousand particles), :func:`compute_forces_and_advance` fuses the
force evaluation and the second kick of step k with the first kick and the
drift of step k+1, reading positions and half-step velocities from parity
slot p and writing slot 1 − p.  ``Simulation.step(n)`` therefore launches
:func:`begin_step` once and :func:`compute_forces_and_advance` n times (the
last with ``mode = FINISH``), checking the rebuild flag between launches;
for small systems on the CPU it launches :func:`advance_serially`
instead, which runs the same steps several per launch on one thread.

``mode``: SETUP forces only (no history update, no kick: the initial force
of velocity Verlet, like LAMMPS' ``setup``); FINISH forces + second kick;
CONTINUE forces + second kick + the next step's kick and drift.  Only
SETUP and FINISH store ``force``, ``torque``, ``max_overlap_ratio``, the
pairs' F_t (``pair_list.tangential_force``) and (FINISH) ``v``, ``w``; CONTINUE keeps them in registers (nothing reads them
before the next FINISH), see :mod:`kernels.integrate`; with breakage on,
force, torque and the ratio are stored in every step (``has_breakage``).

The particle loop visits the slots in blocks whose rows run serially, so
that a pair inside a block is evaluated once (:mod:`kernels.pair_blocks`).
"""

import taichi as ti

from .bodies import advance_bodies_to_half_step, finish_bodies_kick
from .breakage import check_in_step
from .integrate import finished_velocities, kick_and_drift, kick_and_drift_from
from .pair_blocks import BLOCK_WORKERS, ITERATIONS_PER_WORKER, block_count
from .pair_contacts import pair_contact_forces
from .run_control import record_event
from .schedule import constant_end, iteration_count, slot_of_iteration
from .wall_contacts import sum_wall_forces_on_bodies, wall_contact_forces

SETUP, FINISH, CONTINUE = 0, 1, 2


class _NoBreakage:
    """Stands for the breakage tables when ``has_breakage`` is False (never read)."""


NO_BREAKAGE = _NoBreakage()


@ti.kernel
def begin_step(particles: ti.template(), walls: ti.template(), control: ti.template(), parity: ti.i32, step: ti.i32):
    """First half kick and drift of step ``step`` (bodies, then particles).

    Reads ``control`` (dt, gravity, skin, domain), the bodies of ``walls`` and the particles'
    v, ω, force, torque and parity slot ``parity``; writes the bodies' half-step velocity and
    displacement, the particles' slot 1 − ``parity`` (x, v_half, ω_half) and the rebuild and
    event flags.
    """
    advance_bodies_to_half_step(walls, control, 1)
    n = particles.n_live[None]
    for k in range(iteration_count(n, particles.capacity)):
        i = slot_of_iteration(k, n, particles.capacity)  # balanced order on the CPU (kernels/schedule.py)
        if i < n:
            kick_and_drift(particles, control, i, parity, step)


@ti.func
def accumulate_normal_work(particles: ti.template(), i, work):
    """Add a step's normal work [J] (its compliance share, signed: kernels/contact_response.py) to
    particle i's running sum ``normal_work_net``; its loading work ``normal_work_loading`` is the
    largest value of that sum since the last event end (the energy absorbed by the peak of the
    loading: stored and dissipated).  With no event open (W = 0) the sum is kept ≥ 0, so that
    the unloading after an event's end does not eat into the next event's loading."""
    loading = particles.normal_work_loading[i]
    net = particles.normal_work_net[i] + work
    if loading == 0.0:
        net = ti.max(net, 0.0)
    particles.normal_work_net[i] = net
    if net > loading:
        particles.normal_work_loading[i] = net


@ti.func
def step_iterations(n, size, capacity: ti.template()):
    """Iterations of the particle loop of :func:`compute_forces_and_advance` for blocks of ``size``
    slots: one per slot (balanced order), or the block claimers (:func:`claims_blocks`); on GPU
    backends a constant that covers both (:func:`kernels.schedule.loop_end`)."""
    if ti.static(constant_end(capacity)):
        return ti.static(max(capacity, BLOCK_WORKERS))
    else:
        return ti.select(size == 1, iteration_count(n, capacity), BLOCK_WORKERS * ITERATIONS_PER_WORKER)


@ti.func
def claims_blocks(k, capacity: ti.template()):
    """Whether iteration ``k`` of :func:`step_iterations` is one of the BLOCK_WORKERS block claimers:
    every ITERATIONS_PER_WORKER-th on the CPU (one in each thread's contiguous share of the loop),
    the first BLOCK_WORKERS on GPU backends (each iteration is a thread of its own there)."""
    if ti.static(constant_end(capacity)):
        return k < BLOCK_WORKERS
    else:
        return k % ITERATIONS_PER_WORKER == 0


@ti.func
def particle_step(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    walls: ti.template(),
    wall_history: ti.template(),
    contact_table: ti.template(),
    control: ti.template(),
    i,
    parity,
    step,
    mode,
    update_history,
    surfaces: ti.template(),
    has_breakage: ti.template(),
    breakage_parameters: ti.template(),
    breakage_state: ti.template(),
):
    """Particle i's part of :func:`compute_forces_and_advance`: its contacts, then its kicks."""
    # store force and torque and the pairs' F_t (else they stay in registers, see
    # kernels/integrate.py); with breakage in every step, so that the host can stop after any
    # step (it then recomputes v, ω from them with integrate.finish_kicks, the same arithmetic)
    keep = 1
    if ti.static(not has_breakage):
        keep = ti.select(mode == CONTINUE, 0, 1)
    f_pair, t_pair, ratio_pair, work_pair, fn_pair = pair_contact_forces(
        particles, grid, pair_list, contact_table, control, i, parity, update_history, keep
    )
    f_wall, t_wall, ratio_wall, work_wall, fn_total = wall_contact_forces(
        particles, walls, wall_history, contact_table, control, i, parity, update_history, surfaces, fn_pair
    )
    force = f_pair + f_wall
    torque = t_pair + t_wall
    work = work_pair + work_wall
    if work != 0.0:  # most particles do no work in a step: skip the read-modify-write
        accumulate_normal_work(particles, i, work)
    ratio = ti.max(ratio_pair, ratio_wall)
    if ratio > control.max_overlap_fraction[None]:
        record_event(control, particles.overlap_step, i, step)
    if keep == 1:
        particles.force[i] = force
        particles.torque[i] = torque
        particles.max_overlap_ratio[i] = ratio
    if mode != SETUP:
        if ti.static(has_breakage):
            check_in_step(particles, breakage_parameters, breakage_state, i, particles.normal_work_loading[i], fn_total)
        v, w = finished_velocities(particles, control, i, parity, force, torque)
        if mode == FINISH:
            particles.v[i] = v
            particles.w[i] = w
        if mode == CONTINUE:
            kick_and_drift_from(particles, control, i, parity, step + 1, v, w, force, torque)


@ti.func
def forces_and_advance(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    walls: ti.template(),
    wall_history: ti.template(),
    contact_table: ti.template(),
    control: ti.template(),
    parity,
    step,
    mode,
    has_rigid_bodies: ti.template(),
    surfaces: ti.template(),
    has_breakage: ti.template(),
    breakage_parameters: ti.template(),
    breakage_state: ti.template(),
):
    """The work of :func:`compute_forces_and_advance`: called at a kernel's top level its loops run
    in parallel; inside :func:`advance_serially`'s step loop they run on one thread."""
    update_history = ti.select(mode == SETUP, 0, 1)
    n = particles.n_live[None]
    size = ti.max(1, grid.pair_block_size[None])
    # Blocks of slots whose rows run serially (kernels/pair_blocks.py).  Blocks of one slot
    # (pair_blocks = 0, GPUs): one iteration per slot, in the balanced order (kernels/schedule.py).
    # Else BLOCK_WORKERS workers claim blocks from a counter (load balance: the blocks' costs differ).
    # One call of particle_step: the kernel is compiled once, not once per scheme.
    # On GPU backends the loop runs to a constant end that covers both schemes (kernels/schedule.py).
    count = block_count(n, size)
    grid.next_block[None] = 0
    for k in range(step_iterations(n, size, particles.capacity)):
        block = count  # (no block)
        if size == 1:
            block = slot_of_iteration(k, n, particles.capacity)  # ≥ n for the padding iterations
        elif claims_blocks(k, particles.capacity):
            block = ti.atomic_add(grid.next_block[None], 1)
        while block < count:
            for i in range(block * size, ti.min(block * size + size, n)):
                particle_step(
                    particles,
                    grid,
                    pair_list,
                    walls,
                    wall_history,
                    contact_table,
                    control,
                    i,
                    parity,
                    step,
                    mode,
                    update_history,
                    surfaces,
                    has_breakage,
                    breakage_parameters,
                    breakage_state,
                )
            block = count
            if size > 1:
                block = ti.atomic_add(grid.next_block[None], 1)
    if ti.static(has_rigid_bodies):
        sum_wall_forces_on_bodies(particles, walls, wall_history)
    finish_bodies_kick(walls, control, ti.select(mode != SETUP, 1, 0))
    advance = ti.select(mode == CONTINUE, 1, 0)
    if ti.static(has_breakage):
        advance *= 1 - breakage_state.action[None]
    advance_bodies_to_half_step(walls, control, advance)


@ti.kernel
def compute_forces_and_advance(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    walls: ti.template(),
    wall_history: ti.template(),
    contact_table: ti.template(),
    control: ti.template(),
    parity: ti.i32,
    step: ti.i32,
    mode: ti.i32,
    has_rigid_bodies: ti.template(),
    surfaces: ti.template(),
    has_breakage: ti.template(),
    breakage_parameters: ti.template(),
    breakage_state: ti.template(),
):
    """Contact forces at parity slot ``parity`` of step ``step``, then the kicks ``mode`` asks for.

    ``has_breakage``: check every particle's stressing event after its forces
    (:func:`kernels.breakage.check_in_step`, parameters ``breakage_parameters``, state
    ``breakage_state``); then force and torque are stored in every mode, and the bodies
    are not advanced when the check raised ``breakage_state.action``, so the host can stop
    at this step (``Simulation._advance``: it recomputes v, ω with
    :func:`kernels.integrate.finish_kicks`).

    Reads every container; writes the particles' loading work, slot 1 − ``parity`` (CONTINUE)
    and, where the mode stores them (module docstring), force, torque, v, ω; the pair and wall
    histories (``pair_list``, ``wall_history``); the bodies' forces and velocities (``walls``);
    the event flags (``control``) and, with breakage, ``breakage_state``.
    """
    forces_and_advance(
        particles,
        grid,
        pair_list,
        walls,
        wall_history,
        contact_table,
        control,
        parity,
        step,
        mode,
        has_rigid_bodies,
        surfaces,
        has_breakage,
        breakage_parameters,
        breakage_state,
    )


@ti.kernel
def advance_serially(
    particles: ti.template(),
    grid: ti.template(),
    pair_list: ti.template(),
    walls: ti.template(),
    wall_history: ti.template(),
    contact_table: ti.template(),
    control: ti.template(),
    parity: ti.i32,
    first_step: ti.i32,
    remaining: ti.i32,
    limit: ti.i32,
    final_mode: ti.i32,
    has_rigid_bodies: ti.template(),
    surfaces: ti.template(),
    has_breakage: ti.template(),
    breakage_parameters: ti.template(),
    breakage_state: ti.template(),
):
    """Up to ``limit`` of the ``remaining`` steps of a ``Simulation.step`` call in one launch, on one
    thread: for small systems, where a launch of :func:`compute_forces_and_advance` per step costs
    more than the step itself.

    Step ``first_step + k`` is :func:`forces_and_advance` at the parity slot the host loop would
    use, in mode CONTINUE, ``final_mode`` for the last of ``remaining`` (FINISH; SETUP with
    ``remaining = 1`` for a set-up's force evaluation, so that a small system compiles one step
    kernel, not two): the same arithmetic on the same
    numbers as one launch per step (the loops' bodies are independent per particle, and the sums
    over particles run in a fixed order either way).  The launch ends early where the host loop
    does something between two launches: after a step that raised the rebuild flag (the host
    rebuilds the list) or, with breakage, ``breakage_state.action`` (the host stops there).
    Writes ``control.steps_taken`` (steps done) and ``control.parity_now`` (the parity slot the
    next step reads).
    """
    ti.loop_config(serialize=True)
    for _ in range(1):
        k = 0
        p = parity
        going = 1
        while going == 1:
            last = k == remaining - 1
            mode = CONTINUE
            if last:
                mode = final_mode
            forces_and_advance(
                particles,
                grid,
                pair_list,
                walls,
                wall_history,
                contact_table,
                control,
                p,
                first_step + k,
                mode,
                has_rigid_bodies,
                surfaces,
                has_breakage,
                breakage_parameters,
                breakage_state,
            )
            k += 1
            stop = last
            if ti.static(has_breakage):
                if not last and breakage_state.action[None] != 0:
                    stop = True
            if not stop:
                p ^= 1
                if control.rebuild_needed[None] != 0 or k == limit:
                    stop = True
            if stop:
                going = 0
        control.steps_taken[None] = k
        control.parity_now[None] = p
