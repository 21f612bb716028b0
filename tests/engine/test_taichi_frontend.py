"""breakdem.kernels.taichi_frontend: its replacements of Taichi's front-end steps give Taichi's results."""

import inspect

import pytest

pytest.importorskip("taichi")


def test_class_detection_agrees_with_taichi_for_functions_methods_and_data_oriented_classes():
    """At each decoration site (module level, plain class, data-oriented class, nested function)
    the cheaper check and Taichi's own inspect-based one return the same, at every frame depth."""
    import breakdem.kernels  # noqa: F401  (installs the replacement)
    from breakdem.kernels import taichi_frontend
    from taichi.lang import kernel_impl

    original = kernel_impl._original_inside_class
    seen = []

    def compare():
        # levels as Taichi passes them from a decorator (2 and 3) and a few around
        for level in range(1, 6):
            seen.append((taichi_frontend._inside_class(level + 1), original(level + 1)))
        return lambda f: f

    @compare()
    def at_function_level():
        pass

    class Plain:
        @compare()
        def method(self):
            pass

    import taichi as ti

    @ti.data_oriented
    class Oriented:
        @compare()
        def method(self):
            pass

    assert len(seen) == 15
    assert [a for a, _ in seen] == [b for _, b in seen]
    assert any(a for a, _ in seen), "a class statement was recognised at some depth"


def test_source_lines_come_from_the_cache_and_equal_inspect(ti_arch):
    from taichi.lang import kernel_impl

    from breakdem.kernels import integrate

    function = integrate.kick_and_drift.__wrapped__ if hasattr(integrate.kick_and_drift, "__wrapped__") \
        else integrate.kick_and_drift
    lines, start = kernel_impl.getsourcelines(function)
    assert (lines, start) == tuple(inspect.getsourcelines(function))
    lines.append("changed by the caller")
    assert kernel_impl.getsourcelines(function) == tuple(inspect.getsourcelines(function))
    assert kernel_impl.getsourcefile(function) == inspect.getsourcefile(function)
