"""The one place that initialises Taichi.

``init(arch, precision)`` maps breakdem's backend names to Taichi archs:

- ``cpu``: Taichi's LLVM x64/arm64 backend;
- ``gpu``: CUDA if present, else Vulkan (Taichi's own ``ti.gpu`` choice);
- ``vulkan``: Vulkan explicitly (CI runs it on Mesa's software driver,
  lavapipe, to test GPU code generation without a GPU);
- ``cuda``: CUDA explicitly;
- ``auto``: a GPU if Taichi finds one, else the CPU.

Precision is ``f64`` (default) or ``f32``.  Calling ``init`` again with the
same arguments is a no-op; with different ones Taichi is reset (every field
created before becomes invalid).

This module imports Taichi only when ``init`` runs (the scene checks, which run
first, import it without Taichi).  Taichi's front end is made cheaper by
:mod:`breakdem.kernels.taichi_frontend`, installed when ``breakdem.kernels`` is imported.
"""

from __future__ import annotations

import contextlib
import os
import sys

_ARCHS = ("cpu", "gpu", "vulkan", "cuda", "auto")
_PRECISIONS = ("f64", "f32")
_current: tuple[str, str] | None = None


def init(arch: str = "cpu", precision: str = "f64", *, debug: bool = False):
    """Initialise Taichi for ``arch`` and ``precision``; return the ``ti`` module."""
    global _current
    import taichi as ti

    if arch not in _ARCHS:
        raise ValueError(f"backend arch must be one of {_ARCHS}, got {arch!r}")
    if precision not in _PRECISIONS:
        raise ValueError(f"precision must be one of {_PRECISIONS}, got {precision!r}")
    key = (arch, precision)
    if _current == key:
        return ti
    if _current is not None:
        _reset_taichi()
    ti_arch = {
        "cpu": ti.cpu,
        "gpu": ti.gpu,
        "vulkan": ti.vulkan,
        "cuda": ti.cuda,
        "auto": ti.gpu,  # ti.gpu falls back to the CPU when no GPU is found
    }[arch]
    fp = ti.f64 if precision == "f64" else ti.f32
    kwargs = dict(arch=ti_arch, default_fp=fp, default_ip=ti.i32, debug=debug,
                  random_seed=0, log_level=ti.WARN)
    if arch == "cpu":
        # One thread per core the process may use; determinism does not
        # depend on it because kernels avoid order-dependent float atomics
        # where results must be reproducible.
        kwargs["cpu_max_num_threads"] = cpu_threads()
    if arch in ("gpu", "auto", "vulkan", "cuda"):
        kwargs["device_memory_fraction"] = 0.5
    with contextlib.redirect_stdout(sys.stderr):    # its "Starting on arch" line is a log line
        ti.init(**kwargs)
    if arch in ("gpu", "vulkan", "cuda") and taichi_arch_name() in ("x64", "arm64"):
        _current = None
        raise RuntimeError(
            f"backend {arch!r} was requested but Taichi found no such device and fell back "
            "to the CPU; use arch='cpu' or 'auto', or install the GPU driver")
    _current = key
    return ti


_on_reset = []   # callables that forget what a Taichi reset frees (see on_reset)


def on_reset(forget):
    """Call ``forget()`` before every Taichi reset: for caches of fields or containers.

    The engine registers the container pool of ``kernels/field_group.py`` here.
    """
    if forget not in _on_reset:
        _on_reset.append(forget)


def _reset_taichi():
    import taichi as ti

    for forget in _on_reset:
        forget()
    ti.reset()


def cpu_threads() -> int:
    """Worker threads of the CPU backend: ``BREAKDEM_CPU_THREADS``, else one per core."""
    return int(os.environ.get("BREAKDEM_CPU_THREADS", os.cpu_count() or 1))


def current() -> tuple[str, str] | None:
    """The (arch, precision) Taichi was last initialised with, or None."""
    return _current


def taichi_arch_name() -> str:
    """The name of the arch Taichi actually runs on (e.g. 'x64', 'vulkan', 'cuda')."""
    import taichi as ti

    return str(ti.lang.impl.current_cfg().arch).split(".")[-1]
