"""Wall bodies and their surfaces (infinite planes now; meshes and spheres plug in later).

A *body* carries kinematics and a force accumulator; its *surfaces* are
attached to it and move with its displacement ``displacement`` (pure
translation: rotation of bodies is not modelled yet).

Kinematics (``kind``):

- ``FIXED``: never moves;
- ``PRESCRIBED``: moves with the constant velocity ``velocity``;
- ``RIGID``: mass ``mass``, moves under gravity and the sum of the contact
  forces the particles exert on it (velocity Verlet, like the particles),
  only along the axes where ``free_axes`` is 1 (e.g. (0, 0, 1): a drop weight
  guided along z).

Surfaces are kept per kind in small tables (planes: ``plane_point`` in the
body frame, i.e. the point when the displacement is zero, and the unit
``plane_normal`` pointing into the domain).  A wall index w (0 ≤ w <
``n_walls``) numbers every surface of every kind; ``wall_kind`` tells which
table it lives in, so a triangle-mesh or sphere surface is a new kind, a new
contact function in :mod:`wall_contacts` and a new table here, while the
per-(particle, wall) history, the force reduction onto the bodies and the
body integration stay as they are.

A plane may have *one body per isolation cell* (``wall_per_cell``): the
drop weights of a campaign of independent tests side by side, each cell's
striker a rigid body of its own.  The wall is one entry (one history column
per particle), and particle i meets it on body ``wall_body + cell[i]``.
"""

import taichi as ti

from .field_group import FieldGroup, real_type

FIXED, PRESCRIBED, RIGID = 0, 1, 2
KINEMATICS = {"fixed": FIXED, "prescribed": PRESCRIBED, "rigid": RIGID}
PLANE = 0


class WallSet:
    def __init__(self, max_walls: int, max_bodies: int):
        self.max_walls = int(max_walls)
        self.max_bodies = int(max_bodies)
        real = real_type()
        g = self.group = FieldGroup()
        W, B = self.max_walls, self.max_bodies
        g.scalar(self, "wall_kind", ti.i32, W)
        g.scalar(self, "wall_body", ti.i32, W)
        # 1: the wall has one body per isolation cell (kernels/particles.py), consecutive from
        # wall_body: particle i meets the copy of the surface on body wall_body + cell[i]
        g.scalar(self, "wall_per_cell", ti.i32, W)
        g.scalar(self, "wall_material", ti.i32, W)
        g.vector(self, "plane_point", real, W)
        g.vector(self, "plane_normal", real, W)
        g.scalar(self, "body_kind", ti.i32, B)
        g.scalar(self, "body_mass", real, B)
        g.vector(self, "body_free_axes", real, B)
        g.vector(self, "displacement", real, B)
        g.vector(self, "velocity", real, B)  # full step
        g.vector(self, "velocity_half", real, B)  # half step: what the contacts see
        g.vector(self, "force", real, B)  # sum of the contact forces on the body [N]
        g.scalar(self, "n_walls", ti.i32, ())
        g.scalar(self, "n_bodies", ti.i32, ())
        g.finalize()

    names = (
        "wall_kind",
        "wall_body",
        "wall_per_cell",
        "wall_material",
        "plane_point",
        "plane_normal",
        "body_kind",
        "body_mass",
        "body_free_axes",
        "displacement",
        "velocity",
        "velocity_half",
        "force",
    )


@ti.func
def body_of_contact(walls: ti.template(), particles: ti.template(), w, i):
    """The body whose copy of wall w particle i meets: its own cell's for a per-cell wall."""
    return walls.wall_body[w] + walls.wall_per_cell[w] * particles.cell[i]


@ti.func
def body_acceleration(walls: ti.template(), control: ti.template(), b):
    """a = (F/M + g) on the free axes of a rigid body [m/s²]."""
    return (walls.force[b] / walls.body_mass[b] + control.gravity[None]) * walls.body_free_axes[b]


@ti.func
def advance_bodies_to_half_step(walls: ti.template(), control: ti.template(), enabled):
    """Kick (half step) and drift every moving body, if ``enabled`` (serial: a handful of bodies)."""
    dt = control.dt[None]
    ti.loop_config(serialize=True)
    for b in range(walls.n_bodies[None] * enabled):
        if walls.body_kind[b] == RIGID:
            walls.velocity_half[b] = walls.velocity[b] + 0.5 * dt * body_acceleration(walls, control, b)
        else:
            walls.velocity_half[b] = walls.velocity[b]
        if walls.body_kind[b] != FIXED:
            walls.displacement[b] += dt * walls.velocity_half[b]


@ti.func
def finish_bodies_kick(walls: ti.template(), control: ti.template(), enabled):
    """Second half kick of the rigid bodies with the new contact forces, if ``enabled``."""
    dt = control.dt[None]
    ti.loop_config(serialize=True)
    for b in range(walls.n_bodies[None] * enabled):
        if walls.body_kind[b] == RIGID:
            walls.velocity[b] = walls.velocity_half[b] + 0.5 * dt * body_acceleration(walls, control, b)


@ti.kernel
def set_half_step_velocities_of_bodies(walls: ti.template()):
    for b in range(walls.n_bodies[None]):
        walls.velocity_half[b] = walls.velocity[b]
