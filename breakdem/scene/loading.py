"""Reading a scene file: TOML parse, ``--set`` overrides, validation, the Scene tree."""

from __future__ import annotations

import copy
import pathlib
import tomllib

from breakdem.scene import material_source, model, validation
from breakdem.scene.errors import SceneError, SceneProblem


def parse_override(text: str) -> tuple[list, object]:
    """Split ``"particles[0].radius_m=0.01"`` into a key path and a TOML-parsed value.

    The value is read as a TOML value (``0.01``, ``true``, ``[0, 0, 1]``,
    ``"steel"``); anything TOML cannot read is taken as a bare string.
    """
    if "=" not in text:
        raise ValueError(f"--set expects key=value, got {text!r}")
    key, value_text = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {value_text}")["v"]
    except tomllib.TOMLDecodeError:
        value = value_text
    path: list = []
    for part in key.strip().split("."):
        while "[" in part:
            head, rest = part.split("[", 1)
            if head:
                path.append(head)
            index, part = rest.split("]", 1)
            path.append(int(index))
        if part:
            path.append(part)
    if not path:
        raise ValueError(f"--set has an empty key: {text!r}")
    return path, value


def apply_overrides(raw: dict, overrides, file: str = "--set") -> dict:
    """Return a copy of ``raw`` with each ``key=value`` override applied (see parse_override)."""
    result = copy.deepcopy(raw)
    problems = []
    for text in overrides:
        try:
            path, value = parse_override(text)
        except ValueError as exc:
            problems.append(SceneProblem("--set", text, str(exc)))
            continue
        node = result
        try:
            for step in path[:-1]:
                if isinstance(step, int):
                    node = node[step]
                else:
                    node = node.setdefault(step, {})
            last = path[-1]
            if isinstance(last, int):
                node[last] = value
            else:
                node[last] = value
        except (IndexError, KeyError, TypeError):
            problems.append(SceneProblem("--set", text, "no such entry in the scene file"))
    if problems:
        raise SceneError(problems)
    return result


def read_toml(path: pathlib.Path) -> dict:
    """Parse a scene file; a missing or malformed file raises SceneError."""
    name = str(path)
    if not path.is_file():
        raise SceneError([SceneProblem(name, "", "scene file does not exist")])
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError([SceneProblem(name, "", f"not valid TOML: {exc}")]) from exc
    except UnicodeDecodeError as exc:
        raise SceneError([SceneProblem(name, "", f"not a UTF-8 text file: {exc}")]) from exc


def scene_from_dict(raw: dict, file: str = "<scene>", scene_dir: pathlib.Path | None = None) -> model.Scene:
    """Validate a parsed scene and build its Scene tree; raise SceneError with every problem."""
    scene_dir = pathlib.Path(scene_dir or ".")
    problems, checked = validation.check_structure(raw, file)
    problems += validation.check_references(checked, file, scene_dir)
    if problems:
        raise SceneError(problems)
    resolved = {e["name"]: material_source.resolve(e, scene_dir) for e in checked["materials"]}
    return model.from_checked(checked, resolved, file, scene_dir, raw)


def small_overrides(raw: dict) -> list[str]:
    """The ``[small] set`` overrides of a parsed scene (empty when there are none)."""
    small = raw.get("small", {})
    values = small.get("set", []) if isinstance(small, dict) else []
    return [v for v in values if isinstance(v, str)] if isinstance(values, list) else []


def load_scene(path, overrides=(), small: bool = False) -> model.Scene:
    """Read, override (``["key.path=value", ...]``) and validate a scene file.

    ``small=True`` applies the scene's own ``[small] set`` overrides first
    (its CI-sized form), then ``overrides``.  Raises :class:`SceneError`
    listing every problem found; nothing runs.
    """
    path = pathlib.Path(path)
    raw = read_toml(path)
    all_overrides = (small_overrides(raw) if small else []) + list(overrides)
    if all_overrides:
        raw = apply_overrides(raw, all_overrides)
    return scene_from_dict(raw, file=path.name, scene_dir=path.parent)


def validate_file(path, overrides=()) -> list[SceneProblem]:
    """The problems of a scene file, in its realistic and (when it has one) small form."""
    try:
        raw = read_toml(pathlib.Path(path))
    except SceneError as exc:
        return exc.problems
    problems: list[SceneProblem] = []
    forms = [False] + ([True] if small_overrides(raw) else [])
    for small in forms:
        try:
            load_scene(path, overrides, small=small)
        except SceneError as exc:
            for p in exc.problems:
                p = SceneProblem(p.file, p.path, p.message + (" (in the [small] form)" if small else ""))
                if not small or all(q.path != p.path for q in problems):
                    problems.append(p)
    return problems
