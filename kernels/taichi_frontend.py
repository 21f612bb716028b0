"""Taichi 1.7's Python front end without its avoidable costs.

Taichi turns every kernel's Python AST into its IR in every process (its
offline cache keeps only the compiled back end), so a run of a small scene
spends seconds there.  Three parts of that work are repeated without need;
:func:`install` replaces each by an equivalent that gives the same result:

- **Class detection at decoration.**  ``@ti.kernel`` and ``@ti.func`` look at
  the statement of the calling frame to tell a method of a class from a
  module-level function, through ``inspect.getframeinfo``, which resolves
  the frame's module by scanning ``sys.modules`` (about 2 ms per decorated
  function, 231 of them in ``breakdem.kernels``).  Here the statement line
  is read from ``linecache`` directly (:func:`_inside_class`).
- **Source lookup at every inlining.**  Each call of a ``ti.func`` inside a
  kernel is compiled by re-reading the function's source with
  ``inspect.getsourcelines`` (which tokenises the file around it).  The
  source of a loaded function does not change within a process, so it is
  read once per code object (:func:`_cached_source_lines`).
- **Source hints per AST node** (optional): for every node Taichi formats the
  node's source line with a caret underline for error messages, whether or
  not an error comes.  :func:`_short_source_positions` keeps file, line and
  function; ``BREAKDEM_TAICHI_SOURCE_HINTS=1`` keeps Taichi's full form (for
  work on the kernels).

``breakdem.kernels`` installs them before it decorates any kernel.  Tests:
tests/engine/test_taichi_frontend.py.
"""

from __future__ import annotations

import linecache
import os
import sys

SOURCE_HINTS_VARIABLE = "BREAKDEM_TAICHI_SOURCE_HINTS"


def install() -> None:
    """Install the class detection, the source cache and (unless ``BREAKDEM_TAICHI_SOURCE_HINTS=1``)
    the short source positions (idempotent)."""
    from taichi.lang import kernel_impl

    if os.environ.get(SOURCE_HINTS_VARIABLE, "0") != "1":
        _short_source_positions()
    if getattr(kernel_impl, "_breakdem_frontend", False):
        return
    original_lines, original_file = kernel_impl.getsourcelines, kernel_impl.getsourcefile
    lines_by_code, file_by_code = {}, {}

    def getsourcelines(function):
        code = function.__code__
        if code not in lines_by_code:
            lines_by_code[code] = original_lines(function)
        lines, start = lines_by_code[code]
        return list(lines), start      # Taichi rewrites the list it gets

    def getsourcefile(function):
        code = function.__code__
        if code not in file_by_code:
            file_by_code[code] = original_file(function)
        return file_by_code[code]

    kernel_impl._original_inside_class = kernel_impl._inside_class
    kernel_impl._inside_class = _inside_class
    kernel_impl.getsourcelines = getsourcelines
    kernel_impl.getsourcefile = getsourcefile
    kernel_impl._breakdem_frontend = True


def _inside_class(level_of_class_stackframe):
    """Taichi's ``kernel_impl._inside_class``: whether the statement the frame
    ``level_of_class_stackframe`` levels up executes is a class (or a data-oriented class)
    statement, read with ``linecache`` (the line ``inspect.getframeinfo`` would give)."""
    from taichi.lang import kernel_impl

    try:
        frame = sys._getframe(level_of_class_stackframe)
        statement = linecache.getline(frame.f_code.co_filename, frame.f_lineno).strip()
    except ValueError:      # no frame that deep
        return False
    return any(pattern.match(statement) for pattern in kernel_impl._KERNEL_CLASS_STACKFRAME_STMT_RES)


def _short_source_positions():
    """Kernel source positions as ``File "...", line N, in f:`` without the quoted line and caret
    (module docstring): Taichi's ``ASTTransformerContext.get_pos_info``, called for every AST node."""
    from taichi.lang.ast import ast_transformer_utils

    context = ast_transformer_utils.ASTTransformerContext
    if getattr(context, "_breakdem_short_positions", False):
        return

    def get_pos_info(self, node):
        return f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'

    context.get_pos_info = get_pos_info
    context._breakdem_short_positions = True
