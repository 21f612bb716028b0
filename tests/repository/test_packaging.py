"""The package layout: ``kernels/`` installs as ``breakdem.kernels`` only."""

import importlib.util
import pathlib
import tomllib
from support.paths import REPO

ROOT = REPO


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


def test_readme_opens_with_the_two_commands_and_ci_runs_the_second():
    """The first lines after the title are the install-and-run command and the test command,
    and .ci/run runs that same test command."""
    lines = (ROOT / "README.md").read_text().splitlines()
    assert lines[0].startswith("# ") and lines[1] == "" and lines[2] == "```", lines[:3]
    install, test = lines[3], lines[4]
    assert lines[5] == "```"
    assert install.startswith("python3 -m venv") and 'pip install -e ".[test]"' in install
    assert " breakdem run scenes/" in install
    assert test == "bash scripts/test.sh"
    assert any(line.startswith(test) for line in (ROOT / ".ci" / "run").read_text().splitlines())
