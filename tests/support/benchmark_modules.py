"""Import a script by file path (``benchmarks/`` is not a package), for tests."""

import importlib.util
import sys

from .paths import BENCHMARKS


def load_module(path, name):
    """The Python file ``path`` as a module, registered in ``sys.modules`` under ``name``."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def load_benchmark(name):
    """The module ``benchmarks/<name>.py``."""
    return load_module(BENCHMARKS / f"{name}.py", name)
