"""Shepherd battery model with the paper's six parameters.

    V = E0 - R i - K Q/(Q - it) it + A exp(-B it)

it is the charge drawn (A h), i the present current (A). At it = 0 the open-circuit voltage is
E0 + A = 16.8 V for the paper's pack, a full 4S LiPo. The K term diverges as it -> Q, so below a
small fraction of charge left (airframe battery.min_charge_left) the pack is empty and reads 0 V.

`terminal_voltage` reads the airframe's batt_ numbers; `voltage` is the same function compiled
(jit.py) for the kernels (the trim's residual, the endurance), which pass `battery_constants(af)`:
the same names, in a NamedTuple.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from .airframe import Airframe
from .jit import jit


class BatteryConstants(NamedTuple):
    """The airframe's numbers terminal_voltage reads, under the airframe's names."""
    batt_C: float
    batt_min_left: float
    batt_E0: float
    batt_R: float
    batt_K: float
    batt_A: float
    batt_B: float


def battery_constants(af: Airframe) -> BatteryConstants:
    return BatteryConstants(*(float(getattr(af, n)) for n in BatteryConstants._fields))


def terminal_voltage(af: Airframe | BatteryConstants, charge_used_ah: float, current_a: float) -> float:
    q = af.batt_C
    it = max(charge_used_ah, 0.0)
    if it >= q * (1.0 - af.batt_min_left):
        return 0.0
    v = (af.batt_E0 - af.batt_R * current_a - af.batt_K * q / (q - it) * it
         + af.batt_A * math.exp(-af.batt_B * it))
    return max(v, 0.0)


# Compiled for the kernels only: from Python the call into compiled code costs more than the model.
voltage = jit(terminal_voltage)
