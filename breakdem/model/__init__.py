"""The Tavares (2022) single-particle breakage model, vectorised in numpy/scipy.

No Taichi here: this is the reference the kernels are tested against.
"""
