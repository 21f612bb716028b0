"""Random sphere packings for the neighbour and contact tests."""

import math

import numpy as np


def random_polydisperse_packing(n, box, r_min, r_max, seed):
    """Non-overlapping spheres, radii log-uniform in [r_min, r_max], by random sequential addition."""
    rng = np.random.default_rng(seed)
    radii = np.exp(rng.uniform(math.log(r_min), math.log(r_max), n))
    radii = np.sort(radii)[::-1]  # big ones first, so they find room
    centres = []
    kept = []
    for r in radii:
        for _ in range(200):
            x = rng.uniform(r, box - r, 3)
            if not centres or np.all(np.linalg.norm(np.array(centres) - x, axis=1) > np.array(kept) + r):
                centres.append(x)
                kept.append(r)
                break
    return np.array(centres), np.array(kept)
