"""Folders of the repository, for tests that read its scenes, meshes, benchmarks or sources."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "scenes"
BENCHMARKS = REPO / "benchmarks"
