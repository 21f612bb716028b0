"""Counter-based random numbers: the numpy twin of the breakage kernels' generator.

A uniform number is a pure function of (seed, particle id, counter), so a
particle's draws do not depend on the order in which particles are handled,
on the thread count or on the backend (see ``kernels/breakage.py``).
"""

import numpy as np


def hash_u32(x):
    """Chris Wellons' ``lowbias32`` (twin of :func:`breakdem.kernels.breakage.hash_u32`)."""
    h = np.asarray(x).astype(np.uint32)
    with np.errstate(over="ignore"):
        h = h ^ (h >> np.uint32(16))
        h = h * np.uint32(0x7FEB352D)
        h = h ^ (h >> np.uint32(15))
        h = h * np.uint32(0x846CA68B)
        h = h ^ (h >> np.uint32(16))
    return h


def counter_uniform(seed, particle_id, counter):
    """Uniform number in (0, 1) keyed by (seed, id, counter) (twin of the kernel's)."""
    with np.errstate(over="ignore"):
        key = hash_u32(np.asarray(seed).astype(np.uint32) ^ hash_u32(particle_id))
        c = np.asarray(counter).astype(np.uint32) * np.uint32(2)
        high = hash_u32(key ^ hash_u32(c))
        low = hash_u32(key ^ hash_u32(c + np.uint32(1)))
    return ((high >> np.uint32(6)).astype(np.float64) * 67108864.0
            + (low >> np.uint32(6)).astype(np.float64) + 0.5) * (1.0 / 4503599627370496.0)
