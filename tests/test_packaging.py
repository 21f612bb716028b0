"""The package layout: ``kernels/`` installs as ``breakdem.kernels`` only."""

import importlib.util
import pathlib
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_kernels_is_not_a_top_level_module():
    assert importlib.util.find_spec("kernels") is None or (
        # running from the repository root puts it on sys.path as a folder;
        # it must then not be the installed package
        pathlib.Path(importlib.util.find_spec("kernels").origin).parent == ROOT / "kernels")
    import breakdem.kernels

    assert pathlib.Path(breakdem.kernels.__file__).parent == ROOT / "kernels"


def test_every_subpackage_is_listed():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {"breakdem"}
    for init in (ROOT / "breakdem").rglob("__init__.py"):
        rel = init.parent.relative_to(ROOT)
        found.add(".".join(rel.parts))
    for init in (ROOT / "kernels").rglob("__init__.py"):
        rel = init.parent.relative_to(ROOT / "kernels")
        found.add(".".join(("breakdem", "kernels") + rel.parts))
    assert found == listed, f"pyproject packages {sorted(listed)} != found {sorted(found)}"
