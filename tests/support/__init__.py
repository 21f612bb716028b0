"""Helpers the tests share (scenes, meshes, packings, named materials, paths); no tests here.

``tests/`` is on ``sys.path`` while pytest runs (the root ``conftest.py`` lives there), so a
test imports them as ``from support.meshes import cube``.
"""
