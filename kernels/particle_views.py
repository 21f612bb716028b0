"""Read-outs of the particles that the host needs often and a whole copy would make dear.

A copy of every particle field (``breakdem.engine.views.particle_arrays``)
moves the whole container at its capacity; a campaign's runner asks after
every run of steps only which isolation cells still hold a particle.
Outputs are numpy arrays written in full (see :mod:`contact_views`).
"""

import taichi as ti


@ti.kernel
def count_per_cell(particles: ti.template(), counts: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """``counts[c]`` = live particles of isolation cell c (cells past the array are not counted)."""
    for c in range(counts.shape[0]):
        counts[c] = 0
    for i in range(particles.n_live[None]):
        cell = particles.cell[i]
        if particles.alive[i] == 1 and cell < counts.shape[0]:
            ti.atomic_add(counts[cell], 1)
