"""Shared test fixtures.

Kernel and physics tests take the ``ti_arch`` fixture: it initialises Taichi
on the backend named by the environment variable ``BREAKDEM_TEST_ARCH``
(``cpu`` by default; CI also runs the ``taichi``-marked tests with
``vulkan`` on Mesa's software driver).  Precision is ``f64`` unless
``BREAKDEM_TEST_PRECISION`` says otherwise.
"""

import gc
import os

import pytest

from breakdem.engine import backend


@pytest.fixture(scope="session")
def ti_arch():
    arch = os.environ.get("BREAKDEM_TEST_ARCH", "cpu")
    precision = os.environ.get("BREAKDEM_TEST_PRECISION", "f64")
    backend.init(arch, precision)
    return arch


@pytest.fixture(autouse=True)
def _fresh_taichi_between_gpu_tests(request):
    """On a GPU backend, free every field tree after a Taichi test (see ``backend.restart``)."""
    yield
    if "ti_arch" in request.fixturenames and os.environ.get("BREAKDEM_TEST_ARCH", "cpu") != "cpu":
        gc.collect()   # simulations of the test give their containers back first
        backend.restart()
