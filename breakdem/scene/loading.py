"""Reading a scene file: TOML parse, ``--set`` overrides, validation, the Scene tree.

Every problem is a :class:`SceneError` naming the file as the user typed
it (``scenes/x.toml``, ``--set``) and the key path (``particles[0].radius_m``).
"""

from __future__ import annotations

import copy
import os
import pathlib
import re
import tomllib
from dataclasses import dataclass, field

from breakdem.scene import material_source, model, plausibility, toml_source, validation
from breakdem.scene.errors import SceneError, SceneProblem
from breakdem.scene.values import shown

# A key path of --set: names (TOML bare keys) joined by dots, each with optional [index]es.
_NAME = r"[A-Za-z0-9_-]+"
_INDEX = r"\[\d{1,18}\]"
_KEY_PATH = re.compile(rf"{_NAME}(?:{_INDEX})*(?:\.{_NAME}(?:{_INDEX})*)*")
_KEY_PART = re.compile(rf"({_NAME})|\[(\d+)\]")

SMALL_FORM = " (in the [small] form)"


def parse_override(text: str) -> tuple[list, object]:
    """Split ``"particles[0].radius_m=0.01"`` into a key path and a TOML-parsed value.

    The value is read as a TOML value (``0.01``, ``true``, ``[0, 0, 1]``,
    ``"steel"``); anything TOML cannot read is taken as a bare string.
    Raises ValueError (the reason) for text that is no ``key.path=value``.
    """
    if not isinstance(text, str) or "=" not in text:
        raise ValueError(f"expected key.path=value, got {shown(text)}")
    key, value_text = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ValueError(f"expected key.path=value, got an empty key path in {shown(text)}")
    if not _KEY_PATH.fullmatch(key):
        raise ValueError(f"expected a key path like table.key or table[0].key, got {shown(key)}")
    path: list = [name if name else int(index) for name, index in _KEY_PART.findall(key)]
    try:
        document = tomllib.loads(f"v = {value_text}")
    except toml_source.PARSE_ERRORS:
        document = {}
    value = document["v"] if set(document) == {"v"} else value_text
    return path, value


def key_path_text(path) -> str:
    """``["particles", 0, "radius_m"]`` -> ``"particles[0].radius_m"``."""
    text = ""
    for step in path:
        text += f"[{step}]" if isinstance(step, int) else (f".{step}" if text else str(step))
    return text


def _set_value(document: dict, path: list, value) -> str | None:
    """Set ``path`` of ``document`` to ``value`` in place; None, or why there is no such entry."""
    node = document
    for depth, step in enumerate(path):
        here = key_path_text(path[:depth]) or "the scene file"
        last = depth == len(path) - 1
        if isinstance(step, int):
            if not isinstance(node, list):
                return f"no such entry in the scene file: {here} is not an array, so [{step}] does not apply"
            if step >= len(node):
                return (f"no such entry in the scene file: {here} has {len(node)} "
                        f"entr{'y' if len(node) == 1 else 'ies'}")
        elif not isinstance(node, dict):
            return f"no such entry in the scene file: {here} is not a table, so .{step} does not apply"
        if last:
            node[step] = value
        elif isinstance(step, int):
            node = node[step]
        else:
            node = node.setdefault(step, {})
    return None


def _override_problem(document: dict, text) -> tuple[str, str] | None:
    """Apply one ``key=value`` to ``document``; None, or (key path as typed, why not)."""
    try:
        path, value = parse_override(text)
    except ValueError as exc:   # no key path to name: the message shows the text
        return "", str(exc)
    why = _set_value(document, path, value)
    return None if why is None else (key_path_text(path), why)


def apply_overrides(raw: dict, overrides, file: str = "--set") -> dict:
    """Return a copy of ``raw`` with each ``key=value`` override applied (see parse_override).

    Problems are reported as ``file: key path: why`` (``--set: particles[5]: no such entry ...``).
    """
    result = copy.deepcopy(raw)
    problems = []
    for text in overrides:
        problem = _override_problem(result, text)
        if problem:
            problems.append(SceneProblem(file, *problem))
    if problems:
        raise SceneError(problems)
    return result


def _apply_small_form(raw: dict, file: str) -> dict:
    """``raw`` with its own ``[small] set`` overrides applied; a bad one is ``file: small.set[i]: ...``."""
    result = copy.deepcopy(raw)
    problems = []
    for index, text in enumerate(small_overrides(raw)):
        problem = _override_problem(result, text)
        if problem:
            problems.append(SceneProblem(file, f"small.set[{index}]", f"{shown(text)}: {problem[1]}"))
    if problems:
        raise SceneError(problems)
    return result


def read_toml(path: pathlib.Path, name: str | None = None) -> dict:
    """Parse a scene file; a missing, unreadable or malformed file raises SceneError.

    ``name`` is the file as the messages show it (the path as typed; default ``str(path)``).
    """
    path = pathlib.Path(path)
    name = str(path) if name is None else name
    if not path.is_file():
        raise SceneError([SceneProblem(name, "", "scene file does not exist")])
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SceneError([SceneProblem(name, "", f"scene file cannot be read: {exc.strerror or exc}")]) from exc
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise SceneError([SceneProblem(name, "", f"not a UTF-8 text file: byte {exc.start} (line {line}) "
                                                 f"is not UTF-8 ({exc.reason})")]) from exc
    try:
        return toml_source.loads(text)
    except toml_source.TomlSyntaxError as exc:
        raise SceneError([SceneProblem(name, exc.key_path, exc.message)]) from exc


def scene_from_dict(raw: dict, file: str = "<scene>", scene_dir: pathlib.Path | None = None) -> model.Scene:
    """Validate a parsed scene and build its Scene tree; raise SceneError with every problem.

    Checked: the schema (types, ranges, rules), the references across tables
    (materials, files, meshes) and the plausibility of the values
    (:func:`breakdem.scene.plausibility.value_problems`); where the particles
    are placed is checked by :func:`breakdem.scene.plausibility.place_checked`.
    """
    scene_dir = pathlib.Path(scene_dir or ".")
    if not isinstance(raw, dict):
        raise SceneError([SceneProblem(file, "", f"expected a table of tables, got {shown(raw)}")])
    problems, checked = validation.check_structure(raw, file)
    problems += validation.check_references(checked, file, scene_dir)
    if problems:
        raise SceneError(problems)
    resolved = {e["name"]: material_source.resolve(e, scene_dir) for e in checked["materials"]}
    scene = model.from_checked(checked, resolved, file, scene_dir, raw)
    problems = validation.check_breakage_models(scene) + plausibility.value_problems(scene)
    if problems:
        raise SceneError(problems)
    return scene


def small_overrides(raw: dict) -> list[str]:
    """The ``[small] set`` overrides of a parsed scene (empty when there are none)."""
    small = raw.get("small", {})
    values = small.get("set", []) if isinstance(small, dict) else []
    return [v for v in values if isinstance(v, str)] if isinstance(values, list) else []


def load_scene(path, overrides=(), small: bool = False) -> model.Scene:
    """Read, override (``["key.path=value", ...]``) and validate a scene file.

    ``small=True`` applies the scene's own ``[small] set`` overrides first
    (its CI-sized form), then ``overrides``.  Raises :class:`SceneError`
    listing every problem found; nothing runs.  Messages name the file as
    ``path`` was given.
    """
    name = os.fspath(path)
    path = pathlib.Path(path)
    raw = read_toml(path, name)
    if small:
        raw = _apply_small_form(raw, name)
    if overrides:
        raw = apply_overrides(raw, overrides)
    return scene_from_dict(raw, file=name, scene_dir=path.parent)


def _merge_forms(problems: list[SceneProblem], found: list[SceneProblem], small: bool) -> None:
    """Add the problems ``found`` in one form; a small-form one only where the realistic form has none."""
    for p in found:
        if not small:
            problems.append(p)
        elif all(q.path != p.path for q in problems):
            problems.append(SceneProblem(p.file, p.path, p.message + SMALL_FORM))


def _forms(path) -> list[bool]:
    raw = read_toml(pathlib.Path(path), os.fspath(path))
    return [False] + ([True] if small_overrides(raw) else [])


def validate_file(path, overrides=()) -> list[SceneProblem]:
    """The problems of a scene file, in its realistic and (when it has one) small form.

    The particles are not placed here (:func:`check_file` does that too).
    """
    try:
        forms = _forms(path)
    except SceneError as exc:
        return exc.problems
    problems: list[SceneProblem] = []
    for small in forms:
        try:
            load_scene(path, overrides, small=small)
        except SceneError as exc:
            _merge_forms(problems, exc.problems, small)
    return problems


@dataclass
class FileCheck:
    """What ``breakdem validate`` found in a scene file, both forms."""

    problems: list[SceneProblem]                       # the scene is refused when there are any
    warnings: list[SceneProblem] = field(default_factory=list)   # it runs, but perhaps not as meant
    scene: model.Scene | None = None                   # the realistic form, when it has no problems
    particle_count: int = 0                            # its initial particles


def check_file(path, overrides=()) -> FileCheck:
    """Everything ``breakdem validate`` checks, in both forms of the file: :func:`validate_file`,
    then the particles placed and checked (:func:`breakdem.scene.plausibility.place_checked`)."""
    problems = validate_file(path, overrides)
    if problems:
        return FileCheck(problems)
    result = FileCheck([])
    for small in _forms(path):
        scene = load_scene(path, overrides, small=small)
        try:
            placed, warnings = plausibility.place_checked(scene)
        except SceneError as exc:
            _merge_forms(result.problems, exc.problems, small)
            continue
        _merge_forms(result.warnings, warnings, small)
        if not small:
            result.scene, result.particle_count = scene, len(placed)
    if result.problems:
        result.scene = None
    return result
