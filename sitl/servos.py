"""Surface servos: second-order response with rate and travel limits (values assumed, see airframe).

`servo_constants(af)` gathers one airframe's servo constants once; `accel` and `clamp` are the
compiled kernels (see jit.py) the dynamics use; `servo_accel` and `clamp_servo` are one-offs.
`surface_constants(af)` holds how the airframe's two surfaces unmix into elevator and aileron
(its layout, uavmath.surfaces).
"""
from __future__ import annotations

from typing import NamedTuple

from uavmath.surfaces import LAYOUTS, Layout, unmix_coefficients

from .airframe import Airframe
from .jit import jit


class ServoConstants(NamedTuple):
    stiffness: float   # 1/s^2, per rad of position error
    damping: float     # 1/s
    rate_limit: float  # rad/s
    travel: float      # rad


class SurfaceConstants(NamedTuple):
    """de = ke1 s1 + ke2 s2, da = ka1 s1 + ka2 s2 for surface angles s1, s2: the layout's unmixing."""
    ke1: float
    ke2: float
    ka1: float
    ka2: float


def surface_layout(af: Airframe) -> Layout:
    return LAYOUTS[af.surface_layout]


def surface_constants(af: Airframe) -> SurfaceConstants:
    return SurfaceConstants(*unmix_coefficients(surface_layout(af)))


def servo_constants(af: Airframe) -> ServoConstants:
    wn = af.servo_wn
    return ServoConstants(wn * wn, 2.0 * af.servo_zeta * wn, float(af.servo_rate_limit),
                          float(af.servo_travel))


@jit
def accel(k: ServoConstants, pos: float, rate: float, command: float) -> float:
    """Angular acceleration of a surface towards its commanded angle (rad/s^2)."""
    acc = k.stiffness * (command - pos) - k.damping * rate
    lim = k.rate_limit
    # At the rate limit the servo cannot go faster: it only decelerates.
    if (rate >= lim and acc > 0.0) or (rate <= -lim and acc < 0.0):
        return 0.0
    return acc


@jit
def clamp(k: ServoConstants, pos: float, rate: float) -> tuple[float, float]:
    """Apply travel and rate limits after an integration step."""
    lim = k.rate_limit
    rate = -lim if rate <= -lim else (rate if rate < lim else lim)
    t = k.travel
    if pos > t:
        return t, (0.0 if rate > 0.0 else rate)
    if pos < -t:
        return -t, (0.0 if rate < 0.0 else rate)
    return pos, rate


def servo_accel(af: Airframe, pos: float, rate: float, command: float) -> float:
    """Angular acceleration of a surface towards its commanded angle (rad/s^2)."""
    return accel(servo_constants(af), pos, rate, command)


def clamp_servo(af: Airframe, pos: float, rate: float) -> tuple[float, float]:
    """Apply travel and rate limits after an integration step."""
    return clamp(servo_constants(af), pos, rate)

