"""State estimation: from what the simulator's frames say to the state the autopilot flies on.

Pure functions of the HIL contract's SI types (uavlink.hil_types): no messages, no I/O. An
estimator's `estimate(state, sensors)` takes the decoded HIL_STATE_QUATERNION (ground truth) and
the latest HIL_SENSOR readings (None before the first) and returns an `Estimate`.

- TruthEstimator: the ground truth itself, as ArduPilot SITL with AHRS_EKF_TYPE 10 and PX4's
  HIL-state mode fly (the default).
- SensedRatesEstimator: the truth's attitude, position and velocity, with the body rates, airspeed
  and altitude from the gyro, the pitot and the baro, so their noise and bias reach the loops
  (the Monte Carlo campaigns fly it).
"""
from .estimate import Estimate, Estimator
from .sensed import BaroAltitude, SensedRatesEstimator, pitot_airspeed
from .truth import TruthEstimator

__all__ = ["BaroAltitude", "Estimate", "Estimator", "SensedRatesEstimator", "TruthEstimator", "pitot_airspeed"]
