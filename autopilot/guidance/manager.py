"""Path managers: turn a waypoint list into the path segment to follow at each step.

All three share one interface:
    update(position_ned, ahead_ned=None) -> Line | Orbit
                                           applies every switch whose condition holds, so a
                                           zero-length segment is skipped within one call; a
                                           switch into or out of an arc is judged at ahead_ned
                                           (where the aircraft will be once its bank has changed),
                                           one between lines at position_ned (a straight-through
                                           waypoint is reached where it is, as ArduPlane's
                                           turn_distance does for a leg without a turn)
    active_index                           index of the waypoint being flown towards
    reached                                indices reached so far, in order, each once
    drain_events() -> list[int]            indices reached since the previous drain
    finished                               True once the last waypoint is reached

Conventions:
- waypoint 0 is where the first leg starts; it is never "reached" (to fly to it first,
  put the current position in front of it). Indices 1..N-1 are each reached exactly once.
- After the last waypoint the last straight line is continued; what to do next (loiter,
  RTL) is the mission layer's decision.
- Switching geometry is horizontal (altitude errors never block a switch); lines carry
  the altitude slope between waypoints, orbits fly at their waypoint's altitude.
"""
from __future__ import annotations

import math

from .dubins import DubinsPath, dubins_path
from .paths import Line, Orbit, Path, Vec3, as_vec3

# Consecutive waypoints closer than this horizontally are treated as duplicates.
MIN_LEG_M = 1e-3
# Turns below this are straight through (no fillet); within this of pi, a reversal.
_ANGLE_EPS = 1e-6


def _in_half_plane(pn: float, pe: float, z: Vec3, qn: float, qe: float) -> bool:
    """p in H(z, q) = {p : (p - z) . q >= 0}, horizontally."""
    return (pn - z[0]) * qn + (pe - z[1]) * qe >= 0.0


def _lead(here: tuple[float, float], ahead: tuple[float, float], turn: float) -> tuple[float, float]:
    """The point a switch into or out of an arc of `turn` radians is judged at: `ahead`, brought
    in for turns under 90 deg in proportion (a small turn needs little bank, as ArduPlane's
    turn_distance shrinks with the turn angle)."""
    k = min(1.0, abs(turn) / (0.5 * math.pi))
    return here[0] + k * (ahead[0] - here[0]), here[1] + k * (ahead[1] - here[1])


def _position(position_ned) -> tuple[float, float]:
    pn, pe, pd = as_vec3("position_ned", position_ned)
    return pn, pe


def _waypoints(waypoints) -> tuple[Vec3, ...]:
    wps = tuple(as_vec3(f"waypoint {i}", w) for i, w in enumerate(waypoints))
    if len(wps) < 2:
        raise ValueError(f"need at least 2 waypoints, got {len(wps)}")
    for i in range(len(wps) - 1):
        a, b = wps[i], wps[i + 1]
        if math.hypot(b[0] - a[0], b[1] - a[1]) < MIN_LEG_M:
            raise ValueError(f"waypoints {i} and {i + 1} coincide horizontally (duplicate waypoint?)")
    return wps


def _leg(a: Vec3, b: Vec3) -> tuple[Line, float, float, float]:
    """Line from a to b, its horizontal unit direction and horizontal length."""
    dn, de = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dn, de)
    return Line(a, (b[0] - a[0], b[1] - a[1], b[2] - a[2])), dn / length, de / length, length


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return value


class _Progress:
    """Reached-waypoint bookkeeping shared by the managers."""

    def __init__(self) -> None:
        self._reached: list[int] = []
        self._events: list[int] = []
        self._finished = False

    def _mark(self, index: int) -> None:
        self._reached.append(index)
        self._events.append(index)

    @property
    def reached(self) -> tuple[int, ...]:
        return tuple(self._reached)

    def drain_events(self) -> list[int]:
        events, self._events = self._events, []
        return events

    @property
    def finished(self) -> bool:
        return self._finished


class RadiusSwitchManager(_Progress):
    """Fly the line from the previous to the next waypoint; switch within switch_radius of it.

    This is the switching logic of Wang et al. (2021). A radius switch alone never fires if
    the aircraft misses the circle (wind, short legs), and it would fly on forever; with
    switch_when_passed (default) it also switches once the aircraft crosses the plane
    through the waypoint normal to the leg. On a well-tracked leg the circle is always hit
    first, so the fallback does not change the paper's behaviour.
    """

    def __init__(self, waypoints, switch_radius: float, switch_when_passed: bool = True) -> None:
        super().__init__()
        self.waypoints = _waypoints(waypoints)
        self.switch_radius = _positive("switch_radius", switch_radius)
        self.switch_when_passed = bool(switch_when_passed)
        self._legs = [_leg(self.waypoints[k], self.waypoints[k + 1]) for k in range(len(self.waypoints) - 1)]
        self._i = 1

    @property
    def active_index(self) -> int:
        return self._i

    def update(self, position_ned, ahead_ned=None) -> Line:
        pn, pe = _position(position_ned)   # (lines only: no arc to lead)
        while self._advance(pn, pe):
            pass
        return self._legs[self._i - 1][0]

    def _advance(self, pn: float, pe: float) -> bool:
        if self._finished:
            return False
        i = self._i
        _, qn, qe, _ = self._legs[i - 1]
        w = self.waypoints[i]
        close = math.hypot(pn - w[0], pe - w[1]) <= self.switch_radius
        passed = self.switch_when_passed and _in_half_plane(pn, pe, w, qn, qe)
        if not (close or passed):
            return False
        self._mark(i)
        if i < len(self.waypoints) - 1:
            self._i = i + 1
        else:
            self._finished = True
        return True


class FilletManager(_Progress):
    """B&M Algorithm 6: lines joined by fillet arcs of radius turn_radius, half-plane switching.

    On leg i-1 -> i the line is flown until the half-plane at the fillet's entry point, then
    the fillet orbit until the half-plane at its exit point on leg i -> i+1; waypoint i is
    reported reached at that exit. The last waypoint is reached on crossing the half-plane
    through it normal to the last leg.

    Degenerate inputs:
    - collinear waypoint (no turn): no fillet, switch on the half-plane through the waypoint;
    - 180-degree reversal: ValueError (no fillet exists; use DubinsManager or add a waypoint);
    - fillets that do not fit on a leg (entry + exit tangent lengths > leg length):
      ValueError naming the leg, because the aircraft would switch before reaching the leg;
    - with max_tangent, a fillet that starts farther than that before its waypoint: ValueError.
    """

    _LINE, _ORBIT = 1, 2

    def __init__(self, waypoints, turn_radius: float, max_tangent: float = math.inf) -> None:
        super().__init__()
        self.waypoints = wps = _waypoints(waypoints)
        self.turn_radius = radius = _positive("turn_radius", turn_radius)
        self._legs = [_leg(wps[k], wps[k + 1]) for k in range(len(wps) - 1)]
        # Per interior waypoint: (orbit, entry point, exit point, tangent length) or None.
        self._fillets: list[tuple[Orbit, Vec3, Vec3, float] | None] = [None] * len(wps)
        self._turns = [0.0] * len(wps)   # heading change at each waypoint, rad
        for i in range(1, len(wps) - 1):
            self._fillets[i] = self._fillet(i)
            if self._fillets[i] is not None and self._fillets[i][3] > max_tangent:
                raise ValueError(f"waypoint {i}: the fillet starts {self._fillets[i][3]:.1f} m before it, "
                                 f"more than max_tangent {max_tangent:g} m")
        for k, (_, _, _, length) in enumerate(self._legs):
            need = sum(f[3] for f in (self._fillets[k], self._fillets[k + 1]) if f is not None)
            if need > length + 1e-9:
                raise ValueError(
                    f"leg {k}->{k + 1} is {length:.1f} m long but its fillets need {need:.1f} m "
                    f"with turn_radius {radius:g} m: reduce the radius or space the waypoints")
        self._i = 1
        self._state = self._LINE

    def _fillet(self, i: int) -> tuple[Orbit, Vec3, Vec3, float] | None:
        _, an, ae, _ = self._legs[i - 1]
        _, bn, be, _ = self._legs[i]
        cross = an * be - ae * bn
        turn = math.atan2(abs(cross), an * bn + ae * be)  # heading change at waypoint i
        if turn < _ANGLE_EPS:
            return None
        if turn > math.pi - _ANGLE_EPS:
            raise ValueError(
                f"waypoint {i}: legs {i - 1}->{i} and {i}->{i + 1} reverse direction (180-degree turn); "
                "no fillet exists: use DubinsManager or add an intermediate waypoint")
        varrho = math.pi - turn  # angle between the legs (B&M's varrho)
        w = self.waypoints[i]
        r = self.turn_radius
        tangent = r / math.tan(0.5 * varrho)
        bn_, be_ = an - bn, ae - be
        bnorm = math.hypot(bn_, be_)
        off = r / math.sin(0.5 * varrho)
        center = (w[0] - off * bn_ / bnorm, w[1] - off * be_ / bnorm, w[2])
        orbit = Orbit(center, r, 1 if cross > 0.0 else -1)
        z_in = (w[0] - tangent * an, w[1] - tangent * ae, w[2])
        z_out = (w[0] + tangent * bn, w[1] + tangent * be, w[2])
        self._turns[i] = turn
        return orbit, z_in, z_out, tangent

    @property
    def active_index(self) -> int:
        return self._i

    def update(self, position_ned, ahead_ned=None) -> Path:
        here = _position(position_ned)
        ahead = here if ahead_ned is None else _position(ahead_ned)
        while self._advance(here, ahead):
            pass
        if self._state == self._ORBIT:
            return self._fillets[self._i][0]
        return self._legs[self._i - 1][0]

    def _advance(self, here: tuple[float, float], ahead: tuple[float, float]) -> bool:
        if self._finished:
            return False
        i = self._i
        fillet = self._fillets[i]
        if fillet is not None:
            ahead = _lead(here, ahead, self._turns[i])
        if self._state == self._ORBIT:
            _, nn, ne, _ = self._legs[i]
            if not _in_half_plane(*ahead, fillet[2], nn, ne):
                return False
            self._mark(i)
            self._i, self._state = i + 1, self._LINE
            return True
        _, qn, qe, _ = self._legs[i - 1]
        if fillet is not None:
            if not _in_half_plane(*ahead, fillet[1], qn, qe):
                return False
            self._state = self._ORBIT
            return True
        # Last waypoint, or straight through: switch on the plane through the waypoint.
        if not _in_half_plane(*here, self.waypoints[i], qn, qe):
            return False
        self._mark(i)
        if i == len(self.waypoints) - 1:
            self._finished = True
        else:
            self._i = i + 1
        return True


class DubinsManager(_Progress):
    """B&M Algorithm 8: follow the Dubins path between consecutive poses (n, e, d, course_rad).

    Each path is its segments (dubins.Segment: circle, straight, circle, or three circles),
    each flown until the half-plane at its end; pose i is reached on leaving its last segment.
    B&M wait on H(z, -q) before H(z, q) so that an arc longer than pi is not cut short; here
    that wait is used only for such arcs, and zero-length arcs are left out, because after a
    switch the aircraft is already slightly past the start point and a zero arc would otherwise
    cost a full circle. After the last pose the straight line along its course is continued.

    Any two poses have a path (the CCC words join poses closer than B&M's 3 R); raises
    ValueError if fewer than 2 poses, or a pose is not finite, naming it.
    """

    def __init__(self, poses, turn_radius: float) -> None:
        super().__init__()
        self.turn_radius = _positive("turn_radius", turn_radius)
        parsed = []
        for i, pose in enumerate(poses):
            try:
                n, e, d, chi = (float(x) for x in pose)
            except (TypeError, ValueError):
                raise ValueError(f"pose {i} must be (north, east, down, course_rad), got {pose!r}") from None
            if not all(math.isfinite(x) for x in (n, e, d, chi)):
                raise ValueError(f"pose {i} must be finite, got {pose!r}")
            parsed.append((n, e, d, chi))
        if len(parsed) < 2:
            raise ValueError(f"need at least 2 poses, got {len(parsed)}")
        self.poses = tuple(parsed)
        self.paths: tuple[DubinsPath, ...] = tuple(
            dubins_path(a[:3], a[3], b[:3], b[3], self.turn_radius) for a, b in zip(parsed, parsed[1:]))
        end = self.paths[-1]
        self._final_line = Line(end.z3, end.q3)
        self._i = 1
        self._enter()

    def _enter(self) -> None:
        """Start the Dubins path towards pose self._i."""
        self._path = self.paths[self._i - 1]
        self._segments = self._path.segments()
        self._k = 0
        self._waiting = self._segments[0].sweep > math.pi

    @property
    def active_index(self) -> int:
        return self._i

    @property
    def active_dubins_path(self) -> DubinsPath:
        return self._path

    def update(self, position_ned, ahead_ned=None) -> Path:
        here = _position(position_ned)
        ahead = here if ahead_ned is None else _position(ahead_ned)
        while self._advance(here, ahead):
            pass
        if self._finished:
            return self._final_line
        return self._segments[self._k].path

    def _advance(self, here: tuple[float, float], ahead: tuple[float, float]) -> bool:
        if self._finished:
            return False
        seg = self._segments[self._k]
        nxt = self._segments[self._k + 1] if self._k + 1 < len(self._segments) else None
        arcs = [x.sweep for x in (seg, nxt) if x is not None and isinstance(x.path, Orbit)]
        pn, pe = _lead(here, ahead, max(arcs)) if arcs else here
        qn, qe = seg.end_dir
        if self._waiting:
            if not _in_half_plane(pn, pe, seg.end, -qn, -qe):
                return False
            self._waiting = False
            return True
        if not _in_half_plane(pn, pe, seg.end, qn, qe):
            return False
        if self._k + 1 < len(self._segments):
            self._k += 1
            self._waiting = self._segments[self._k].sweep > math.pi
            return True
        self._mark(self._i)
        if self._i == len(self.poses) - 1:
            self._finished = True
        else:
            self._i += 1
            self._enter()
        return True
