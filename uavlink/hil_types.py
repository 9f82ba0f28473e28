"""The HIL contract's data, in SI: what the simulator's ground truth and sensors say.

Both ends agree on these shapes. The simulator samples its sensors into them and encodes them as
HIL_SENSOR and HIL_GPS (sitl/hil.py); the autopilot decodes HIL_STATE_QUATERNION, HIL_SENSOR and
HIL_GPS back into them (autopilot/hil.py). MAVLink's units exist only in those two modules.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple


class HilState(NamedTuple):
    """Ground truth as HIL_STATE_QUATERNION carries it."""
    time_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float                               # AMSL
    vel_ned: tuple[float, float, float]        # m/s, over the ground
    quat: tuple[float, float, float, float]    # body to NED, scalar first
    rates: tuple[float, float, float]          # body p, q, r, rad/s
    airspeed: float                            # m/s, true


@dataclass(frozen=True)
class GpsFix:
    time_s: float            # when the fix was valid (the reading arrives gps_latency later)
    lat_deg: float
    lon_deg: float
    alt_m: float             # AMSL
    vel_ned: tuple[float, float, float]
    eph_m: float
    epv_m: float
    fix_type: int = 3
    satellites: int = 12


class SensorReadings(NamedTuple):
    time_s: float
    accel: tuple[float, float, float]   # body, m/s^2, specific force
    gyro: tuple[float, float, float]    # body, rad/s
    mag: tuple[float, float, float]     # body, tesla
    abs_pressure_pa: float
    diff_pressure_pa: float
    temperature_k: float
    pressure_alt_m: float
    gps: GpsFix | None                  # the latest fix that has arrived (None before the first)
    gps_new: bool                       # a fix arrived since the previous sample
