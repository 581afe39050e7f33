"""Key specifications for scene files: type, default, allowed range, units, meaning."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

REQUIRED = object()  # sentinel default: the key must be given

# What changing a key does, so that a user can tell a physical parameter from a numerical knob
# (``foam keys`` prints these; every key of the schema has one, a test checks it).
ROLES: dict[str, str] = {
    "physics": "a property of the foam, the fluid or the drive: changing it changes the answer",
    "accuracy": "a numerical or finite-size knob: results converge as it is refined, at a cost",
    "statistics": "run length, samples and seeds: they set the statistical error, not the answer",
    "speed": "changes how fast the answer comes, not what it is",
    "output": "which measurements are made (curve points, scan sizes, event detection)",
}


class SceneError(ValueError):
    """A scene that cannot be run. The message names the key, the value and what is allowed."""


@dataclass(frozen=True)
class Key:
    """One scene key.

    Parameters
    ----------
    kind : {"int", "float", "bool", "str", "pair", "list", "strings"}
        Value type; "pair" is a list of two floats, "list" a non-empty list of floats (the
        bounds then apply to each element), "strings" a list of text values, possibly empty
        (folder paths).
    default : object
        Value used when the key is absent (``REQUIRED`` if it must be given).
    low, high : float, optional
        Inclusive bounds (``low_open``/``high_open`` make them strict).
    choices : tuple of str, optional
        Allowed values of a "str" key.
    units : str
        Units, written into the documentation.
    doc : str
        One line saying what the key means.
    role : str
        One of :data:`ROLES`: whether the key is physics, an accuracy knob, statistics, speed or
        output. Written into the key reference (``foam keys``).
    """

    kind: str
    default: Any = REQUIRED
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    units: str = ""
    doc: str = ""
    role: str = ""

    def allowed(self) -> str:
        """Human-readable description of the allowed values."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        parts = []
        if self.low is not None:
            parts.append(("> " if self.low_open else ">= ") + repr(self.low))
        if self.high is not None:
            parts.append(("< " if self.high_open else "<= ") + repr(self.high))
        base = {
            "pair": "a list of two numbers",
            "list": "a non-empty list of numbers, each",
            "bool": "true or false",
            "strings": "a list of text strings, possibly empty",
        }.get(self.kind, self.kind)
        return base + (" " + " and ".join(parts) if parts else "")

    def check(self, name: str, value: Any) -> Any:
        """Return ``value`` converted to this key's type, or raise SceneError naming ``name``."""
        bad = SceneError(f"{name} = {value!r} is not allowed: expected {self.allowed()}")
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise bad
            return value
        if self.kind == "str":
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise bad
            return value
        if self.kind == "strings":
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise bad
            return list(value)
        if self.kind == "pair":
            if not isinstance(value, (list, tuple)) or len(value) != 2:
                raise bad
            return [float(v) for v in value if self._plain_number(v, bad)]
        if self.kind == "list":
            if not isinstance(value, (list, tuple)) or not value:
                raise bad
            return [self._number(name, v, bad, float) for v in value]
        if self.kind == "int":
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            return self._number(name, value, bad, int)
        return self._number(name, value, bad, float)

    @staticmethod
    def _plain_number(value: Any, bad: SceneError) -> bool:
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise bad
        return True

    def _number(self, name: str, value: Any, bad: SceneError, cast: type) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if cast is int and not isinstance(value, int):
            raise bad
        value = cast(value)
        if isinstance(value, float) and not math.isfinite(value):
            raise bad
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            raise bad
        if self.high is not None and (value > self.high or (self.high_open and value == self.high)):
            raise bad
        return value
