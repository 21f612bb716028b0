"""Particle state: fixed-capacity buffers with a live count.

Spheres live in slots ``0 .. n_live-1`` of fields of length ``capacity``.
The neighbour-list rebuild sorts them by grid cell (memory locality) and
moves removed particles (``alive = 0``) behind the live ones, so a particle's
*slot* changes at every rebuild while its ``id`` (unique, never reused) does
not.  Contact history is carried over by id (see :mod:`neighbors`).

Positions and half-step velocities are double-buffered along a leading
*parity* axis of length 2: the fused force-and-advance kernel reads
``x[p, j]`` of its neighbours and writes ``x[1-p, i]`` (see
:mod:`kernels.step`).  ``v`` and ``w`` hold the full-step velocities.

Room for the breakage state (Tavares 2022) is reserved here and initialised
to defaults: ``fracture_energy`` [J/kg] (0 = not assigned), ``damage``
(dimensionless, Tavares 2022 Eq. 12, 0 = intact), ``generation`` (0 = parent
feed particle), ``parent_id`` (−1 = none), ``family`` (an integer label),
``cell`` (the isolation cell: particles of different cells never touch,
and walls with one body per cell act on each particle through its own
cell's body, so independent tests run side by side in one simulation;
fragments inherit their parent's; 0 = the one cell of an ordinary scene) and
``pending_surface_loss`` (the mass fraction ξ of Eq. 15 decided at an event
end, applied when the particle next touches nothing; per slot, so the
breakage check of every step reads it in slot order).
Kernels that insert fragments take a slot with :func:`allocate_particle_slot`.
"""

import taichi as ti

from .field_group import FieldGroup, fill, real_type

# per-particle fields that follow a particle when the rebuild sorts slots
# overlap/nonfinite/outside_step: first step of a stability event (NO_EVENT = none)
INT_FIELDS = (
    "id",
    "material",
    "generation",
    "parent_id",
    "family",
    "cell",
    "level",
    "bucket",
    "overlap_step",
    "nonfinite_step",
    "outside_step",
)
REAL_FIELDS = (
    "radius",
    "mass",
    "inertia",
    "normal_work_loading",
    "normal_work_net",
    "fracture_energy",
    "damage",
    "pending_surface_loss",
)
VECTOR_FIELDS = ("v", "w", "force", "torque")
REACTION_SIZE = 9  # components of pair_reaction (kernels/pair_contacts.py)
PARITY_FIELDS = ("x", "vh", "wh")


class ParticleState:
    """All per-particle fields of a simulation (capacity axis last)."""

    def __init__(self, capacity: int):
        self.capacity = int(capacity)
        real = real_type()
        g = self.group = FieldGroup()
        cap = self.capacity
        # level: neighbour-grid level (radius class); bucket: grid bucket at the last rebuild
        for name in INT_FIELDS:
            g.scalar(self, name, ti.i32, cap)
        for name in REAL_FIELDS:
            g.scalar(self, name, real, cap)
        for name in VECTOR_FIELDS:
            g.vector(self, name, real, cap)
        for name in PARITY_FIELDS:
            g.vector(self, name, real, (2, cap))
        g.scalar(self, "alive", ti.i32, cap)
        g.vector(self, "x_build", real, cap)  # position at the last rebuild
        g.scalar(self, "max_overlap_ratio", real, cap)  # largest δ / r_min over its contacts (last step)
        # reactions of the pairs another row evaluated in this step (kernels/pair_blocks.py): force [N],
        # torque [N m], max δ_eff/r_min, loading-work share [J], Σ max(F_n, 0) [N]; 0 between launches
        g.vector(self, "pair_reaction", real, cap, n=REACTION_SIZE)
        g.scalar(self, "has_pair_reaction", ti.i32, cap)  # 1: pair_reaction holds something (read it)
        # scratch buffers for the sort permutation, one per permuted field
        for name in INT_FIELDS:
            g.scalar(self, "scratch_" + name, ti.i32, cap)
        for name in REAL_FIELDS:
            g.scalar(self, "scratch_" + name, real, cap)
        for name in VECTOR_FIELDS + PARITY_FIELDS:
            g.vector(self, "scratch_" + name, real, cap)
        g.scalar(self, "old_slot", ti.i32, cap)  # slot before the last sort (carry-over of history)
        g.scalar(self, "n_live", ti.i32, ())
        g.scalar(self, "next_id", ti.i32, ())
        g.scalar(self, "overflow", ti.i32, ())  # set when an inserting kernel found no free slot
        g.finalize()
        self.initialise()
        # (field, scratch) pairs the rebuild sort permutes
        self.sorted_pairs = tuple(
            (getattr(self, n), getattr(self, "scratch_" + n)) for n in INT_FIELDS + REAL_FIELDS + VECTOR_FIELDS
        )
        self.sorted_parity_pairs = tuple((getattr(self, n), getattr(self, "scratch_" + n)) for n in PARITY_FIELDS)

    def initialise(self):
        fill(self, -1, "parent_id")
        fill(self, 2147483647, "overlap_step", "nonfinite_step", "outside_step")

    # names copied when the capacity grows (everything but the scratch)
    @property
    def state_names(self):
        return [n for n in self.group.names if not n.startswith("scratch_")]


@ti.func
def allocate_particle_slot(particles: ti.template()) -> ti.i32:
    """Take a free slot for a new particle from a kernel; −1 (and ``particles.overflow`` set) if full.

    The caller writes every field of the slot (``alive`` = 1, a new id from
    :func:`allocate_particle_id`, radius, mass, ...) and the host then runs
    a neighbour rebuild (``Simulation.mark_particles_changed``).  Reserve
    room beforehand with ``Simulation.reserve(count)``: an overflow is never
    silent (``Simulation.step`` raises and names the setting to raise).
    """
    slot = ti.atomic_add(particles.n_live[None], 1)
    if slot >= particles.capacity:
        particles.overflow[None] = 1
        ti.atomic_sub(particles.n_live[None], 1)
        slot = -1
    return slot


@ti.func
def allocate_particle_id(particles: ti.template()) -> ti.i32:
    """A new unique particle id (ids are never reused)."""
    return ti.atomic_add(particles.next_id[None], 1)
