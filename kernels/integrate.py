"""Velocity-Verlet integration of the spheres (LIGGGHTS/LAMMPS ``fix nve/sphere``).

Per step: v_half = v + dt/2 a(t), x(t+dt) = x + dt v_half (the drift, with
the same for ω); forces at x(t+dt) with the half-step velocities; then
v(t+dt) = v_half + dt/2 a(t+dt).  a = F/m + g, α = τ/I (solid sphere,
I = 0.4 m r²).  ``force`` holds the sum of the contact forces (no gravity).
The drift writes the other parity slot of ``x``, ``vh``, ``wh`` (see
:mod:`kernels.step`), and checks the new state: the Verlet-list criterion
(moved more than skin/2 since the build), finite values and the domain.

Inside the fused step (``mode = CONTINUE``) the force, torque and full-step
velocities of step k stay in registers between the two kicks
(:func:`finished_velocities`, :func:`kick_and_drift_from`): nothing reads
them before the step that stores them again, and not storing them saves a
third of the step's memory writes.  ``v``, ``w``, ``force``, ``torque`` are
therefore current only after a step with ``mode = FINISH`` (the last of
every ``Simulation.step(n)``) or ``SETUP``.
"""

import taichi as ti

from .run_control import record_event
from .schedule import loop_end


@ti.func
def kick_and_drift(particles: ti.template(), control: ti.template(), i, parity, step):
    """Half kick from the full-step velocity, then drift; writes parity 1 − ``parity``."""
    kick_and_drift_from(
        particles, control, i, parity, step, particles.v[i], particles.w[i], particles.force[i], particles.torque[i]
    )


@ti.func
def kick_and_drift_from(particles: ti.template(), control: ti.template(), i, parity, step, v, w, force, torque):
    """:func:`kick_and_drift` with the full-step velocities ``v``, ``w`` and the contact ``force``,
    ``torque`` given (in registers: the fused step does not store them between its two kicks)."""
    dt = control.dt[None]
    vh = v + 0.5 * dt * (force / particles.mass[i] + control.gravity[None])
    wh = w + 0.5 * dt * torque / particles.inertia[i]
    x = particles.x[parity, i] + dt * vh
    nxt = 1 - parity
    particles.vh[nxt, i] = vh
    particles.wh[nxt, i] = wh
    particles.x[nxt, i] = x
    moved = x - particles.x_build[i]
    if moved.dot(moved) > control.half_skin_squared[None]:
        control.rebuild_needed[None] = 1
    check = x.sum() + vh.sum() + wh.sum()
    if not (ti.abs(check) < 1e30):  # NaN or inf in position or velocity
        record_event(control, particles.nonfinite_step, i, step)
    if control.use_domain[None] == 1:
        if any(x < control.domain_lower[None]) or any(x > control.domain_upper[None]):
            record_event(control, particles.outside_step, i, step)


@ti.func
def finished_velocities(particles: ti.template(), control: ti.template(), i, parity, force, torque):
    """Second half kick with the new ``force``, ``torque``: returns v(t+dt) = v_half + dt/2 a(t+dt) and ω(t+dt)."""
    dt = control.dt[None]
    v = particles.vh[parity, i] + 0.5 * dt * (force / particles.mass[i] + control.gravity[None])
    w = particles.wh[parity, i] + 0.5 * dt * torque / particles.inertia[i]
    return v, w


@ti.func
def finish_kick(particles: ti.template(), control: ti.template(), i, parity):
    """Second half kick with the stored force: v(t+dt) = v_half + dt/2 a(t+dt)."""
    v, w = finished_velocities(particles, control, i, parity, particles.force[i], particles.torque[i])
    particles.v[i] = v
    particles.w[i] = w


@ti.kernel
def finish_kicks(particles: ti.template(), control: ti.template(), parity: ti.i32):
    """:func:`finish_kick` of every particle: v, ω of the step whose forces were just stored (the host
    stops a run of fused steps after one whose check called it, see ``Simulation._advance``)."""
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            finish_kick(particles, control, i, parity)


@ti.kernel
def set_half_step_velocities(particles: ti.template(), parity: ti.i32):
    """Before a force evaluation at a synchronised state: v_half := v (set-up)."""
    n = particles.n_live[None]
    for i in range(loop_end(n, particles.capacity)):
        if i < n:
            particles.vh[parity, i] = particles.v[i]
            particles.wh[parity, i] = particles.w[i]
