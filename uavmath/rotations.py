"""Attitude conventions, defined once.

Quaternions are (w, x, y, z), scalar first, rotating body-frame vectors into NED.
Euler angles are the aerospace 3-2-1 sequence: yaw psi, pitch theta, roll phi.
"""
from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def wrap_pi(angle: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return wrap_2pi(angle + math.pi) - math.pi


def wrap_2pi(angle: float) -> float:
    """Wrap an angle to [0, 2 pi)."""
    a = angle % TWO_PI
    # a tiny negative angle rounds to exactly 2 pi under %
    return 0.0 if a >= TWO_PI else a


def euler_to_quat(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_to_euler(q0: float, q1: float, q2: float, q3: float) -> tuple[float, float, float]:
    phi = math.atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2))
    s = 2.0 * (q0 * q2 - q3 * q1)
    theta = math.asin(max(-1.0, min(1.0, s)))
    return phi, theta, yaw_of(q0, q1, q2, q3)


def yaw_of(q0: float, q1: float, q2: float, q3: float) -> float:
    """quat_to_euler's yaw alone."""
    return math.atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3))


def quat_normalize(q0: float, q1: float, q2: float, q3: float) -> tuple[float, float, float, float]:
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    return q0 / n, q1 / n, q2 / n, q3 / n


def quat_to_dcm(q0: float, q1: float, q2: float, q3: float) -> tuple[float, ...]:
    """Row-major 3x3 matrix R (9 floats) with v_ned = R @ v_body."""
    return (
        q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 - q0 * q3), 2.0 * (q1 * q3 + q0 * q2),
        2.0 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2.0 * (q2 * q3 - q0 * q1),
        2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    )


def body_to_ned(r: tuple[float, ...], x: float, y: float, z: float) -> tuple[float, float, float]:
    return (
        r[0] * x + r[1] * y + r[2] * z,
        r[3] * x + r[4] * y + r[5] * z,
        r[6] * x + r[7] * y + r[8] * z,
    )


def ned_to_body(r: tuple[float, ...], n: float, e: float, d: float) -> tuple[float, float, float]:
    return (
        r[0] * n + r[3] * e + r[6] * d,
        r[1] * n + r[4] * e + r[7] * d,
        r[2] * n + r[5] * e + r[8] * d,
    )
