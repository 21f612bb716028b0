"""The package structure of docs/architecture.md: no import cycles, imports at module top
(lazy only in the command line), and the numpy packages free of Taichi.

The import graph is read from the source (every ``import`` statement, at any
depth), so an import hidden inside a function counts as much as one at the
top: a cycle through it would still be a cycle in the design.
"""

import ast
import subprocess
import sys

import pytest
from support.paths import REPO

ROOT = REPO
# packages that must import without Taichi (their users: scene checks, the model CLI, the report)
NUMPY_ONLY = ("breakdem.model", "breakdem.scene", "breakdem.contact", "breakdem.geometry",
              "breakdem.materials", "breakdem.output")
# where an import may sit inside a function: the command line imports what a subcommand needs
# when it runs (start-up time of `breakdem --help`); a package's lazy attribute (PEP 562)
LAZY_ALLOWED = ("breakdem.cli",)


def _modules():
    """{dotted name: path} of breakdem (its kernels live in the top-level kernels/ folder)."""
    found = {}
    for base, prefix in ((ROOT / "breakdem", "breakdem"), (ROOT / "kernels", "breakdem.kernels")):
        for path in base.rglob("*.py"):
            parts = list(path.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([prefix, *parts])] = path
    return found


def _imports(name, path, modules):
    """(target module, lineno, at module top?) for every import of a breakdem module in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    top = {id(node) for node in tree.body}
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([node.module] if node.module else []))
            # `from pkg import sub` imports the submodule; `from pkg import name` the package
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in modules:
                target = target.rpartition(".")[0]      # `import a.b.c` of a name inside a.b
            if target and target != name:
                out.append((target, node.lineno, id(node) in top))
    return out


def _graph():
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}, modules


def _cycles(graph):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w, _, _ in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_the_checker_finds_a_cycle_and_an_import_inside_a_function():
    graph = {"a": [("b", 1, True)], "b": [("c", 2, True)], "c": [("a", 3, False)], "d": [("a", 4, True)]}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": [("b", 1, True)], "b": []}) == []


def test_no_import_cycles():
    graph, _ = _graph()
    cycles = _cycles(graph)
    detail = []
    for component in cycles:
        members = set(component)
        detail += [f"  {m} -> {t} (line {line})" for m in component for t, line, _ in graph[m] if t in members]
    assert not cycles, "import cycles:\n" + "\n".join(detail)


def test_imports_are_at_module_top():
    graph, modules = _graph()
    lazy = [f"{modules[m].relative_to(ROOT)}:{line} imports {t}"
            for m, edges in graph.items() if not m.startswith(LAZY_ALLOWED)
            for t, line, at_top in edges if not at_top]
    assert not lazy, "imports inside functions (move them to the top of the module):\n" + "\n".join(lazy)


@pytest.mark.parametrize("package", NUMPY_ONLY)
def test_numpy_packages_import_without_taichi(package):
    code = f"import sys, {package}; sys.exit(1 if 'taichi' in sys.modules else 0)"
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, f"importing {package} imports taichi\n{result.stderr}"
