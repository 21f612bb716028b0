"""Scalars every step kernel reads (time step, gravity, skin) and the flags it raises.

Flags are written by kernels and read by the host only every few hundred
steps (stability) or once per step (the rebuild flag: reading one int costs
about 10 µs on the CPU backend, less than launching the gated rebuild tasks
every step would).  Where several particles raise a flag, the lowest step
and particle id win (``atomic_min`` on integers, so the report is
deterministic).
"""

import taichi as ti

from .field_group import FieldGroup, real_type

NO_EVENT = 2147483647  # "no step/id recorded" for atomic_min flags


@ti.data_oriented
class RunControl:
    def __init__(self):
        real = real_type()
        g = self.group = FieldGroup()
        g.scalar(self, "dt", real, ())
        g.vector(self, "gravity", real, ())
        g.scalar(self, "half_skin_squared", real, ())    # (skin/2)²: rebuild criterion
        g.scalar(self, "max_overlap_fraction", real, ())  # instability: δ > fraction · r_min
        g.scalar(self, "clip_normal_force", ti.i32, ())  # 1: F_n = max(F_n, 0)
        g.scalar(self, "rebuild_needed", ti.i32, ())
        g.scalar(self, "use_domain", ti.i32, ())
        g.vector(self, "domain_lower", real, ())
        g.vector(self, "domain_upper", real, ())
        for event in ("overlap", "nonfinite", "outside"):
            g.scalar(self, event + "_step", ti.i32, ())
            g.scalar(self, event + "_id", ti.i32, ())
        g.finalize()
        self.clear_events()

    def initialise(self):
        self.clear_events()

    def clear_events(self):
        for event in ("overlap", "nonfinite", "outside"):
            getattr(self, event + "_step")[None] = NO_EVENT
            getattr(self, event + "_id")[None] = NO_EVENT


@ti.func
def record_event(step_field: ti.template(), id_field: ti.template(), step, particle_id):
    """Remember the earliest step and the lowest particle id of an event (deterministic)."""
    ti.atomic_min(step_field[None], step)
    ti.atomic_min(id_field[None], particle_id)
