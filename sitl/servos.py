"""Elevon servos: second-order response with rate and travel limits (values assumed, see airframe)."""
from __future__ import annotations

from .airframe import Airframe


def servo_accel(af: Airframe, pos: float, rate: float, command: float) -> float:
    """Angular acceleration of a surface towards its commanded angle (rad/s^2)."""
    wn = af.servo_wn
    acc = wn * wn * (command - pos) - 2.0 * af.servo_zeta * wn * rate
    lim = af.servo_rate_limit
    # At the rate limit the servo cannot go faster: it only decelerates.
    if (rate >= lim and acc > 0.0) or (rate <= -lim and acc < 0.0):
        return 0.0
    return acc


def clamp_servo(af: Airframe, pos: float, rate: float) -> tuple[float, float]:
    """Apply travel and rate limits after an integration step."""
    lim = af.servo_rate_limit
    rate = max(-lim, min(lim, rate))
    t = af.servo_travel
    if pos > t:
        return t, min(rate, 0.0)
    if pos < -t:
        return -t, max(rate, 0.0)
    return pos, rate


def mix_elevons(elevator: float, aileron: float) -> tuple[float, float]:
    """(left, right) surface angles from elevator and aileron angles (rad)."""
    return elevator + aileron, elevator - aileron


def unmix_elevons(left: float, right: float) -> tuple[float, float]:
    """(elevator, aileron) from the two surface angles: the paper's de and da."""
    return 0.5 * (left + right), 0.5 * (left - right)
