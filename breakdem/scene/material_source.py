"""Where a scene's material comes from: a library row, a material file, or inline keys.

:func:`resolve` turns one checked ``[[materials]]`` entry into the values
the DEM needs (density, Young's modulus, Poisson ratio, in SI) plus, where
there is one, the :class:`breakdem.materials.Material` that carries the
breakage-model parameters.  Keys given in the scene override the source.
"""

from __future__ import annotations

import difflib
import pathlib
from dataclasses import dataclass
from typing import Any


class MaterialSourceError(ValueError):
    """A material entry whose source cannot be used; ``key`` names the offending key."""

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(message)


@dataclass(frozen=True)
class ResolvedMaterial:
    """What a scene material is made of, in SI; ``None`` where nothing gives the value."""

    name: str
    density: float | None          # kg/m³
    young_modulus: float | None    # Pa (inf: rigid)
    poisson_ratio: float | None
    source: str                    # "library row 'X'", "file path", "inline"
    model: Any = None              # breakdem.materials.Material, when the source is one


def _library():
    try:
        from breakdem import materials
    except ImportError:
        return None
    return materials


def library_names() -> list[str]:
    """Names of the rows of the material library."""
    lib = _library()
    return [] if lib is None else list(lib.list_materials())


def _from_library(name: str):
    lib = _library()
    if lib is None:
        raise MaterialSourceError("table", "the material library (breakdem.materials) is not "
                                           "available; give the material inline instead")
    try:
        return lib.get(name)
    except lib.MaterialError as exc:   # its message names the closest rows
        raise MaterialSourceError("table", str(exc)) from exc


def _from_file(path: pathlib.Path):
    if not path.is_file():
        raise MaterialSourceError("file", f"material file {str(path)!r} does not exist")
    lib = _library()
    if lib is None:
        raise MaterialSourceError("file", "the material library (breakdem.materials) is not "
                                          "available to read material files")
    try:
        return lib.from_toml(path)
    except (lib.MaterialError, OSError, UnicodeDecodeError) as exc:
        raise MaterialSourceError("file", f"material file {str(path)!r} cannot be used: {exc}") from exc


def _breakage_values(overrides: dict) -> dict:
    """Scene ``breakage = {...}`` keys (the material-file keys, units in names) -> SI field values."""
    lib = _library()
    values = {}
    for key, value in overrides.items():
        if key not in lib.KEY_TO_FIELD:
            close = difflib.get_close_matches(key, list(lib.KEY_TO_FIELD), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise MaterialSourceError(f"breakage.{key}", f"unknown breakage parameter {key!r}{hint}; "
                                                         "the keys are those of material files")
        field = lib.KEY_TO_FIELD[key]
        if field in lib.TN_FIELDS:
            if not isinstance(value, list):
                raise MaterialSourceError(f"breakage.{key}", f"expected a list of numbers, got {value!r}")
            values[field] = tuple(float(v) for v in value)
        else:
            if isinstance(value, list):
                raise MaterialSourceError(f"breakage.{key}", f"expected a number, got {value!r}")
            values[field] = float(value) / lib.FIELDS[field].per_si
    return values


def resolve(entry: dict, scene_dir: pathlib.Path) -> ResolvedMaterial:
    """Resolve one checked ``[[materials]]`` entry (file units: SI already for these keys)."""
    model = None
    source = "inline"
    if entry.get("table"):
        model = _from_library(entry["table"])
        source = f"library row {entry['table']!r}"
    elif entry.get("file"):
        path = scene_dir / entry["file"]
        model = _from_file(path)
        source = f"file {str(path)!r}"
    overrides = entry.get("breakage") or {}
    if overrides and model is None:
        raise MaterialSourceError("breakage", "breakage overrides need a library row or material "
                                              "file to override (give `table` or `file`)")

    def pick(scene_key: str, attr: str):
        if entry.get(scene_key) is not None:
            return float(entry[scene_key])
        value = getattr(model, attr, None) if model is not None else None
        return None if value is None else float(value)

    density = pick("density_kg_m3", "density")
    young_modulus = pick("young_modulus_Pa", "young_modulus")
    poisson_ratio = pick("poisson_ratio", "poisson_ratio")
    if model is not None:
        # the Material carries the scene's values too, each with its provenance
        given = {k: float(entry[key]) for k, key in (("density", "density_kg_m3"),
                 ("young_modulus", "young_modulus_Pa"), ("poisson_ratio", "poisson_ratio"))
                 if entry.get(key) is not None}
        given.update(_breakage_values(overrides))
        if given:
            try:
                model = model.with_values(source="scene file", **given)
            except _library().MaterialError as exc:
                raise MaterialSourceError("breakage", str(exc)) from exc
    return ResolvedMaterial(name=entry["name"], density=density, young_modulus=young_modulus,
                            poisson_ratio=poisson_ratio, source=source, model=model)
