"""breakdem: a soft-sphere DEM particle-breakage simulator.

The Tavares (UFRJ) single-particle breakage model (Tavares 2022, KONA 39,
62-83) in a Hertz-Mindlin DEM written in Taichi.  The numpy/scipy model in
:mod:`breakdem.model` imports no Taichi; the kernels in
:mod:`breakdem.kernels` are tested against it.
"""

__version__ = "0.1.0"
