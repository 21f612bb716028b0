"""The tolerance of a measured loading work: what sampling the peak of an impact misses."""

import math

from breakdem.contact import laws
from breakdem.contact.timestep import hertz_peak_overlap


def peak_sampling_bound(young_i, poisson_i, young_j, poisson_j, R_eff, m_eff, speed, dt):
    """Upper bound on the relative shortfall of the loading work of an isolated impact at ``speed``.

    The particle's loading work is the largest sample of its running sum of contact work, which
    for one contact is K0 − K(t_k) exactly (kernels/contact_response.py): it misses the kinetic
    energy ½ m* u_k² of the sample nearest the peak, where |u_k| ≤ ½ dt a_peak and a_peak =
    F_max / m*, F_max = 4/3 Y* √R* δ_max^(3/2) the elastic Hertz peak force (damping lowers the
    peak overlap, so this bounds the damped contact too).  Relative to K0 = ½ m* v0²:
    (dt F_max / (2 m* v0))².
    """
    Y = laws.effective_youngs_modulus(young_i, poisson_i, young_j, poisson_j)
    force = 4.0 / 3.0 * Y * math.sqrt(R_eff) * hertz_peak_overlap(Y, R_eff, m_eff, speed) ** 1.5
    return (dt * force / (2.0 * m_eff * speed)) ** 2
