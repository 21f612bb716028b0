"""Mass-specific stressing energy of a test (Tavares 2022, Eqs. 1, 2 and 5).

All energies are mass-specific, in J/kg.
"""

from __future__ import annotations

import numpy as np

from breakdem.model._checks import as_array, non_negative, positive

STANDARD_GRAVITY = 9.80665  # m/s²


def impact_specific_energy(velocity):
    """Specific impact energy of a particle hitting a target, ``Ek = v̄²/2`` [J/kg].

    Tavares 2022, Eq. 1.  ``velocity``: normal impact velocity v̄ [m/s].
    """
    v = as_array(velocity, "velocity")
    return 0.5 * v * v


def drop_weight_specific_energy(striker_mass, drop_height, particle_mass, gravity=STANDARD_GRAVITY):
    """Specific impact energy of a drop weight test, ``Ek = m g h / m̄p`` [J/kg].

    Tavares 2022, Eq. 2 (free fall, no loss of momentum).  ``striker_mass`` m
    [kg], ``drop_height`` h, the net height between the striker's bottom and
    the particle's top [m], ``particle_mass`` m̄p, the mean particle mass
    [kg], ``gravity`` g [m/s²].
    """
    m = positive(striker_mass, "striker_mass")
    h = non_negative(drop_height, "drop_height")
    mp = positive(particle_mass, "particle_mass")
    g = positive(gravity, "gravity")
    return m * g * h / mp


def fracture_energy_from_force_deformation(force, deformation, particle_mass):
    """Specific fracture energy of one particle, ``E = (1/mp) ∫₀^Δc F dΔ`` [J/kg].

    Tavares 2022, Eq. 5.  ``force`` F [N] and ``deformation`` Δ [m] sampled
    up to the deformation at primary fracture Δc (the last sample);
    trapezoidal rule.  ``particle_mass`` mp [kg].
    """
    f = as_array(force, "force")
    d = as_array(deformation, "deformation")
    if f.shape != d.shape or f.ndim != 1 or f.size < 2:
        raise ValueError("force and deformation must be 1-D arrays of the same length (≥ 2 samples)")
    mp = positive(particle_mass, "particle_mass")
    from scipy.integrate import trapezoid   # here: scipy.integrate takes 0.6 s to import

    return trapezoid(f, d) / mp
