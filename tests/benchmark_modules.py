"""Import a script by file path (``benchmarks/`` is not a package), for tests."""

import importlib.util
import os
import sys

BENCHMARKS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benchmarks")


def load_module(path, name):
    """The Python file ``path`` as a module, registered in ``sys.modules`` under ``name``."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def load_benchmark(name):
    """The module ``benchmarks/<name>.py``."""
    return load_module(os.path.join(BENCHMARKS, f"{name}.py"), name)
