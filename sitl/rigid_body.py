"""6-DOF rigid-body equations of motion: flat earth, NED position, body velocity, quaternion attitude.

State: the first 13 slots of the simulator's state (state.py), pn pe pd | u v w (body, m/s) |
q0 q1 q2 q3 (body->NED) | p q r (body, rad/s).
Rotational dynamics use the full inertia tensor: omega_dot = J^-1 (M - omega x J omega).
"""
from __future__ import annotations

from typing import NamedTuple

from uavmath.rotations import quat_normalize, quat_to_dcm

from .airframe import Airframe
from .jit import jit
from .state import I_P, I_Q, I_Q0, I_Q1, I_Q2, I_Q3, I_R, I_U, I_V, I_W

# The attitude conventions of uavmath, compiled for the kernels (the Python versions stay as they
# are for everyone else: calling a compiled function from Python costs more than these do).
dcm = jit(quat_to_dcm)
normalized = jit(quat_normalize)


class Inertia(NamedTuple):
    """The inertia tensor and its inverse, as 9 floats each (row major)."""
    mass: float
    j: tuple[float, ...]
    j_inv: tuple[float, ...]
    rotor_inertia: float


def inertia_of(af: Airframe, rotor_inertia: float = 0.0) -> Inertia:
    j = (af.Ixx, -af.Ixy, -af.Ixz,
         -af.Ixy, af.Iyy, -af.Iyz,
         -af.Ixz, -af.Iyz, af.Izz)
    j = tuple(float(v) for v in j)
    return Inertia(float(af.mass), j, _inverse3(j), float(rotor_inertia))


def _inverse3(m: tuple[float, ...]) -> tuple[float, ...]:
    a, b, c, d, e, f, g, h, i = m
    co = (e * i - f * h, -(d * i - f * g), d * h - e * g,
          -(b * i - c * h), a * i - c * g, -(a * h - b * g),
          b * f - c * e, -(a * f - c * d), a * e - b * d)
    det = a * co[0] + b * co[1] + c * co[2]
    # inverse = adjugate / det, adjugate = transpose of cofactors
    return (co[0] / det, co[3] / det, co[6] / det,
            co[1] / det, co[4] / det, co[7] / det,
            co[2] / det, co[5] / det, co[8] / det)


@jit
def rigid_body_derivative(inertia: Inertia, x, r, fx: float, fy: float, fz: float,
                          mx: float, my: float, mz: float, rotor_omega: float = 0.0):
    """Time derivative of the rigid body's 13 slots (in state order) under body forces (N) and moments (N m), a tuple.

    r is the body->NED rotation of x's quaternion (passed in because the caller already has it).
    rotor_omega adds the propeller's angular momentum (spinning about +x) to the gyroscopic terms.
    """
    u, v, w = x[I_U], x[I_V], x[I_W]
    q0, q1, q2, q3 = x[I_Q0], x[I_Q1], x[I_Q2], x[I_Q3]
    p, q, rr = x[I_P], x[I_Q], x[I_R]
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = r
    m = inertia.mass
    j0, j1, j2, j3, j4, j5, j6, j7, j8 = inertia.j
    hx = j0 * p + j1 * q + j2 * rr + inertia.rotor_inertia * rotor_omega
    hy = j3 * p + j4 * q + j5 * rr
    hz = j6 * p + j7 * q + j8 * rr
    tx = mx - (q * hz - rr * hy)
    ty = my - (rr * hx - p * hz)
    tz = mz - (p * hy - q * hx)
    i0, i1, i2, i3, i4, i5, i6, i7, i8 = inertia.j_inv
    return (
        r0 * u + r1 * v + r2 * w,
        r3 * u + r4 * v + r5 * w,
        r6 * u + r7 * v + r8 * w,
        rr * v - q * w + fx / m,
        p * w - rr * u + fy / m,
        q * u - p * v + fz / m,
        -0.5 * (p * q1 + q * q2 + rr * q3),
        0.5 * (p * q0 + rr * q2 - q * q3),
        0.5 * (q * q0 - rr * q1 + p * q3),
        0.5 * (rr * q0 + q * q1 - p * q2),
        i0 * tx + i1 * ty + i2 * tz,
        i3 * tx + i4 * ty + i5 * tz,
        i6 * tx + i7 * ty + i8 * tz,
    )
