"""International Standard Atmosphere, troposphere (0 to 11 km)."""
from __future__ import annotations

import math

from .constants import STANDARD_GRAVITY

T0 = 288.15          # K, sea-level temperature
P0 = 101325.0        # Pa, sea-level pressure
RHO0 = 1.225         # kg/m^3, sea-level density
LAPSE = 0.0065       # K/m
R_AIR = 287.05287    # J/(kg K)
GAMMA = 1.4
_EXP = STANDARD_GRAVITY / (R_AIR * LAPSE)  # 5.2559


def isa(alt_m: float) -> tuple[float, float, float]:
    """(temperature K, pressure Pa, density kg/m^3) at geopotential altitude alt_m."""
    h = min(max(alt_m, -1000.0), 11000.0)
    t = T0 - LAPSE * h
    p = P0 * (t / T0) ** _EXP
    return t, p, p / (R_AIR * t)


def pressure_altitude(pressure_pa: float) -> float:
    """Altitude (m) at which the ISA has this static pressure: what a barometer reports."""
    return (T0 / LAPSE) * (1.0 - (pressure_pa / P0) ** (1.0 / _EXP))


def speed_of_sound(temp_k: float) -> float:
    return math.sqrt(GAMMA * R_AIR * temp_k)
