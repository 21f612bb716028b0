"""Per material-pair contact constants, precomputed on the host.

Kernels never mix materials themselves: for every ordered pair (a, b) of
material ids the host writes (``breakdem.engine.simulation``, with the mixing
rules of :mod:`breakdem.contact.laws`)

- ``youngs_modulus_eff`` Y* [Pa]: 1/Y* = (1−ν_a²)/E_a + (1−ν_b²)/E_b,
- ``shear_modulus_eff`` G* [Pa]: 1/G* = 2(2−ν_a)(1+ν_a)/E_a + 2(2−ν_b)(1+ν_b)/E_b,
- ``damping_beta`` β ≤ 0 from the pair's restitution (host mapping),
- ``friction`` μ, ``rolling_friction`` μ_r,
- ``energy_share`` c_a/(c_a + c_b), c = (1−ν²)/E: the share of the normal
  loading work taken by the body of material a (DEM counterpart of
  Tavares 2022, Eq. 9).

The tables are symmetric except ``energy_share`` (share[a,b] + share[b,a] = 1).
"""

from .field_group import FieldGroup, real_type

PAIR_FIELDS = (
    "youngs_modulus_eff",
    "shear_modulus_eff",
    "damping_beta",
    "friction",
    "rolling_friction",
    "energy_share",
)


class ContactTable:
    def __init__(self, max_materials: int):
        self.max_materials = int(max_materials)
        real = real_type()
        self.group = FieldGroup()
        for name in PAIR_FIELDS:
            self.group.scalar(self, name, real, (self.max_materials, self.max_materials))
        self.group.finalize()
