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
