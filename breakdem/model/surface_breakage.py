"""Surface breakage (attrition) in a stressing event (Tavares 2022, Eqs. 15 and 19).

Below its fracture energy a particle keeps its core but loses a little mass
from its surface: the proportion ξ of Eq. 15, as fragments distributed by
Eq. 19 (Gaudin-Schuhmann, top size dA).
"""

from __future__ import annotations

import numpy as np

from breakdem.model._checks import non_negative, positive


def surface_mass_loss(size, absorbed_specific_energy, kappa):
    """Fraction ξ of a particle's mass lost by surface breakage in one event (Tavares 2022, Eq. 15).

    Eq. 15 is linear in size and energy.  The extracted text reads
    ``ξ = 100 κ d eEk``; with the paper's κ = 4e-4 kg/(mm·J) for Fig. 17 that
    literally means a 10 % loss per 9 J/kg impact of 28.9 mm granulite, which
    contradicts "a small amount of surface breakage products" at low energy.
    This function follows the reading of docs/model.md (Eq. 15),

        ξ [%] = κ · d [mm] · eEk [J/kg],   κ in kg/(mm·J),

    i.e. 0.1 % in that example, and returns the fraction ξ[%]/100, capped at 1
    (no particle loses more mass than it has).  ``size`` d [m],
    ``absorbed_specific_energy`` eEk [J/kg], ``kappa`` κ [kg/(mm·J)] (κ = 0:
    no surface breakage).
    """
    d_mm = non_negative(size, "size") * 1000.0
    ek = non_negative(absorbed_specific_energy, "absorbed_specific_energy")
    k = non_negative(kappa, "kappa")
    return np.minimum(k * d_mm * ek / 100.0, 1.0)


def surface_products_cdf(size, dA, lambda_):
    """Cumulative fraction of surface breakage products finer than ``size`` (Tavares 2022, Eq. 19).

    ``A(d) = 1`` for d ≥ dA and ``(d/dA)^λ`` below: the Gaudin-Schuhmann
    distribution with top size ``dA`` [m] (about 0.20-0.45 mm from tumbling
    tests) and exponent ``lambda_`` λ.  ``size`` d [m].
    """
    d = non_negative(size, "size", allow_inf=True)
    top = positive(dA, "dA")
    exponent = positive(lambda_, "lambda_")
    return np.where(d >= top, 1.0, (np.minimum(d, top) / top) ** exponent)
