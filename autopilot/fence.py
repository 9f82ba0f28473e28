"""Geofence and rally points in home's local NED frame, from validated fence and rally plans.

Semantics (MAVLink's, which include ArduPilot's as the one-group case):
- Inclusion zones (polygons and circles) carry an inclusion group (param2). The vehicle must be
  inside every inclusion zone of at least one group. ArduPilot ignores param2, so all its zones
  are group 0: inside all of them.
- The vehicle must be outside every exclusion zone.
- A boundary is a line of zero width and belongs to the allowed side for both kinds of zone
  (within BOUNDARY_TOL_M, which absorbs the rounding of the geodetic conversions): a point on a
  boundary is no breach and is at distance 0. So `breach(p) is None` exactly when
  `distance_to_boundary(p) >= 0`.
- Geometry is horizontal; altitude limits (ArduPilot's FENCE_ALT_MAX / FENCE_ALT_MIN, above home)
  are separate optional arguments, as they are parameters and not fence items.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Iterable, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavmath.geodesy import Home
from uavmath.vectors import Vec3, as_vec3

from .mission import (CIRCLE_COMMANDS, FENCE, INCLUSION_COMMANDS, POLYGON_COMMANDS, RALLY, MissionItem,
                      validate_plan)

BOUNDARY_TOL_M = 1e-6
# AC_Fence's fence names, in the order its messages list them.
FENCE_NAMES = ("Max Alt", "Circle", "Polygon", "Min Alt")


def fence_message(names: Sequence[str], word: str) -> str:
    """AC_Fence::print_fence_message: "Polygon fence breached", "Max Alt and Polygon fences
    breached", "Max Alt, Circle and Polygon fences disabled"."""
    names = list(names)
    listed = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
    return f"{listed} fence{'s' if len(names) > 1 else ''} {word}"


def _snap(sd: float) -> float:
    return 0.0 if abs(sd) <= BOUNDARY_TOL_M else sd


def _segment_distance(pn: float, pe: float, a, b) -> float:
    dn, de = b[0] - a[0], b[1] - a[1]
    ll = dn * dn + de * de
    t = 0.0 if ll == 0.0 else max(0.0, min(1.0, ((pn - a[0]) * dn + (pe - a[1]) * de) / ll))
    return math.hypot(pn - (a[0] + t * dn), pe - (a[1] + t * de))


@dataclass(frozen=True)
class PolygonZone:
    inclusion: bool
    index: int  # among the polygons of the same kind (inclusion or exclusion), from 0
    vertices: tuple[tuple[float, float], ...]  # (n, e) metres
    group: int = 0
    seqs: tuple[int, int] = (0, 0)  # first and last item seq, for messages

    @property
    def label(self) -> str:
        kind = "inclusion" if self.inclusion else "exclusion"
        return f"{kind} polygon {self.index} (seq {self.seqs[0]}-{self.seqs[1]})"

    def signed_distance(self, pn: float, pe: float) -> float:
        """Metres to the boundary: positive inside, negative outside, 0 on it."""
        v = self.vertices
        d = min(_segment_distance(pn, pe, v[k - 1], v[k]) for k in range(len(v)))
        if d <= BOUNDARY_TOL_M:
            return 0.0
        # Ray casting towards +e; the half-open test counts a vertex on the ray once.
        inside = False
        for k in range(len(v)):
            (an, ae), (bn, be) = v[k - 1], v[k]
            if (an > pn) != (bn > pn):
                e_cross = ae + (pn - an) * (be - ae) / (bn - an)
                if pe < e_cross:
                    inside = not inside
        return d if inside else -d


@dataclass(frozen=True)
class CircleZone:
    inclusion: bool
    index: int
    center: tuple[float, float]  # (n, e) metres
    radius_m: float
    group: int = 0
    seq: int = 0

    @property
    def label(self) -> str:
        return f"{'inclusion' if self.inclusion else 'exclusion'} circle {self.index} (seq {self.seq})"

    def signed_distance(self, pn: float, pe: float) -> float:
        return _snap(self.radius_m - math.hypot(pn - self.center[0], pe - self.center[1]))


Zone = PolygonZone | CircleZone


def _optional_limit(name: str, v) -> float | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number of metres above home or None, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class Fence:
    zones: tuple[Zone, ...] = ()
    return_point: Vec3 | None = None  # NED; the fence's own, used when no rally point applies
    alt_max_m: float | None = None  # above home
    alt_min_m: float | None = None  # above home
    _groups: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "zones", tuple(self.zones))
        object.__setattr__(self, "alt_max_m", _optional_limit("alt_max_m", self.alt_max_m))
        object.__setattr__(self, "alt_min_m", _optional_limit("alt_min_m", self.alt_min_m))
        if self.alt_max_m is not None and self.alt_min_m is not None and self.alt_min_m >= self.alt_max_m:
            raise ValueError(f"alt_min_m {self.alt_min_m:g} must be below alt_max_m {self.alt_max_m:g}")
        if self.return_point is not None:
            object.__setattr__(self, "return_point", as_vec3("return_point", self.return_point))
        groups: dict[int, list[Zone]] = {}
        for z in self.zones:
            if z.inclusion:
                groups.setdefault(z.group, []).append(z)
        object.__setattr__(self, "_groups", groups)

    @classmethod
    def from_items(cls, items: Iterable[MissionItem], home: Home, *,
                   alt_max_m: float | None = None, alt_min_m: float | None = None) -> "Fence":
        """The fence a fence plan describes, in `home`'s NED frame. Refuses (ValueError) a plan
        validate_plan would refuse."""
        items = list(items)
        problems = validate_plan(items, FENCE, len(items))
        if problems:
            raise ValueError("fence plan refused: " + "; ".join(str(p) for p in problems))
        zones: list[Zone] = []
        counts = {"polygon": [0, 0], "circle": [0, 0]}  # [exclusion, inclusion] counters
        return_point = None
        i = 0
        while i < len(items):
            it = items[i]
            inclusion = it.command in INCLUSION_COMMANDS
            group = int(it.param2) if inclusion else 0
            if it.command in POLYGON_COMMANDS:
                n = int(it.param1)
                verts = tuple(v.position_ned(home)[:2] for v in items[i:i + n])
                c = counts["polygon"]
                zones.append(PolygonZone(inclusion, c[inclusion], verts, group, (it.seq, it.seq + n - 1)))
                c[inclusion] += 1
                i += n
                continue
            if it.command in CIRCLE_COMMANDS:
                c = counts["circle"]
                center = it.position_ned(home)[:2]
                zones.append(CircleZone(inclusion, c[inclusion], center, it.param1, group, it.seq))
                c[inclusion] += 1
            elif it.command == mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT:
                return_point = it.position_ned(home)
            i += 1
        return cls(tuple(zones), return_point, alt_max_m, alt_min_m)

    def _inclusion_margin(self, pn: float, pe: float) -> tuple[float, list[tuple[int, list[str]]]]:
        """(max over groups of min over the group's zones of signed distance, per-group failures)."""
        if not self._groups:
            return math.inf, []
        best = -math.inf
        failures = []
        for g in sorted(self._groups):
            sds = [(z.signed_distance(pn, pe), z) for z in self._groups[g]]
            best = max(best, min(sd for sd, _ in sds))
            failures.append((g, [f"outside {z.label}" for sd, z in sds if sd < 0.0]))
        return best, failures

    def breach(self, pos_ned: Sequence[float]) -> str | None:
        """Why `pos_ned` is outside the fence, or None when it is inside (or on a boundary)."""
        pn, pe, pd = as_vec3("pos_ned", pos_ned)
        reasons: list[str] = []
        margin, failures = self._inclusion_margin(pn, pe)
        if margin < 0.0:
            if len(failures) == 1:
                reasons.extend(failures[0][1])
            else:
                reasons.append("outside every inclusion group: " + "; ".join(
                    f"group {g}: {', '.join(f)}" for g, f in failures))
        for z in self.zones:
            if not z.inclusion and z.signed_distance(pn, pe) > 0.0:
                reasons.append(f"inside {z.label}")
        alt = -pd
        if self.alt_max_m is not None and alt > self.alt_max_m:
            reasons.append(f"altitude {alt:.1f} m above home is over the {self.alt_max_m:g} m maximum")
        if self.alt_min_m is not None and alt < self.alt_min_m:
            reasons.append(f"altitude {alt:.1f} m above home is under the {self.alt_min_m:g} m minimum")
        return "; ".join(reasons) or None

    def breached_types(self, pos_ned: Sequence[float]) -> list[str]:
        """The fences `pos_ned` breaches, named and ordered as ArduPilot's AC_Fence names them: the
        altitude limits are "Max Alt" and "Min Alt", and every zone of the fence plan (polygons and
        circles alike, as AC_PolyFence_loader holds them) is the "Polygon" fence."""
        pn, pe, pd = as_vec3("pos_ned", pos_ned)
        alt = -pd
        margin, _ = self._inclusion_margin(pn, pe)
        in_exclusion = any(not z.inclusion and z.signed_distance(pn, pe) > 0.0 for z in self.zones)
        found = {"Max Alt": self.alt_max_m is not None and alt > self.alt_max_m,
                 "Polygon": margin < 0.0 or in_exclusion,
                 "Min Alt": self.alt_min_m is not None and alt < self.alt_min_m}
        return [name for name in FENCE_NAMES if found.get(name)]

    def configured_types(self) -> list[str]:
        """The fences this one holds, in ArduPilot's names and order."""
        found = {"Max Alt": self.alt_max_m is not None, "Polygon": bool(self.zones),
                 "Min Alt": self.alt_min_m is not None}
        return [name for name in FENCE_NAMES if found.get(name)]

    def distance_to_boundary(self, pos_ned: Sequence[float]) -> float:
        """Signed metres to the nearest fence boundary that matters: positive inside, negative when
        breached, 0 on a boundary, inf with no fence at all. Exact for one zone and inside an
        intersection of zones; where unions are involved (several groups, or leaving an exclusion
        near another one) it is the max/min composition of the zone distances: always the right
        sign, its magnitude a lower bound."""
        pn, pe, pd = as_vec3("pos_ned", pos_ned)
        d, _ = self._inclusion_margin(pn, pe)
        for z in self.zones:
            if not z.inclusion:
                d = min(d, -z.signed_distance(pn, pe))
        alt = -pd
        if self.alt_max_m is not None:
            d = min(d, self.alt_max_m - alt)
        if self.alt_min_m is not None:
            d = min(d, alt - self.alt_min_m)
        return d


def rally_points(items: Iterable[MissionItem], home: Home) -> list[Vec3]:
    """The rally plan's points in `home`'s NED frame; ValueError for a plan validate_plan refuses."""
    items = list(items)
    problems = validate_plan(items, RALLY, len(items))
    if problems:
        raise ValueError("rally plan refused: " + "; ".join(str(p) for p in problems))
    return [it.position_ned(home) for it in items]


def nearest_rally(pos_ned: Sequence[float], points: Iterable[Sequence[float]],
                  home_ned: Sequence[float] = (0.0, 0.0, 0.0)) -> Vec3:
    """Where RTL goes: the rally point or home nearest `pos_ned`, horizontally (as ArduPilot
    measures it). Home wins a tie."""
    pn, pe, _ = as_vec3("pos_ned", pos_ned)
    best = as_vec3("home_ned", home_ned)
    best_d = math.hypot(best[0] - pn, best[1] - pe)
    for k, p in enumerate(points):
        p = as_vec3(f"rally point {k}", p)
        d = math.hypot(p[0] - pn, p[1] - pe)
        if d < best_d:
            best, best_d = p, d
    return best
