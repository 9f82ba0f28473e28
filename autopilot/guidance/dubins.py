"""Dubins paths between two poses: circle - straight - circle (B&M sec. 11.2) and, for poses
closer than the circles allow, circle - circle - circle.

Geometry is horizontal. Circle directions follow Orbit: +1 right/clockwise, -1 left.
The tangent points are computed directly from the circle geometry rather than from B&M's
angle formulas; the lengths are the same. The CCC words (RLR, LRL) complete Dubins' six
(Dubins 1957): without them two poses closer than about 4 R, a lawnmower's U-turn between
passes less than a turn diameter apart, have no path, and the shortest one is the bulb turn
beyond the pass ends (right, a long left, right) that arrives on the next pass aligned.

Altitude: the start circle and z1 are at the start altitude, z2, z3, the middle and end circles
at the end altitude; a path manager climbs or descends along the straight segment.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from uavmath.rotations import TWO_PI, wrap_2pi

from .paths import Line, Orbit, Path, Vec3, as_vec3

# Arc sweeps within this of 2 pi are rounding noise on a zero-length arc.
_ARC_EPS = 1e-9

_KINDS = {(1, 1): "RSR", (1, -1): "RSL", (-1, 1): "LSR", (-1, -1): "LSL"}
_CCC_KINDS = {1: "RLR", -1: "LRL"}


@dataclass(frozen=True)
class Segment:
    """One piece of a path, flown until the half-plane H(end, end_dir) is crossed."""

    path: Path
    end: Vec3
    end_dir: tuple[float, float]  # unit horizontal direction of travel at `end`
    sweep: float  # radians turned on an arc (0 on a line); above pi the switch must wait


@dataclass(frozen=True)
class DubinsPath:
    """One Dubins path, named as in B&M Algorithm 7/8.

    CSC: H1 = (z1, q1) leaves the start circle, H2 = (z2, q1) the straight segment,
    H3 = (z3, q3) the end circle. CCC: z1 and z2 are where the middle circle touches the start
    and end circles, q1 the direction at z1, straight_length 0.
    """

    kind: str  # "RSR", "RSL", "LSR", "LSL", "RLR" or "LRL"
    length: float  # horizontal length, m
    radius: float
    start_center: Vec3
    start_direction: int  # +1 clockwise (right), -1 counter-clockwise (left)
    end_center: Vec3
    end_direction: int
    z1: Vec3
    q1: Vec3
    z2: Vec3
    z3: Vec3  # end position
    q3: Vec3  # unit end course
    start_arc_rad: float  # sweep flown on the start circle, [0, 2 pi)
    straight_length: float
    end_arc_rad: float  # sweep flown on the end circle, [0, 2 pi)
    middle_center: Vec3 | None = None  # CCC only
    middle_arc_rad: float = 0.0

    def segments(self) -> tuple[Segment, ...]:
        """The pieces to fly in order, zero-length ones left out (a zero arc would otherwise be
        taken for a full circle once the aircraft is slightly past its start)."""
        r = self.radius
        start = Orbit(self.start_center, r, self.start_direction)
        end = Orbit(self.end_center, r, self.end_direction)
        if self.middle_center is not None:
            q2 = _travel(self.end_center, self.end_direction, self.z2, r)
            pieces = [Segment(start, self.z1, self.q1[:2], self.start_arc_rad),
                      Segment(Orbit(self.middle_center, r, -self.start_direction), self.z2, q2,
                              self.middle_arc_rad)]
        else:
            s = self.straight_length
            slope = (self.z2[2] - self.z1[2]) / s if s > 1e-6 else 0.0
            pieces = [Segment(start, self.z1, self.q1[:2], self.start_arc_rad)]
            if s > 1e-6:
                pieces.append(Segment(Line(self.z1, (self.q1[0], self.q1[1], slope)), self.z2, self.q1[:2], 0.0))
        pieces.append(Segment(end, self.z3, self.q3[:2], self.end_arc_rad))
        kept = tuple(p for p in pieces if isinstance(p.path, Line) or p.sweep > 1e-9)
        # Start and end the same pose: nothing to turn, the end's half-plane alone.
        return kept or (Segment(Line(self.z3, self.q3), self.z3, self.q3[:2], 0.0),)


def _center(pn: float, pe: float, chi: float, lam: int, radius: float) -> tuple[float, float]:
    # Right of course chi is course chi + pi/2, i.e. (-sin chi, cos chi) in (north, east).
    return pn - lam * radius * math.sin(chi), pe + lam * radius * math.cos(chi)


def _travel(center, lam: int, point, radius: float) -> tuple[float, float]:
    """Unit direction of travel at `point` on a circle of direction lam."""
    rn, re = (point[0] - center[0]) / radius, (point[1] - center[1]) / radius
    return -lam * re, lam * rn


def _sweep(cn: float, ce: float, lam: int, frm: tuple[float, float], to: tuple[float, float]) -> float:
    """Angle flown on a circle from one point to another in direction lam."""
    a0 = math.atan2(frm[1] - ce, frm[0] - cn)
    a1 = math.atan2(to[1] - ce, to[0] - cn)
    sweep = wrap_2pi(lam * (a1 - a0))
    return 0.0 if sweep > TWO_PI - _ARC_EPS else sweep


def _candidate(ps: Vec3, chi_s: float, pe_: Vec3, chi_e: float, radius: float,
               lam_s: int, lam_e: int) -> DubinsPath | None:
    c1n, c1e = _center(ps[0], ps[1], chi_s, lam_s, radius)
    c2n, c2e = _center(pe_[0], pe_[1], chi_e, lam_e, radius)
    dn, de = c2n - c1n, c2e - c1e
    ell = math.hypot(dn, de)
    theta = math.atan2(de, dn)
    if lam_s == lam_e:
        if ell < 1e-9:  # one circle: the path is the arc from start to end on it
            arc = _sweep(c1n, c1e, lam_s, (ps[0], ps[1]), (pe_[0], pe_[1]))
            q3 = (math.cos(chi_e), math.sin(chi_e), 0.0)
            return DubinsPath(_KINDS[(lam_s, lam_e)], radius * arc, radius, (c1n, c1e, ps[2]), lam_s,
                              (c2n, c2e, pe_[2]), lam_e, pe_, q3, pe_, pe_, q3, arc, 0.0, 0.0)
        alpha, straight = theta, ell
    else:
        if ell < 2.0 * radius:
            return None  # circles overlap: no inner tangent
        straight = math.sqrt(max(0.0, ell * ell - 4.0 * radius * radius))
        # Inner tangent: the centre line is the segment rotated by -lam_s * asin(2R/ell).
        alpha = theta + lam_s * math.asin(2.0 * radius / ell)
    qn, qe = math.cos(alpha), math.sin(alpha)
    rn, re = -qe, qn  # right of the segment
    z1 = (c1n - lam_s * radius * rn, c1e - lam_s * radius * re)
    z2 = (c2n - lam_e * radius * rn, c2e - lam_e * radius * re)
    arc_s = _sweep(c1n, c1e, lam_s, (ps[0], ps[1]), z1)
    arc_e = _sweep(c2n, c2e, lam_e, z2, (pe_[0], pe_[1]))
    return DubinsPath(
        kind=_KINDS[(lam_s, lam_e)],
        length=radius * (arc_s + arc_e) + straight,
        radius=radius,
        start_center=(c1n, c1e, ps[2]),
        start_direction=lam_s,
        end_center=(c2n, c2e, pe_[2]),
        end_direction=lam_e,
        z1=(z1[0], z1[1], ps[2]),
        q1=(qn, qe, 0.0),
        z2=(z2[0], z2[1], pe_[2]),
        z3=pe_,
        q3=(math.cos(chi_e), math.sin(chi_e), 0.0),
        start_arc_rad=arc_s,
        straight_length=straight,
        end_arc_rad=arc_e,
    )


def _ccc_candidates(ps: Vec3, chi_s: float, pe_: Vec3, chi_e: float, radius: float, lam: int):
    """The two circle-circle-circle paths turning lam, -lam, lam (the middle circle on either side
    of the line between the end circles); none when those circles are 4 R or more apart."""
    c1n, c1e = _center(ps[0], ps[1], chi_s, lam, radius)
    c2n, c2e = _center(pe_[0], pe_[1], chi_e, lam, radius)
    dn, de = c2n - c1n, c2e - c1e
    ell = math.hypot(dn, de)
    if not 1e-9 < ell < 4.0 * radius:
        return
    h = math.sqrt(4.0 * radius * radius - 0.25 * ell * ell)
    un, ue = dn / ell, de / ell
    for side in (1, -1):
        c3n = 0.5 * (c1n + c2n) - side * h * ue
        c3e = 0.5 * (c1e + c2e) + side * h * un
        z1 = (0.5 * (c1n + c3n), 0.5 * (c1e + c3e))
        z2 = (0.5 * (c3n + c2n), 0.5 * (c3e + c2e))
        arc_s = _sweep(c1n, c1e, lam, (ps[0], ps[1]), z1)
        arc_m = _sweep(c3n, c3e, -lam, z1, z2)
        arc_e = _sweep(c2n, c2e, lam, z2, (pe_[0], pe_[1]))
        q1 = _travel((c1n, c1e), lam, z1, radius)
        yield DubinsPath(
            kind=_CCC_KINDS[lam], length=radius * (arc_s + arc_m + arc_e), radius=radius,
            start_center=(c1n, c1e, ps[2]), start_direction=lam,
            end_center=(c2n, c2e, pe_[2]), end_direction=lam,
            z1=(z1[0], z1[1], ps[2]), q1=(q1[0], q1[1], 0.0), z2=(z2[0], z2[1], pe_[2]), z3=pe_,
            q3=(math.cos(chi_e), math.sin(chi_e), 0.0),
            start_arc_rad=arc_s, straight_length=0.0, end_arc_rad=arc_e,
            middle_center=(c3n, c3e, pe_[2]), middle_arc_rad=arc_m)


def dubins_candidates(start_pos, start_course: float, end_pos, end_course: float,
                      radius: float) -> dict[str, DubinsPath]:
    """All feasible paths of the six, keyed by kind (of a CCC word's two, the shorter)."""
    ps = as_vec3("start_pos", start_pos)
    pe_ = as_vec3("end_pos", end_pos)
    chi_s, chi_e, radius = float(start_course), float(end_course), float(radius)
    if not math.isfinite(chi_s):
        raise ValueError(f"start_course must be finite, got {start_course!r}")
    if not math.isfinite(chi_e):
        raise ValueError(f"end_course must be finite, got {end_course!r}")
    if not (math.isfinite(radius) and radius > 0.0):
        raise ValueError(f"radius must be finite and > 0, got {radius!r}")
    out = {}
    for (lam_s, lam_e), kind in _KINDS.items():
        path = _candidate(ps, chi_s, pe_, chi_e, radius, lam_s, lam_e)
        if path is not None:
            out[kind] = path
    for lam, kind in _CCC_KINDS.items():
        paths = list(_ccc_candidates(ps, chi_s, pe_, chi_e, radius, lam))
        if paths:
            out[kind] = min(paths, key=lambda p: p.length)
    return out


def dubins_path(start_pos, start_course: float, end_pos, end_course: float, radius: float) -> DubinsPath:
    """Shortest Dubins path; ties go to the first of RSR, RSL, LSR, LSL, RLR, LRL."""
    candidates = dubins_candidates(start_pos, start_course, end_pos, end_course, radius)
    # RSR and LSL always exist (one circle at worst), so this is never empty.
    return min(candidates.values(), key=lambda p: p.length)
