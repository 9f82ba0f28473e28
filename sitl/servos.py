"""Elevon servos: second-order response with rate and travel limits (values assumed, see airframe).

`servo_constants(af)` gathers one airframe's servo constants once; `accel` and `clamp` are the
compiled kernels (see jit.py) the dynamics use; `servo_accel` and `clamp_servo` are one-offs.
"""
from __future__ import annotations

from typing import NamedTuple

from .airframe import Airframe
from .jit import jit


class ServoConstants(NamedTuple):
    stiffness: float   # 1/s^2, per rad of position error
    damping: float     # 1/s
    rate_limit: float  # rad/s
    travel: float      # rad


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


def mix_elevons(elevator: float, aileron: float) -> tuple[float, float]:
    """(left, right) surface angles from elevator and aileron angles (rad)."""
    return elevator + aileron, elevator - aileron


def unmix_elevons(left: float, right: float) -> tuple[float, float]:
    """(elevator, aileron) from the two surface angles: the paper's de and da."""
    return 0.5 * (left + right), 0.5 * (left - right)
