"""Scene basics: meshes, materials, lights and the camera, in arrays."""

from .camera import CAMERA_MODELS, Camera, CameraLook, CameraModel, PhysicalCamera, look_at, perspective_reverse_z
from .lights import LightSet
from .materials import Material
from .mesh import Mesh
from .morph import Morph
from .particles import Particles
from .scene import Scene, trs_matrix
from .skin import Skin

__all__ = ["CAMERA_MODELS", "Camera", "CameraLook", "CameraModel", "LightSet", "Material", "Mesh", "Morph", "Particles", "PhysicalCamera",
           "Scene", "Skin", "look_at", "perspective_reverse_z", "trs_matrix"]
