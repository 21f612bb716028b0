"""The Tavares (2022) single-particle breakage model, vectorised in numpy/scipy.

L.M. Tavares, "Review and Further Validation of a Practical Single-Particle
Breakage Model", KONA Powder and Particle Journal 39 (2022) 62-83.  Equation
numbers in docstrings are the paper's (docs/model.md writes them out).

Conventions: SI units (J/kg, m, Pa, kg); probabilities, t10, tn, A, ξ and
cumulative distributions are fractions in [0, 1] (the paper prints %).
No Taichi here: this is the reference the kernels are tested against.

Modules, one concept each:

- :mod:`~breakdem.model.stressing_energy` Eqs. 1, 2, 5
- :mod:`~breakdem.model.statistics` Eqs. 3, 4, 6
- :mod:`~breakdem.model.fracture_energy` Eqs. 7-10
- :mod:`~breakdem.model.damage` Eqs. 11-14
- :mod:`~breakdem.model.surface_breakage` Eqs. 15, 19
- :mod:`~breakdem.model.progeny` Eqs. 16-18
- :mod:`~breakdem.model.t10` Eqs. 20-22
- :mod:`~breakdem.model.batch` Eq. 23
- :mod:`~breakdem.model.sieves` sieve series and size classes
"""

from breakdem.model.batch import (StressingEventResult, distribution_matrix, per_particle_product,
                                  single_stressing_event, stressing_event_product)
from breakdem.model.damage import (DAMAGE_MAX_ITERATIONS, DAMAGE_TOLERANCE, damage, damage_after_impact,
                                   damage_fixed_point, fracture_energy_before_impact,
                                   proportion_broken_repeated_impacts, stress_particles,
                                   surviving_fracture_energy_cdf, weakened_fracture_energy)
from breakdem.model.fracture_energy import (energy_share, fracture_energy_cdf, fracture_energy_inverse_cdf,
                                            median_fracture_energy, sample_fracture_energy,
                                            stiffness_ratio, surface_stiffness)
from breakdem.model.progeny import (TABLE2_ALPHA, TABLE2_BETA, TABLE2_N, progeny_cdf, progeny_size_quantile,
                                    tn_from_t10)
from breakdem.model.sieves import (FOURTH_ROOT2, ROOT2, SizeClasses, fourth_root2_series, geometric_series,
                                   representative_size, root2_series)
from breakdem.model.statistics import binomial_confidence_interval, plotting_positions, proportion_broken
from breakdem.model.stressing_energy import (drop_weight_specific_energy,
                                             fracture_energy_from_force_deformation,
                                             impact_specific_energy)
from breakdem.model.surface_breakage import surface_mass_loss, surface_products_cdf
from breakdem.model.t10 import (K_CONSISTENT, consistent_k, eq21_k, k_from_table, k_table,
                                mean_t10_of_broken, median_fracture_energy_of_broken, t10_continuum,
                                t10_particle, t10_primary)

REFERENCE = ("L.M. Tavares, Review and Further Validation of a Practical Single-Particle Breakage Model, "
             "KONA Powder and Particle Journal 39 (2022) 62-83, doi:10.14356/kona.2022005")

__all__ = [name for name in dir() if not name.startswith("_")]
