"""Validation of the four-element vectors the hot path hands around (U, rotor commands)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from math import isfinite

import numpy as np

from plant.errors import SimulationError

Vector4 = tuple[float, float, float, float]


def four_finite(values: np.ndarray | Sequence[float], what: str,
                context: Callable[[], str] | None = None) -> Vector4:
    """``values`` as four finite Python floats, or :class:`SimulationError` naming ``what``.

    Four Python floats in a list or tuple (the firmware's case, 1000 times a second) are
    checked without a NumPy round trip: a finite sum means every term is finite, and
    only otherwise (or on overflow near 1e308) are the terms looked at one by one.
    ``context()`` (for example units and the time; built only on that error path) is
    appended to the non-finite message.
    """
    if type(values) in (list, tuple) and len(values) == 4:
        a, b, c, d = values
        if type(a) is float and type(b) is float and type(c) is float and type(d) is float:
            if isfinite(a + b + c + d) or (isfinite(a) and isfinite(b) and isfinite(c) and isfinite(d)):
                return a, b, c, d
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SimulationError(f"{what} is not numeric: {values!r}") from exc
    if arr.shape != (4,):
        raise SimulationError(f"{what} must have shape (4,), got {arr.shape}")
    if not np.isfinite(arr).all():
        extra = context() if context is not None else ""
        raise SimulationError(f"{what} must be finite, got {arr.tolist()}{extra}")
    a, b, c, d = arr.tolist()
    return a, b, c, d
