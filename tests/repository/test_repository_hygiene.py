"""Tracked files cite only what a fresh clone has, and carry no work-period references.

A citation of a path outside the repository (a home folder, a sibling
reference desk, a scratch folder) points a reader at a file they do not
have: cite the copy in the repository (docs/, benchmarks/settle/) instead.
Numbered work periods (the word session or work period followed by a number) mean nothing to a reader of the code;
results logs carry dates instead.  Plain pytest, no Taichi.
"""

import os
import re
import subprocess
from support.paths import REPO

ROOT = REPO

# Each pattern names what it catches.  They are written so that this file does not match them.
OUTSIDE_PATHS = re.compile(
    r"(?<![\w.~-])/(?:work|home|check)/"          # absolute paths of a development machine
    r"|(?:\.\./)+shared\b"                          # a sibling reference folder
    r"|(?<![\w.~}-])/tmp/[\w.-]"                    # a file in a scratch folder, cited
)
WORK_PERIODS = re.compile(
    r"\bsessions?\s*(?:#\s*)?\d+"                   # the word, optionally plural or with #, then a number
    r"|\bwork\s+periods?\s*\d+"                     # the two words, then a number
    r"|\bperiod\s+\d+\b(?!\s*(?:s|ms|steps?|%))",   # the word and a number that is not a duration
    re.IGNORECASE)

# (path, pattern name): allowed with the reason.  Prefer fixing the file.
ALLOWED = {
    ("benchmarks/gpu_settle.sh", "outside path"):
        "a scratch install target for wheels on a throwaway GPU machine, not a citation",
}

SKIPPED_SUFFIXES = {".stl", ".npz", ".npy", ".png", ".jpg", ".gif", ".pdf", ".vtu", ".vtk", ".pvd", ".whl"}


def tracked_files():
    """Paths relative to ROOT: ``git ls-files``, or a walk of the tree where git is missing."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True,
                             timeout=60).stdout
        names = [n for n in out.decode().split("\0") if n]
        if names:
            return names
    except (OSError, subprocess.SubprocessError):
        pass
    names = []
    skip_dirs = {".git", ".venv", "__pycache__", ".pytest_cache", ".hypothesis", "build", "dist", "runs", "out"}
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in skip_dirs and not d.endswith(".egg-info")]
        for name in files:
            names.append(os.path.relpath(os.path.join(folder, name), ROOT).replace(os.sep, "/"))
    return names


def text_lines(name):
    """The lines of a text file, or None for a binary one (a NUL byte, or not UTF-8)."""
    path = ROOT / name
    if path.suffix.lower() in SKIPPED_SUFFIXES or not path.is_file():
        return None
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        return None


def findings(names, patterns):
    found = []
    for name in names:
        lines = text_lines(name)
        if lines is None:
            continue
        for number, line in enumerate(lines, 1):
            for label, pattern in patterns:
                if (name, label) in ALLOWED:
                    continue
                match = pattern.search(line)
                if match:
                    found.append(f"{name}:{number}: {label} {match.group(0)!r}: {line.strip()[:160]}")
    return found


def test_no_citation_of_paths_outside_the_repository():
    bad = findings(tracked_files(), [("outside path", OUTSIDE_PATHS)])
    assert not bad, "paths outside the repository (cite the in-repository copy):\n" + "\n".join(bad)


def test_no_numbered_work_period_references():
    bad = findings(tracked_files(), [("work period", WORK_PERIODS)])
    assert not bad, "numbered work-period references (use dates in results logs):\n" + "\n".join(bad)


def test_patterns_catch_what_they_are_for():
    for line in ("see /wo" "rk/shared/MODEL.md", "cite ../../sha" "red/bench/SPEC.md", "/ho" "me/user/x.py",
                 "/che" "ck/report.md", "written to /t" "mp/out.json"):
        assert OUTSIDE_PATHS.search(line), line
    for line in ("mkdtemp(dir=tmp_path)", "${TMPDIR:-/tmp}/settle.XXXX", "os.path.join(tempfile.gettempdir())",
                 "benchmarks/settle/SPEC.md", "a shared host", "https://example.org/home/page"):
        assert not OUTSIDE_PATHS.search(line), line
    for line in ("Sess" "ion 12 found", "sess" "ions 10-11", "work per" "iod 3", "in per" "iod 4 we"):
        assert WORK_PERIODS.search(line), line
    for line in ("a session of runs", "the period 10 s", "sessions = []", "sampling period 5 ms"):
        assert not WORK_PERIODS.search(line), line


# a path into the repository's own folders, as code, docs and comments cite them
REPOSITORY_PATH = re.compile(
    r"(?<![\w/.-])(?:breakdem|kernels|tests|benchmarks|scripts|docs|scenes|paraview)/[\w./-]+\.(?:py|md|toml|sh|csv)\b")
EXAMPLE_PATHS = {"scenes/x.toml"}   # a placeholder name in a usage example


def test_cited_repository_files_exist():
    names = tracked_files()
    present = set(names)
    bad = []
    for name in names:
        if name.endswith(".json"):
            continue   # run records: the paths a past run used
        for number, line in enumerate(text_lines(name) or (), 1):
            for match in REPOSITORY_PATH.finditer(line):
                cited = match.group(0).rstrip(".")
                if cited not in present and cited not in EXAMPLE_PATHS and not (ROOT / cited).exists():
                    bad.append(f"{name}:{number}: {cited}")
    assert not bad, "cited files that the repository does not have:\n" + "\n".join(bad)
