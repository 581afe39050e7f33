"""foamflow's comparison layer: scenes, the shared foam builder, and both models side by side.

``compare`` is the only package that knows both ``vertex`` and ``potts``.
"""

from .api import MODELS, RunResult, run
from .scene import Scene, SceneError, load_scene

__all__ = ["run", "RunResult", "MODELS", "Scene", "SceneError", "load_scene"]
