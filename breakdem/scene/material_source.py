"""Where a scene's material comes from: a library row, a material file, or inline keys.

:func:`resolve` turns one checked ``[[materials]]`` entry into the values
the DEM needs (density, Young's modulus, Poisson ratio, in SI) plus, where
there is one, the :class:`breakdem.materials.Material` that carries the
breakage-model parameters.  Keys given in the scene override the source.
"""

from __future__ import annotations

import difflib
import pathlib
import re
from dataclasses import dataclass
from typing import Any

from breakdem import materials
from breakdem.scene import toml_source
from breakdem.scene.values import as_real, is_number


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


def library_names() -> list[str]:
    """Names of the rows of the material library."""
    return list(materials.list_materials())


def _from_library(name: str):
    try:
        return materials.get(name)
    except materials.MaterialError as exc:   # its message names the closest rows
        raise MaterialSourceError("table", str(exc)) from exc


def _number_beyond_float(node, where: str = "") -> str | None:
    """The key path of the first integer in ``node`` that no float holds, or None."""
    if isinstance(node, dict):
        names = ((k if re.fullmatch(r"[A-Za-z0-9_-]+", str(k)) else repr(k), v) for k, v in node.items())
        items = ((f"{where}.{k}" if where else k, v) for k, v in names)
    elif isinstance(node, list):
        items = ((f"{where}[{i}]", v) for i, v in enumerate(node))
    else:
        return where if is_number(node) and as_real(node) is None else None
    for path, value in items:
        found = _number_beyond_float(value, path)
        if found is not None:
            return found
    return None


def _from_file(path: pathlib.Path):
    """The Material of a material file (breakdem.materials format: top-level keys or a [material] table).

    The file is read as scene files are (a parse error names its key path)
    and an integer no float holds is refused here, so the library sees
    only numbers it can convert.
    """
    shown_path = repr(str(path))
    if not path.is_file():
        raise MaterialSourceError("file", f"material file {shown_path} does not exist")
    try:
        document = toml_source.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise MaterialSourceError("file", f"material file {shown_path} cannot be read: {exc}") from exc
    except toml_source.TomlSyntaxError as exc:
        raise MaterialSourceError("file", f"material file {shown_path} cannot be used: {exc}") from exc
    table = document.get("material", document)
    beyond = _number_beyond_float(table)
    if beyond is not None:
        raise MaterialSourceError("file", f"material file {shown_path} cannot be used: {beyond}: expected "
                                          "a number, got an integer beyond the float range")
    try:
        return materials.from_mapping(table, source=f"file {path}")
    except materials.MaterialError as exc:
        raise MaterialSourceError("file", f"material file {shown_path} cannot be used: {exc}") from exc


def _breakage_values(overrides: dict) -> dict:
    """Scene ``breakage = {...}`` keys (the material-file keys, units in names) -> SI field values."""
    values = {}
    for key, value in overrides.items():
        if key not in materials.KEY_TO_FIELD:
            close = difflib.get_close_matches(key, list(materials.KEY_TO_FIELD), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise MaterialSourceError(f"breakage.{key}", f"unknown breakage parameter {key!r}{hint}; "
                                                         "the keys are those of material files")
        field = materials.KEY_TO_FIELD[key]
        if field in materials.TN_FIELDS:
            if not isinstance(value, list):
                raise MaterialSourceError(f"breakage.{key}", f"expected a list of numbers, got {value!r}")
            values[field] = tuple(float(v) for v in value)
        else:
            if isinstance(value, list):
                raise MaterialSourceError(f"breakage.{key}", f"expected a number, got {value!r}")
            values[field] = float(value) / materials.FIELDS[field].per_si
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
            except materials.MaterialError as exc:
                raise MaterialSourceError("breakage", str(exc)) from exc
    return ResolvedMaterial(name=entry["name"], density=density, young_modulus=young_modulus,
                            poisson_ratio=poisson_ratio, source=source, model=model)
