"""Scalars every step kernel reads (time step, gravity, skin) and the flags it raises.

Flags are written by kernels and read by the host only every few hundred
steps (stability) or once per step (the rebuild flag: reading one int costs
about 10 µs on the CPU backend, less than launching the gated rebuild tasks
every step would).  Stability events are recorded per particle (the first
step it happened, in ``P.<event>_step``) with plain stores plus one global
``event_flag``; the host then reports the earliest step and the lowest id
among those particles, so the report is deterministic.  (No atomics: on
Vulkan, Taichi 1.7.4 corrupted other loads of a task that held one.)
"""

import taichi as ti

from .field_group import FieldGroup, real_type

NO_EVENT = 2147483647  # "no step/id recorded" for atomic_min flags


class RunControl:
    def __init__(self):
        real = real_type()
        g = self.group = FieldGroup()
        g.scalar(self, "dt", real, ())
        g.vector(self, "gravity", real, ())
        g.scalar(self, "half_skin_squared", real, ())  # (skin/2)²: rebuild criterion
        g.scalar(self, "max_overlap_fraction", real, ())  # instability: δ > fraction · r_min
        g.scalar(self, "clip_normal_force", ti.i32, ())  # 1: F_n = max(F_n, 0)
        g.scalar(self, "rebuild_needed", ti.i32, ())
        g.scalar(self, "use_domain", ti.i32, ())
        g.vector(self, "domain_lower", real, ())
        g.vector(self, "domain_upper", real, ())
        g.scalar(self, "event_flag", ti.i32, ())  # 1: some particle recorded an event
        # what kernels/step.advance_serially reports: steps done, parity slot of the next step
        g.scalar(self, "steps_taken", ti.i32, ())
        g.scalar(self, "parity_now", ti.i32, ())
        g.finalize()


EVENTS = ("overlap", "nonfinite", "outside")


@ti.func
def record_event(control: ti.template(), step_field: ti.template(), i, step):
    """Remember the first step particle slot i had this event; raise the global flag."""
    if step_field[i] == NO_EVENT:
        step_field[i] = step
    control.event_flag[None] = 1
