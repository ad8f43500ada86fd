"""The interactive viewer (DESIGN §6): ``prepass view``, ``prepass.viewer.Viewer``.

app.py (the window, the lifecycle, engine picture → canvas), input.py (orbit/pan/zoom/fly camera
controls), ui.py (the panel). Needs the ``viewer`` extra (imgui-bundle, and glfw for a desktop
window); rendercanvas comes with wgpu.
"""

from .app import Viewer
from .input import OrbitControls

__all__ = ["OrbitControls", "Viewer"]
