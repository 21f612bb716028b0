"""``run.json``: what is needed to trace any output frame back to a command that reproduces it.

It records the scene as run (the parsed file after ``--set`` overrides), the
scene file, seed, backend asked for and the Taichi arch actually used,
precision, the versions of breakdem, taichi, numpy, meshio and Python, the
command line, and the model references used.
"""

from __future__ import annotations

import datetime
import importlib.metadata
import json
import math
import platform
import sys

from breakdem.output.atomic import write_text_atomic

# Citations printed by a run and stored in run.json.
REFERENCES = {
    "contact": "Hertz normal force; Mindlin tangential stiffness with history; Tsuji-type viscous "
               "damping (Tsuji, Tanaka & Ishida 1992, Powder Technology 71, 239-250)",
    "drop_weight": "Tavares 2022, Eq. 2: Ek = m g h / mp (KONA Powder and Particle Journal 39, 62-83)",
    "projectile": "Tavares 2022, Eq. 1: Ek = v^2 / 2",
    "rolling": "Ai, Chen, Rotter & Ooi 2011, Powder Technology 206, 269-282 (type A)",
    "breakage": "L.M. Tavares, Review and Further Validation of a Practical Single-Particle Breakage "
                "Model, KONA Powder and Particle Journal 39 (2022) 62-83",
}


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in ("breakdem", "taichi", "numpy", "meshio", "scipy"):
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def _jsonable(value):
    """TOML values to JSON: inf/nan become strings (JSON has no such numbers)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (datetime.date, datetime.time, datetime.datetime)):
        return value.isoformat()
    return value


NON_FINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


def scene_from_jsonable(value):
    """The inverse of the scene part of :func:`_jsonable`: "inf", "-inf", "nan" back to floats
    (a resumed run rebuilds its scene from run.json; a rigid wall's Young's modulus is inf)."""
    if isinstance(value, str) and value in NON_FINITE:
        return NON_FINITE[value]
    if isinstance(value, dict):
        return {k: scene_from_jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [scene_from_jsonable(v) for v in value]
    return value


def run_record(scene, *, backend: str, taichi_arch: str | None, precision: str, seed: int,
               references: dict | None = None, extra: dict | None = None) -> dict:
    """The content of run.json for ``scene`` (a breakdem.scene.Scene)."""
    record = {
        "scene_name": scene.name,
        "scene_file": scene.source_file,
        "seed": seed,
        "backend": backend,
        "taichi_arch": taichi_arch,
        "precision": precision,
        "versions": package_versions(),
        "command": sys.argv,
        "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "references": references if references is not None else REFERENCES,
        "scene": _jsonable(scene.raw),
    }
    if extra:
        record.update(_jsonable(extra))
    return record


def write_run_json(path, record: dict) -> None:
    write_text_atomic(path, json.dumps(record, indent=2, allow_nan=False) + "\n")
