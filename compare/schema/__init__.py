"""The scene schema: every key a scene file may hold, its type, default, range and units."""

from __future__ import annotations

from .core import CORE_SECTIONS, OPTIONAL_SECTIONS
from .potts import POTTS
from .spec import REQUIRED, Key, SceneError
from .vertex import VERTEX

SECTIONS: dict[str, dict[str, Key]] = {**CORE_SECTIONS, "vertex": VERTEX, "potts": POTTS}
# Model sections are always filled with defaults so that every knob is an explicit key.
OPTIONAL = frozenset(OPTIONAL_SECTIONS)

__all__ = ["SECTIONS", "OPTIONAL", "Key", "SceneError", "REQUIRED"]
