"""Time-step criteria for Hertz–Mindlin DEM (numpy, no Taichi).

The Rayleigh time T_R = π r √(ρ/G) / (0.1631 ν + 0.8766), G = E/(2(1+ν)),
is the time a Rayleigh surface wave needs to cross a sphere (Li, Xu &
Thornton 2005; LIGGGHTS ``fix check/timestep/gran``).  The stiffest,
smallest sphere sets the limit: ``dt = dt_safety · min T_R`` with
``dt_safety = 0.2`` by default (the usual 0.2 T_R rule, which keeps ≳ 20
steps in a contact for impact speeds up to several m/s); a user step above
``max_dt_fraction · min T_R`` (0.3 by default: beyond it the explicit
integration of the stiffest contacts loses accuracy fast and finally
stability) is refused.
"""

from __future__ import annotations

import math

import numpy as np


def rayleigh_time(radius, density, young_modulus, poisson_ratio):
    """Rayleigh time T_R = π r √(ρ/G) / (0.1631 ν + 0.8766) [s], G = E/(2(1+ν))."""
    radius = np.asarray(radius, dtype=float)
    shear_modulus = np.asarray(young_modulus, dtype=float) / (2.0 * (1.0 + np.asarray(poisson_ratio, float)))
    return math.pi * radius * np.sqrt(density / shear_modulus) / (0.1631 * np.asarray(poisson_ratio) + 0.8766)


def hertz_contact_duration(Y_eff, R_eff, m_eff, impact_speed):
    """Duration of an elastic Hertz impact t_c = 2.8683 (m*² / (R* Y*² v0))^(1/5) [s] (Johnson 1985, §11.4)."""
    return 2.8683 * (m_eff ** 2 / (R_eff * Y_eff ** 2 * impact_speed)) ** 0.2


def hertz_peak_overlap(Y_eff, R_eff, m_eff, impact_speed):
    """Peak overlap of an elastic Hertz impact δ_max = (15 m* v0² / (16 Y* √R*))^(2/5) [m]."""
    return (15.0 * m_eff * impact_speed ** 2 / (16.0 * Y_eff * math.sqrt(R_eff))) ** 0.4


def check_time_step(dt, limit_time, max_dt_fraction, what):
    """Refuse ``dt`` above ``max_dt_fraction · limit_time`` with a message saying what to change."""
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a positive finite time step in s, got {dt!r}")
    limit = max_dt_fraction * limit_time
    if dt > limit:
        raise ValueError(
            f"dt = {dt:.6g} s exceeds the stability limit {limit:.6g} s = {max_dt_fraction} x Rayleigh "
            f"time {limit_time:.6g} s of {what}; use dt <= {limit:.6g} s, or dt=None to take "
            f"dt_safety x Rayleigh time (dt_safety must be <= {max_dt_fraction})")
