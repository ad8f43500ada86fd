"""Assets: loading scenes from files (see :mod:`prepass.assets.scenefile` for the schema)."""

from .scenefile import RENDERERS, SceneFile, load_scene_file, parse_scene_text

__all__ = ["RENDERERS", "SceneFile", "load_scene_file", "parse_scene_text"]
