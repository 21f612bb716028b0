"""Scene files: the TOML format (:mod:`.schema`), validation, and the Scene tree in SI units.

>>> from breakdem.scene import load_scene
>>> scene = load_scene("scenes/drop_weight_single.toml", overrides=["stop.duration_s=1e-3"])

A bad file raises :class:`SceneError`, whose ``problems`` list every
mistake with the file, the key path and what was expected: the schema's
checks (:mod:`.validation`) and physical plausibility (:mod:`.plausibility`,
which also checks where the particles are placed).  Nothing here imports
Taichi.
"""

from breakdem.scene.errors import SceneError, SceneProblem
from breakdem.scene.loading import apply_overrides, check_file, load_scene, scene_from_dict, validate_file
from breakdem.scene.model import Scene

__all__ = ["Scene", "SceneError", "SceneProblem", "apply_overrides", "check_file", "load_scene",
           "scene_from_dict", "validate_file"]
