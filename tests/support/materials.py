"""Named DEM materials the tests share: (name, density [kg/m³], Young's modulus [Pa], Poisson ratio),
to be passed as ``sim.add_material(*STEEL)``."""

from breakdem.model.fracture_energy import STEEL_POISSON_RATIO, STEEL_YOUNG_MODULUS

# the steel of the model's energy share (Tavares 2022 Sec. 2.2): every steel plane, plate and striker
STEEL = ("steel", 7800.0, STEEL_YOUNG_MODULUS, STEEL_POISSON_RATIO)
