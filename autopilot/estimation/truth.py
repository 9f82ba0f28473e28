"""The truth pass-through: the autopilot flies on the simulator's ground truth."""
from __future__ import annotations

from uavlink.hil_types import HilState, SensorReadings
from uavmath.rotations import quat_to_euler

from .estimate import Estimate


class TruthEstimator:
    """HIL_STATE_QUATERNION as it is, as ArduPilot SITL's AHRS_EKF_TYPE 10 uses it."""

    def estimate(self, state: HilState, sensors: SensorReadings | None) -> Estimate:
        return Estimate(state.lat_deg, state.lon_deg, state.alt_m, state.vel_ned, quat_to_euler(*state.quat),
                        state.rates, state.airspeed)
