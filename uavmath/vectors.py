"""The one 3-vector type of both programs: local NED metres as a plain tuple (cheap, immutable)."""
from __future__ import annotations

import math
import numbers

Vec3 = tuple[float, float, float]


def as_vec3(name: str, v) -> Vec3:
    """Three finite real numbers (north, east, down) as floats, or ValueError naming `name`
    (a bool is not a number of metres)."""
    try:
        values = tuple(v)
    except TypeError:
        raise ValueError(f"{name} must be three numbers (north, east, down), got {v!r}") from None
    if len(values) != 3:
        raise ValueError(f"{name} must have 3 components (north, east, down), got {len(values)}")
    out = []
    for c, x in zip(("north", "east", "down"), values):
        if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(x):
            raise ValueError(f"{name}.{c} must be a finite number of metres, got {x!r}")
        out.append(float(x))
    return (out[0], out[1], out[2])
