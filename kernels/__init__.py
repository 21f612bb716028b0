"""Taichi kernels of breakdem (installed as ``breakdem.kernels``).

Each ``@ti.func`` implements one physical law and has a numpy twin of the
same name elsewhere in :mod:`breakdem`, against which it is tested.  Taichi
must be initialised through :func:`breakdem.engine.backend.init` before any field in
this package is created.
"""

from . import taichi_frontend as _taichi_frontend

_taichi_frontend.install()   # before any kernel of this package is decorated
