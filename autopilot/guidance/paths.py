"""Path segments handed from a path manager to the path follower, and the follower's output.

Frames: local NED metres; courses from north, clockwise positive; altitude h = -down.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from uavmath.vectors import Vec3, as_vec3

# Below this horizontal length a direction has no usable course.
_MIN_HORIZONTAL = 1e-9


@dataclass(frozen=True)
class Line:
    """Straight line through `origin` along `direction`.

    `direction` is normalised on construction; it must have a horizontal component
    (a vertical line has no course to follow).
    """

    origin: Vec3
    direction: Vec3

    def __post_init__(self) -> None:
        origin = as_vec3("Line origin", self.origin)
        qn, qe, qd = as_vec3("Line direction", self.direction)
        if math.hypot(qn, qe) < _MIN_HORIZONTAL:
            raise ValueError(f"Line direction {self.direction!r} has no horizontal component")
        norm = math.sqrt(qn * qn + qe * qe + qd * qd)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "direction", (qn / norm, qe / norm, qd / norm))

    @property
    def course_rad(self) -> float:
        """Course of the line in [-pi, pi]."""
        return math.atan2(self.direction[1], self.direction[0])


@dataclass(frozen=True)
class Orbit:
    """Horizontal circle at the centre's altitude; direction +1 clockwise, -1 counter-clockwise."""

    center: Vec3
    radius: float
    direction: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", as_vec3("Orbit center", self.center))
        radius = float(self.radius)
        if not (math.isfinite(radius) and radius > 0.0):
            raise ValueError(f"Orbit radius must be finite and > 0, got {self.radius!r}")
        if self.direction not in (1, -1):
            raise ValueError(f"Orbit direction must be +1 (clockwise) or -1 (counter-clockwise), got {self.direction!r}")
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "direction", int(self.direction))


Path = Line | Orbit


class GuidanceCommand(NamedTuple):
    """Commands for the course and altitude loops.

    course_rad is a ground-track course (wind-aware by construction); the course loop turns
    it into roll, so the heading/course difference (crab) never needs to be commanded.
    roll_ff_rad is added to the course loop's roll output (non-zero on orbits).
    """

    course_rad: float
    altitude_m: float
    roll_ff_rad: float = 0.0
