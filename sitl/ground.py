"""Belly contact with flat ground at home altitude, and crash detection.

Each contact point is a spring-damper pushing up along NED down, with smoothed Coulomb friction
opposing the point's horizontal velocity. A crash is declared, and the state frozen, when the
aircraft meets the ground too fast or at an attitude it does not survive (limits in the airframe).
"""
from __future__ import annotations

import math

from .airframe import Airframe

_FRICTION_SMOOTHING = 0.05  # m/s: below this slip speed friction fades linearly, avoiding chatter


def ground_loads(af: Airframe, x, r: tuple[float, ...]) -> tuple[float, float, float, float, float, float, bool]:
    """(Fx, Fy, Fz, L, M, N) in body axes from all contact points, and whether any point touches."""
    pd = x[2]
    p, q, rr = x[10], x[11], x[12]
    u, v, w = x[3], x[4], x[5]
    fx = fy = fz = mx = my = mz = 0.0
    touching = False
    k, c, mu = af.ground_stiffness, af.ground_damping, af.ground_friction
    for bx, by, bz in af.contact_points:
        depth = pd + r[6] * bx + r[7] * by + r[8] * bz
        if depth <= 0.0:
            continue
        touching = True
        # velocity of the point, body then NED
        pu = u + q * bz - rr * by
        pv = v + rr * bx - p * bz
        pw = w + p * by - q * bx
        vn = r[0] * pu + r[1] * pv + r[2] * pw
        ve = r[3] * pu + r[4] * pv + r[5] * pw
        vd = r[6] * pu + r[7] * pv + r[8] * pw
        normal = k * depth + c * vd
        if normal <= 0.0:
            continue
        slip = math.sqrt(vn * vn + ve * ve)
        scale = mu * normal / max(slip, _FRICTION_SMOOTHING)
        f_n, f_e, f_d = -scale * vn, -scale * ve, -normal
        # NED -> body
        gx = r[0] * f_n + r[3] * f_e + r[6] * f_d
        gy = r[1] * f_n + r[4] * f_e + r[7] * f_d
        gz = r[2] * f_n + r[5] * f_e + r[8] * f_d
        fx += gx; fy += gy; fz += gz
        mx += by * gz - bz * gy
        my += bz * gx - bx * gz
        mz += bx * gy - by * gx
    return fx, fy, fz, mx, my, mz, touching


def touching(af: Airframe, x) -> bool:
    """Whether any contact point is at or below the ground (cheap check, no loads)."""
    from uavmath.rotations import quat_to_dcm
    r = quat_to_dcm(x[6], x[7], x[8], x[9])
    pd = x[2]
    return any(pd + r[6] * bx + r[7] * by + r[8] * bz > 0.0 for bx, by, bz in af.contact_points)


def crash_reason(af: Airframe, sink_rate: float, roll: float, pitch: float) -> str | None:
    """Why touching the ground in this condition destroys the aircraft, or None if it survives."""
    if sink_rate > af.crash_sink_rate:
        return f"impact at {sink_rate:.1f} m/s sink rate (limit {af.crash_sink_rate:.1f})"
    if abs(roll) > af.crash_bank:
        return f"ground contact at {math.degrees(roll):.0f} deg bank (limit {math.degrees(af.crash_bank):.0f})"
    if pitch < -af.crash_pitch_down:
        return f"ground contact at {math.degrees(pitch):.0f} deg pitch (limit -{math.degrees(af.crash_pitch_down):.0f})"
    return None


def resting_depth(af: Airframe) -> float:
    """CG height (as NED down, negative) at which the flat belly carries the weight statically."""
    lowest = max(pz for _, _, pz in af.contact_points)
    n = len(af.contact_points)
    return -lowest + af.mass * 9.80665 / (n * af.ground_stiffness)
