"""Vector-field path following, Beard & McLain ch. 10 (eq. 10.5-10.8 lines, 10.14 orbits).

The follower commands a ground-track *course*, not a heading, so it is wind-aware by
construction: the course loop closes on measured course and the heading/course difference
(crab angle) falls out of that loop. Only the orbit roll feed-forward needs the wind.

Cross-track errors are signed the same way for lines and orbits: positive when the aircraft
is to the right of the direction of travel, so a fillet (line -> orbit -> line) gives a
continuous trace in the logs.
"""
from __future__ import annotations

import math

from uavmath.constants import STANDARD_GRAVITY
from uavmath.rotations import wrap_pi

from .paths import GuidanceCommand, Line, Orbit, Path

# Smallest cos(course - heading) used in the roll feed-forward: keeps it finite when the
# wind is nearly as strong as the airspeed (the roll limiter clamps the result anyway).
_MIN_COS_CRAB = 0.1


def _position(position_ned) -> tuple[float, float, float]:
    pn, pe, pd = position_ned
    pn, pe, pd = float(pn), float(pe), float(pd)
    if not (math.isfinite(pn) and math.isfinite(pe) and math.isfinite(pd)):
        raise ValueError(f"position_ned must be finite, got {position_ned!r}")
    return pn, pe, pd


def _check(name: str, value: float, positive: bool = False) -> float:
    value = float(value)
    if not math.isfinite(value) or (positive and value <= 0.0):
        raise ValueError(f"{name} must be finite{' and > 0' if positive else ''}, got {value!r}")
    return value


def _check_chi_inf(chi_inf_rad: float) -> float:
    chi_inf_rad = float(chi_inf_rad)
    # B&M's convergence proof needs 0 < chi_inf <= pi/2.
    if not (0.0 < chi_inf_rad <= 0.5 * math.pi):
        raise ValueError(f"chi_inf_rad must be in (0, pi/2], got {chi_inf_rad!r}")
    return chi_inf_rad


def line_cross_track_error(line: Line, position_ned) -> float:
    """Signed horizontal distance from the line, metres, positive right of its direction."""
    pn, pe, _ = _position(position_ned)
    rn, re, _ = line.origin
    qn, qe, _ = line.direction
    qh = math.hypot(qn, qe)
    return (-(qe / qh) * (pn - rn) + (qn / qh) * (pe - re))


def orbit_cross_track_error(orbit: Orbit, position_ned) -> float:
    """Signed radial error, metres, positive right of the direction of travel.

    Clockwise orbit: positive inside; counter-clockwise: positive outside.
    """
    pn, pe, _ = _position(position_ned)
    cn, ce, _ = orbit.center
    return orbit.direction * (orbit.radius - math.hypot(pn - cn, pe - ce))


def cross_track_error(path: Path, position_ned) -> float:
    if isinstance(path, Line):
        return line_cross_track_error(path, position_ned)
    if isinstance(path, Orbit):
        return orbit_cross_track_error(path, position_ned)
    raise TypeError(f"path must be a Line or an Orbit, got {type(path).__name__}")


def follow_line(
    line: Line,
    position_ned,
    chi_inf_rad: float,
    k_path: float,
    course_rad: float | None = None,
) -> GuidanceCommand:
    """Course and altitude commands to converge onto and follow `line`.

    chi_c = chi_q - chi_inf (2/pi) atan(k_path e_py)      (B&M eq. 10.8)
    chi_inf: approach angle far from the line; k_path [1/m]: sharpness of the transition.
    With course_rad, chi_q (and so chi_c) is unwrapped to within pi of the current course,
    so an unwrapped course loop never turns the long way; without it chi_c is in [-pi, pi).

    Altitude follows the line's slope (B&M eq. 10.5), but uses the *signed* along-track
    distance so that it stays right behind the origin too (B&M's norm loses the sign).
    """
    chi_inf_rad = _check_chi_inf(chi_inf_rad)
    k_path = _check("k_path", k_path, positive=True)
    pn, pe, _ = _position(position_ned)
    rn, re, rd = line.origin
    qn, qe, qd = line.direction

    chi_q = math.atan2(qe, qn)
    if course_rad is not None:
        course_rad = _check("course_rad", course_rad)
        chi_q = course_rad + wrap_pi(chi_q - course_rad)
    en, ee = pn - rn, pe - re
    e_py = -math.sin(chi_q) * en + math.cos(chi_q) * ee
    chi_c = chi_q - chi_inf_rad * (2.0 / math.pi) * math.atan(k_path * e_py)
    if course_rad is None:
        chi_c = wrap_pi(chi_c)

    qh = math.hypot(qn, qe)
    along = (en * qn + ee * qe) / qh
    altitude = -rd - along * qd / qh
    return GuidanceCommand(course_rad=chi_c, altitude_m=altitude, roll_ff_rad=0.0)


def orbit_roll_feedforward(
    orbit: Orbit,
    groundspeed: float,
    course_rad: float,
    wind_ned=(0.0, 0.0, 0.0),
    airspeed: float | None = None,
    g: float = STANDARD_GRAVITY,
) -> float:
    """Bank angle that holds the orbit in steady wind: phi = lambda atan(Vg^2 / (g R cos(chi - psi))).

    From the coordinated turn chi_dot = g tan(phi) cos(chi - psi) / Vg with chi_dot = Vg / R.
    The crab chi - psi comes from the wind triangle: with `airspeed`, from the crosswind
    component sin(chi - psi) = w_perp / Va; without it, from the air-relative velocity
    (ground velocity minus wind), which assumes zero sideslip.
    """
    vg = _check("groundspeed", groundspeed)
    if vg < 0.0:
        raise ValueError(f"groundspeed must be >= 0, got {vg!r}")
    chi = _check("course_rad", course_rad)
    wn, we, _ = (float(x) for x in wind_ned)
    if not (math.isfinite(wn) and math.isfinite(we)):
        raise ValueError(f"wind_ned must be finite, got {wind_ned!r}")
    g = _check("g", g, positive=True)
    c_chi, s_chi = math.cos(chi), math.sin(chi)
    if airspeed is not None:
        va = _check("airspeed", airspeed, positive=True)
        s = (-wn * s_chi + we * c_chi) / va
        cos_crab = math.sqrt(max(0.0, 1.0 - s * s))
    else:
        van, vae = vg * c_chi - wn, vg * s_chi - we
        va = math.hypot(van, vae)
        # No air-relative velocity: heading is undefined, assume no crab.
        cos_crab = 1.0 if va < 1e-6 else (van * c_chi + vae * s_chi) / va
    cos_crab = max(_MIN_COS_CRAB, cos_crab)
    return orbit.direction * math.atan(vg * vg / (g * orbit.radius * cos_crab))


def min_turn_radius(airspeed: float, wind_speed: float, max_bank_rad: float, g: float = STANDARD_GRAVITY) -> float:
    """Smallest orbit or fillet radius flyable everywhere on the circle in steady wind.

    The feed-forward bank Vg^2 / (g R cos(chi - psi)) peaks downwind, where it is
    (Va + W)^2 / (g R); this keeps it within max_bank_rad.
    """
    va = _check("airspeed", airspeed, positive=True)
    w = _check("wind_speed", wind_speed)
    if w < 0.0:
        raise ValueError(f"wind_speed must be >= 0, got {w!r}")
    if not 0.0 < max_bank_rad < 0.5 * math.pi:
        raise ValueError(f"max_bank_rad must be in (0, pi/2), got {max_bank_rad!r}")
    return (va + w) ** 2 / (_check("g", g, positive=True) * math.tan(max_bank_rad))


def follow_orbit(
    orbit: Orbit,
    position_ned,
    k_orbit: float,
    groundspeed: float,
    course: float,
    wind_ned=(0.0, 0.0, 0.0),
    airspeed: float | None = None,
    g: float = STANDARD_GRAVITY,
) -> GuidanceCommand:
    """Course, altitude and roll feed-forward to converge onto and fly `orbit`.

    chi_c = varphi + lambda (pi/2 + atan(k_orbit (d - R) / R))      (B&M eq. 10.14)
    varphi (angle of the aircraft seen from the centre) is unwrapped near the current
    course as in B&M, so on and near the orbit chi_c stays close to the course; far off it
    chi_c can differ by more than pi, so the course loop must wrap its error (wrap_error).
    k_orbit is dimensionless (radial error in orbit radii). The altitude is the centre's.
    The roll feed-forward (orbit_roll_feedforward) is always applied, as in B&M.
    """
    k_orbit = _check("k_orbit", k_orbit, positive=True)
    chi = _check("course", course)
    pn, pe, _ = _position(position_ned)
    cn, ce, cd = orbit.center
    rho, lam = orbit.radius, orbit.direction

    dn, de = pn - cn, pe - ce
    dist = math.hypot(dn, de)
    varphi = chi + wrap_pi(math.atan2(de, dn) - chi)
    chi_c = varphi + lam * (0.5 * math.pi + math.atan(k_orbit * (dist - rho) / rho))
    roll_ff = orbit_roll_feedforward(orbit, groundspeed, chi, wind_ned, airspeed, g)
    return GuidanceCommand(course_rad=chi_c, altitude_m=-cd, roll_ff_rad=roll_ff)


class PathFollower:
    """Follower with its gains fixed at construction, dispatching on the path type."""

    def __init__(self, chi_inf_rad: float, k_path: float, k_orbit: float, g: float = STANDARD_GRAVITY) -> None:
        self.chi_inf_rad = _check_chi_inf(chi_inf_rad)
        self.k_path = _check("k_path", k_path, positive=True)
        self.k_orbit = _check("k_orbit", k_orbit, positive=True)
        self.g = _check("g", g, positive=True)

    def update(
        self,
        path: Path,
        position_ned,
        course_rad: float,
        groundspeed: float,
        wind_ned=(0.0, 0.0, 0.0),
        airspeed: float | None = None,
    ) -> GuidanceCommand:
        if isinstance(path, Line):
            return follow_line(path, position_ned, self.chi_inf_rad, self.k_path, course_rad)
        if isinstance(path, Orbit):
            if airspeed is not None and not airspeed > 0.0:
                airspeed = None  # at rest (an orbit mode chosen on the ground): crab from the ground velocity
            return follow_orbit(path, position_ned, self.k_orbit, groundspeed, course_rad,
                                wind_ned, airspeed, self.g)
        raise TypeError(f"path must be a Line or an Orbit, got {type(path).__name__}")
