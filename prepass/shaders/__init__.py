"""Shader library: composition with includes and a line map, and the WGSL files themselves."""

from .compose import SHADER_ROOT, Composed, compose, list_shaders, map_compile_error, shader_module

__all__ = ["SHADER_ROOT", "Composed", "compose", "list_shaders", "map_compile_error", "shader_module"]
