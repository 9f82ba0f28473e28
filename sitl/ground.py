"""Belly contact with the ground, and crash detection.

The ground under the aircraft is a level plane at `ground_d` (NED down about home, m: 0 is home's
altitude, negative where the terrain rises above home's), held over a wind step by the executive,
which looks the terrain up once per step (simulator.py): a few metres of flight per step, on
terrain sampled every 30 m or more.

Each contact point is a spring-damper pushing up along NED down, with smoothed Coulomb friction
opposing the point's horizontal velocity. A crash is declared, and the state frozen, when the
aircraft meets the ground too fast or at an attitude it does not survive (limits in the airframe).

`ground_constants(af)` gathers one airframe's contact points and constants once; `contact_loads` and
`any_touching` are the compiled kernels (see jit.py); `ground_loads` and `touching` are one-offs.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from uavmath.constants import STANDARD_GRAVITY

from .airframe import Airframe
from .jit import jit
from .rigid_body import dcm
from .state import I_P, I_PD, I_Q, I_Q0, I_Q1, I_Q2, I_Q3, I_R, I_U, I_V, I_W

_FRICTION_SMOOTHING = 0.05  # m/s: below this slip speed friction fades linearly, avoiding chatter


class GroundConstants(NamedTuple):
    points: tuple[tuple[float, float, float], ...]  # body-axis contact points, m
    k: float            # N/m per point
    c: float            # N s/m per point
    mu: float           # friction coefficient
    clear_above: float  # NED down (m) above which no point can touch


def ground_constants(af: Airframe) -> GroundConstants:
    points = tuple((float(x), float(y), float(z)) for x, y, z in af.contact_points)
    # No point is further than `reach` from the CG, so a point's depth is at most pd + |R| reach,
    # where |R| (the DCM's scale, |q|^2) is 1 after normalisation and within a hair of it at the
    # RK4 stages. Above `clear_above` (a margin of 2: |q|^2 < 2 always) no point can touch and the
    # loops are skipped; the result is exactly what they would give.
    reach = max(math.sqrt(x * x + y * y + z * z) for x, y, z in points)
    return GroundConstants(points, float(af.ground_stiffness), float(af.ground_damping),
                           float(af.ground_friction), -2.0 * reach)


@jit
def contact_loads(g: GroundConstants, x, r, ground_d: float = 0.0):
    """(Fx, Fy, Fz, L, M, N) in body axes from all contact points, and whether any point touches.
    x is the state, r the body->NED rotation of its quaternion, ground_d the ground's down."""
    pd = x[I_PD] - ground_d  # (exactly x[I_PD] on level ground at home: x - 0.0 is x)
    if pd < g.clear_above:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False
    p, q, rr = x[I_P], x[I_Q], x[I_R]
    u, v, w = x[I_U], x[I_V], x[I_W]
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = r
    fx = fy = fz = mx = my = mz = 0.0
    touching = False
    k, c, mu = g.k, g.c, g.mu
    for bx, by, bz in g.points:
        depth = pd + r6 * bx + r7 * by + r8 * bz
        if depth <= 0.0:
            continue
        touching = True
        # velocity of the point, body then NED
        pu = u + q * bz - rr * by
        pv = v + rr * bx - p * bz
        pw = w + p * by - q * bx
        vn = r0 * pu + r1 * pv + r2 * pw
        ve = r3 * pu + r4 * pv + r5 * pw
        vd = r6 * pu + r7 * pv + r8 * pw
        normal = k * depth + c * vd
        if normal <= 0.0:
            continue
        slip = math.sqrt(vn * vn + ve * ve)
        scale = mu * normal / max(slip, _FRICTION_SMOOTHING)
        f_n, f_e, f_d = -scale * vn, -scale * ve, -normal
        # NED -> body
        gx = r0 * f_n + r3 * f_e + r6 * f_d
        gy = r1 * f_n + r4 * f_e + r7 * f_d
        gz = r2 * f_n + r5 * f_e + r8 * f_d
        fx += gx
        fy += gy
        fz += gz
        mx += by * gz - bz * gy
        my += bz * gx - bx * gz
        mz += bx * gy - by * gx
    return fx, fy, fz, mx, my, mz, touching


@jit
def any_touching(g: GroundConstants, x, ground_d: float = 0.0) -> bool:
    """Whether any contact point of state x is at or below the ground (cheap check, no loads)."""
    pd = x[I_PD] - ground_d
    if pd < g.clear_above:
        return False
    r = dcm(x[I_Q0], x[I_Q1], x[I_Q2], x[I_Q3])
    r6, r7, r8 = r[6], r[7], r[8]
    for bx, by, bz in g.points:
        if pd + r6 * bx + r7 * by + r8 * bz > 0.0:
            return True
    return False


def ground_loads(af: Airframe, x, r: tuple[float, ...]) -> tuple[float, float, float, float, float, float, bool]:
    """(Fx, Fy, Fz, L, M, N) in body axes from all contact points, and whether any point touches."""
    return contact_loads(ground_constants(af), tuple(map(float, x)), tuple(map(float, r)))


def touching(af: Airframe, x) -> bool:
    """Whether any contact point is at or below the ground (cheap check, no loads)."""
    return any_touching(ground_constants(af), tuple(map(float, x)))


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
    return -lowest + af.mass * STANDARD_GRAVITY / (n * af.ground_stiffness)
