"""prepass — a Light Pre-Pass real-time rendering engine for Python on WebGPU.

    import prepass
    scene = prepass.default_scene().scene
    result = prepass.render(scene, size=(1280, 720), outputs=("color", "hdr"))
    result["color"]   # (720, 1280, 4) uint8

See the README and the docs/ folder (in the source repository and distribution) for the renderers,
the shader library and the scene file schema.
"""

from . import geometry  # prepass.geometry.box(...), as the docs write it
from .api import cut, get_renderer, render, render_to_file, view_image, with_camera
from .assets import SceneFile, load_scene_file, parse_scene_text
from .assets.default_scene import default_scene
from .errors import GPUError, NoAdapterError, ParameterError, PrepassError, SceneFileError, ShaderError
from .renderers import RENDERERS, create_renderer
from .scene import CAMERA_MODELS, Camera, Material, Mesh, Morph, PhysicalCamera, Scene, Skin

__version__ = "0.1.0"

__all__ = [
    "CAMERA_MODELS", "Camera", "GPUError", "Material", "Mesh", "Morph", "NoAdapterError", "ParameterError", "PhysicalCamera",
    "PrepassError", "RENDERERS",
    "Scene", "SceneFile", "SceneFileError", "ShaderError", "Skin", "create_renderer", "cut", "default_scene", "get_renderer",
    "geometry", "load_scene_file", "parse_scene_text", "render", "render_to_file", "view_image", "with_camera",
]
