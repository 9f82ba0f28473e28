"""Elevon servos: second-order response with rate and travel limits (values assumed, see airframe).

`Servos(af)` holds one airframe's servo constants, built once by the simulator; `servo_accel` is
the same model as a one-off function.
"""
from __future__ import annotations

from .airframe import Airframe


class Servos:
    def __init__(self, af: Airframe) -> None:
        wn = af.servo_wn
        self.stiffness = wn * wn                 # 1/s^2, per rad of position error
        self.damping = 2.0 * af.servo_zeta * wn  # 1/s
        self.rate_limit = af.servo_rate_limit
        self.travel = af.servo_travel

    def accel(self, pos: float, rate: float, command: float) -> float:
        """Angular acceleration of a surface towards its commanded angle (rad/s^2)."""
        acc = self.stiffness * (command - pos) - self.damping * rate
        lim = self.rate_limit
        # At the rate limit the servo cannot go faster: it only decelerates.
        if (rate >= lim and acc > 0.0) or (rate <= -lim and acc < 0.0):
            return 0.0
        return acc

    def clamp(self, pos: float, rate: float) -> tuple[float, float]:
        """Apply travel and rate limits after an integration step."""
        lim = self.rate_limit
        rate = -lim if rate <= -lim else (rate if rate < lim else lim)
        t = self.travel
        if pos > t:
            return t, (0.0 if rate > 0.0 else rate)
        if pos < -t:
            return -t, (0.0 if rate < 0.0 else rate)
        return pos, rate


def servo_accel(af: Airframe, pos: float, rate: float, command: float) -> float:
    """Angular acceleration of a surface towards its commanded angle (rad/s^2)."""
    return Servos(af).accel(pos, rate, command)


def clamp_servo(af: Airframe, pos: float, rate: float) -> tuple[float, float]:
    """Apply travel and rate limits after an integration step."""
    return Servos(af).clamp(pos, rate)


def mix_elevons(elevator: float, aileron: float) -> tuple[float, float]:
    """(left, right) surface angles from elevator and aileron angles (rad)."""
    return elevator + aileron, elevator - aileron


def unmix_elevons(left: float, right: float) -> tuple[float, float]:
    """(elevator, aileron) from the two surface angles: the paper's de and da."""
    return 0.5 * (left + right), 0.5 * (left - right)
