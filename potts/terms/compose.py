"""The composed delta: every known term has a slot; an empty slot (None) is compiled out.

``composed_delta(..., boundary, area_term, drive, wall)`` takes one parameter tuple per slot of
``SLOTS``, or ``None`` for a term the scene does not list. Its numba implementation is chosen at
compile time from the argument *types* (an ``@overload``): a NoneType slot gets a function that
returns the constant 0.0, which LLVM folds away, so an absent term is not in the machine code,
and the whole composition is inlined into the sweep. The sweep itself is a module-level function,
so ``cache=True`` stores one specialisation per pattern of Nones on disk.

Two simpler designs were measured and dropped: a fold of closures over the term kernels compiles
the same code, but numba keys a closure's disk cache on its cells and a captured dispatcher
pickles with a per-process id (every run recompiled, the cache grew); and a plain ``@njit``
composition with ``if slot is not None`` branches is not inlined (``inline="always"`` defeats the
pruning), which halved the attempt rate.

The area slot has two kernels: a parameter tuple of three (a channel's medium label last) selects
``area_delta_with_medium``, by type too.

To add a term: add its name to ``SLOTS``, its kernel to ``_KERNELS``, one argument here and one
``params[k]`` where ``metropolis_sweep`` calls this function.
"""

from __future__ import annotations

from numba import njit, types
from numba.extending import overload

from .area import area_delta, area_delta_with_medium
from .boundary import boundary_delta
from .drive import drive_delta
from .wall import wall_delta

SLOTS = ("boundary", "area", "drive", "wall")
_KERNELS = (boundary_delta, area_delta, drive_delta, wall_delta)
# The area slot's kernel when the parameters name a medium (held in a tuple so that the plain
# version reaches it through ``.py_func`` only, like the others).
_MEDIUM_AREA = (area_delta_with_medium,)


@njit(inline="always")
def _absent(padded, centre, area, sum_x, sum_y, y, x, old, new, params):
    return 0.0


def composed_delta(
    padded, centre, area, sum_x, sum_y, y, x, old, new, boundary, area_term, drive, wall
):
    """Sum of the deltas of the filled slots (plain-Python version, used by the reference)."""
    total = 0.0
    for slot, params in enumerate((boundary, area_term, drive, wall)):
        kernel = _KERNELS[slot]
        if slot == 1 and params is not None and len(params) == 3:
            kernel = _MEDIUM_AREA[0]
        if params is not None:
            total += kernel.py_func(padded, centre, area, sum_x, sum_y, y, x, old, new, params)
    return total


@overload(composed_delta, inline="always")
def _composed_delta_for_types(
    padded, centre, area, sum_x, sum_y, y, x, old, new, boundary, area_term, drive, wall
):
    first, second, third, fourth = (
        _absent if isinstance(slot, (types.NoneType, types.Omitted)) else kernel
        for slot, kernel in zip((boundary, area_term, drive, wall), _KERNELS, strict=True)
    )
    if isinstance(area_term, types.BaseTuple) and len(area_term) == 3:
        second = area_delta_with_medium

    def implementation(
        padded, centre, area, sum_x, sum_y, y, x, old, new, boundary, area_term, drive, wall
    ):
        return (
            first(padded, centre, area, sum_x, sum_y, y, x, old, new, boundary)
            + second(padded, centre, area, sum_x, sum_y, y, x, old, new, area_term)
            + third(padded, centre, area, sum_x, sum_y, y, x, old, new, drive)
            + fourth(padded, centre, area, sum_x, sum_y, y, x, old, new, wall)
        )

    return implementation
