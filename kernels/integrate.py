"""Velocity-Verlet integration of the spheres (LIGGGHTS/LAMMPS ``fix nve/sphere``).

Per step: v_half = v + dt/2 a(t), x(t+dt) = x + dt v_half (the drift, with
the same for ω); forces at x(t+dt) with the half-step velocities; then
v(t+dt) = v_half + dt/2 a(t+dt).  a = F/m + g, α = τ/I (solid sphere,
I = 0.4 m r²).  ``force`` holds the sum of the contact forces (no gravity).
The drift writes the other parity slot of ``x``, ``vh``, ``wh`` (see
:mod:`kernels.step`), and checks the new state: the Verlet-list criterion
(moved more than skin/2 since the build), finite values and the domain.
"""

import taichi as ti

from .run_control import record_event


@ti.func
def kick_and_drift(P: ti.template(), C: ti.template(), i, parity, step):
    """Half kick from the full-step velocity, then drift; writes parity 1 − ``parity``."""
    dt = C.dt[None]
    vh = P.v[i] + 0.5 * dt * (P.force[i] / P.mass[i] + C.gravity[None])
    wh = P.w[i] + 0.5 * dt * P.torque[i] / P.inertia[i]
    x = P.x[parity, i] + dt * vh
    nxt = 1 - parity
    P.vh[nxt, i] = vh
    P.wh[nxt, i] = wh
    P.x[nxt, i] = x
    moved = x - P.x_build[i]
    if moved.dot(moved) > C.half_skin_squared[None]:
        C.rebuild_needed[None] = 1
    check = x.sum() + vh.sum() + wh.sum()
    if not (ti.abs(check) < 1e30):  # NaN or inf in position or velocity
        record_event(C, P.nonfinite_step, i, step)
    if C.use_domain[None] == 1:
        if any(x < C.domain_lower[None]) or any(x > C.domain_upper[None]):
            record_event(C, P.outside_step, i, step)


@ti.func
def finish_kick(P: ti.template(), C: ti.template(), i, parity):
    """Second half kick with the new force: v(t+dt) = v_half + dt/2 a(t+dt)."""
    dt = C.dt[None]
    P.v[i] = P.vh[parity, i] + 0.5 * dt * (P.force[i] / P.mass[i] + C.gravity[None])
    P.w[i] = P.wh[parity, i] + 0.5 * dt * P.torque[i] / P.inertia[i]


@ti.kernel
def set_half_step_velocities(P: ti.template(), parity: ti.i32):
    """Before a force evaluation at a synchronised state: v_half := v (set-up)."""
    for i in range(P.n_live[None]):
        P.vh[parity, i] = P.v[i]
        P.wh[parity, i] = P.w[i]
