"""Shared test fixtures.

Kernel and physics tests take the ``ti_arch`` fixture: it initialises Taichi
on the backend named by the environment variable ``BREAKDEM_TEST_ARCH``
(``cpu`` by default; CI also runs the ``taichi``-marked tests with
``vulkan`` on Mesa's software driver).  Precision is ``f64`` unless
``BREAKDEM_TEST_PRECISION`` says otherwise.
"""

import os

import pytest

from breakdem.engine import backend


@pytest.fixture(scope="session")
def ti_arch():
    arch = os.environ.get("BREAKDEM_TEST_ARCH", "cpu")
    precision = os.environ.get("BREAKDEM_TEST_PRECISION", "f64")
    backend.init(arch, precision)
    return arch
