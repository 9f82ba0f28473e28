"""What an estimator hands the autopilot, and what an estimator is."""
from __future__ import annotations

from typing import NamedTuple, Protocol

from uavlink.hil_types import HilState, SensorReadings


class Estimate(NamedTuple):
    """The vehicle's state, SI, in the order Autopilot.set_state_geodetic takes it after the time."""
    lat_deg: float
    lon_deg: float
    alt_m: float                          # AMSL
    vel_ned: tuple[float, float, float]   # m/s, over the ground
    euler: tuple[float, float, float]     # roll, pitch, yaw (rad)
    rates: tuple[float, float, float]     # body p, q, r (rad/s)
    airspeed: float                       # m/s, true


class Estimator(Protocol):
    def estimate(self, state: HilState, sensors: SensorReadings | None) -> Estimate | None:
        """The estimate at this frame: `state` is its ground truth, `sensors` the latest readings
        (None before the first); None while the estimator has none (an EKF before it aligns)."""
