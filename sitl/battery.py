"""Shepherd battery model with the paper's six parameters.

    V = E0 - R i - K Q/(Q - it) it + A exp(-B it)

it is the charge drawn (A h), i the present current (A). At it = 0 the open-circuit voltage is
E0 + A = 16.8 V for the paper's pack, a full 4S LiPo. The K term diverges as it -> Q, so below a
small fraction of charge left (airframe battery.min_charge_left) the pack is empty and reads 0 V.
"""
from __future__ import annotations

import math

from .airframe import Airframe


def terminal_voltage(af: Airframe, charge_used_ah: float, current_a: float) -> float:
    q = af.batt_C
    it = max(charge_used_ah, 0.0)
    if it >= q * (1.0 - af.batt_min_left):
        return 0.0
    v = (af.batt_E0 - af.batt_R * current_a - af.batt_K * q / (q - it) * it
         + af.batt_A * math.exp(-af.batt_B * it))
    return max(v, 0.0)


class Battery:
    """Charge bookkeeping; the voltage is the Shepherd curve at the present charge and current."""

    def __init__(self, af: Airframe, initial_charge_fraction: float = 1.0) -> None:
        if not (math.isfinite(initial_charge_fraction) and 0.0 <= initial_charge_fraction <= 1.0):
            raise ValueError(f"initial_charge_fraction {initial_charge_fraction!r} must be within [0, 1]")
        self.af = af
        self.charge_used_ah = (1.0 - initial_charge_fraction) * af.batt_C
        self.current_a = 0.0

    def step(self, dt: float, current_a: float) -> None:
        self.current_a = current_a
        self.charge_used_ah += current_a * dt / 3600.0

    @property
    def voltage(self) -> float:
        return terminal_voltage(self.af, self.charge_used_ah, self.current_a)

    @property
    def remaining(self) -> float:
        """State of charge, 0..1."""
        return max(0.0, 1.0 - self.charge_used_ah / self.af.batt_C)

    @property
    def empty(self) -> bool:
        return self.voltage <= 0.0
