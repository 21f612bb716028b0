"""The two kernels one time step is made of.

A step of velocity Verlet is: kick + drift, (neighbour rebuild if stale),
forces, kick.  To launch few kernels (each launch and each parallel loop
costs tens of µs on the CPU backend, comparable to the whole step of a
few thousand particles), :func:`compute_forces_and_advance` fuses the
force evaluation and the second kick of step k with the first kick and the
drift of step k+1, reading positions and half-step velocities from parity
slot p and writing slot 1 − p.  ``Simulation.step(n)`` therefore launches
:func:`begin_step` once and :func:`compute_forces_and_advance` n times (the
last with ``mode = FINISH``), checking the rebuild flag between launches.

``mode``: SETUP forces only (no history update, no kick: the initial force
of velocity Verlet, like LAMMPS' ``setup``); FINISH forces + second kick;
CONTINUE forces + second kick + the next step's kick and drift.
"""

import taichi as ti

from .bodies import advance_bodies_to_half_step, finish_bodies_kick
from .integrate import finish_kick, kick_and_drift
from .pair_contacts import pair_contact_forces
from .run_control import record_event
from .wall_contacts import sum_wall_forces_on_bodies, wall_contact_forces

SETUP, FINISH, CONTINUE = 0, 1, 2


@ti.kernel
def begin_step(P: ti.template(), S: ti.template(), C: ti.template(), parity: ti.i32, step: ti.i32):
    """First half kick and drift of step ``step`` (bodies, then particles)."""
    advance_bodies_to_half_step(S, C, 1)
    for i in range(P.n_live[None]):
        kick_and_drift(P, C, i, parity, step)


@ti.kernel
def compute_forces_and_advance(P: ti.template(), G: ti.template(), L: ti.template(), S: ti.template(),
                               H: ti.template(), T: ti.template(), C: ti.template(), parity: ti.i32,
                               step: ti.i32, mode: ti.i32, has_rigid_bodies: ti.template(), M: ti.template()):
    """Contact forces at parity slot ``parity`` of step ``step``, then the kicks ``mode`` asks for."""
    update_history = ti.select(mode == SETUP, 0, 1)
    for i in range(P.n_live[None]):
        f_pair, t_pair, ratio_pair, work_pair = pair_contact_forces(P, G, L, T, C, i, parity, update_history)
        f_wall, t_wall, ratio_wall, work_wall = wall_contact_forces(P, S, H, T, C, i, parity, update_history, M)
        P.force[i] = f_pair + f_wall
        P.torque[i] = t_pair + t_wall
        P.normal_work_loading[i] += work_pair + work_wall
        ratio = ti.max(ratio_pair, ratio_wall)
        P.max_overlap_ratio[i] = ratio
        if ratio > C.max_overlap_fraction[None]:
            record_event(C, P.overlap_step, i, step)
        if mode != SETUP:
            finish_kick(P, C, i, parity)
        if mode == CONTINUE:
            kick_and_drift(P, C, i, parity, step + 1)
    if ti.static(has_rigid_bodies):
        sum_wall_forces_on_bodies(P, S, H)
    finish_bodies_kick(S, C, ti.select(mode != SETUP, 1, 0))
    advance_bodies_to_half_step(S, C, ti.select(mode == CONTINUE, 1, 0))
