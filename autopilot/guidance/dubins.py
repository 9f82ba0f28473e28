"""Dubins paths (circle - straight - circle) between two poses, Beard & McLain sec. 11.2.

Geometry is horizontal. Circle directions follow Orbit: +1 right/clockwise, -1 left.
The tangent points are computed directly from the circle geometry rather than from B&M's
angle formulas; the lengths are the same.

Altitude: the start circle and z1 are at the start altitude, z2, z3 and the end circle at
the end altitude; a path manager climbs or descends along the straight segment.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from uavmath.rotations import TWO_PI, wrap_2pi

from .paths import Vec3, as_vec3

# Arc sweeps within this of 2 pi are rounding noise on a zero-length arc.
_ARC_EPS = 1e-9

_KINDS = {(1, 1): "RSR", (1, -1): "RSL", (-1, 1): "LSR", (-1, -1): "LSL"}


@dataclass(frozen=True)
class DubinsPath:
    """One Dubins path, named as in B&M Algorithm 7/8.

    Half-planes used for switching: H1 = (z1, q1) leave the start circle,
    H2 = (z2, q1) leave the straight segment, H3 = (z3, q3) leave the end circle.
    """

    kind: str  # "RSR", "RSL", "LSR" or "LSL"
    length: float  # horizontal length, m
    radius: float
    start_center: Vec3
    start_direction: int  # +1 clockwise (right), -1 counter-clockwise (left)
    end_center: Vec3
    end_direction: int
    z1: Vec3  # tangent point where the straight segment leaves the start circle
    q1: Vec3  # unit horizontal direction of the straight segment
    z2: Vec3  # tangent point where the straight segment joins the end circle
    z3: Vec3  # end position
    q3: Vec3  # unit end course
    start_arc_rad: float  # sweep flown on the start circle, [0, 2 pi)
    straight_length: float
    end_arc_rad: float  # sweep flown on the end circle, [0, 2 pi)


def _center(pn: float, pe: float, chi: float, lam: int, radius: float) -> tuple[float, float]:
    # Right of course chi is course chi + pi/2, i.e. (-sin chi, cos chi) in (north, east).
    return pn - lam * radius * math.sin(chi), pe + lam * radius * math.cos(chi)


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
        if ell < 1e-9:
            return None  # same circle; cannot happen once the 3R rule holds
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


def dubins_candidates(start_pos, start_course: float, end_pos, end_course: float,
                      radius: float) -> dict[str, DubinsPath]:
    """All feasible paths of the four (RSR, RSL, LSR, LSL), keyed by kind.

    Raises ValueError when the ends are closer than 3 radii horizontally: B&M Algorithm 7
    requires it, and below it the half-plane switching of Algorithm 8 is not reliable.
    """
    ps = as_vec3("start_pos", start_pos)
    pe_ = as_vec3("end_pos", end_pos)
    chi_s, chi_e, radius = float(start_course), float(end_course), float(radius)
    if not math.isfinite(chi_s):
        raise ValueError(f"start_course must be finite, got {start_course!r}")
    if not math.isfinite(chi_e):
        raise ValueError(f"end_course must be finite, got {end_course!r}")
    if not (math.isfinite(radius) and radius > 0.0):
        raise ValueError(f"radius must be finite and > 0, got {radius!r}")
    dist = math.hypot(pe_[0] - ps[0], pe_[1] - ps[1])
    if dist < 3.0 * radius:
        raise ValueError(
            f"end_pos is {dist:.1f} m from start_pos, closer than 3 x radius = {3.0 * radius:.1f} m")
    out = {}
    for (lam_s, lam_e), kind in _KINDS.items():
        path = _candidate(ps, chi_s, pe_, chi_e, radius, lam_s, lam_e)
        if path is not None:
            out[kind] = path
    return out


def dubins_path(start_pos, start_course: float, end_pos, end_course: float, radius: float) -> DubinsPath:
    """Shortest Dubins path; ties go to the first of RSR, RSL, LSR, LSL."""
    candidates = dubins_candidates(start_pos, start_course, end_pos, end_course, radius)
    # With the 3R rule RSR and LSL always exist, so this is never empty.
    return min(candidates.values(), key=lambda p: p.length)
