"""State estimation: from what the simulator's frames say to the state the autopilot flies on.

Pure functions of the HIL contract's SI types (uavlink.hil_types): no messages, no I/O. An
estimator's `estimate(state, sensors)` takes the decoded HIL_STATE_QUATERNION (ground truth) and
the latest HIL_SENSOR readings (None before the first) and returns an `Estimate`.

- TruthEstimator: the ground truth itself, as ArduPilot SITL with AHRS_EKF_TYPE 10 and PX4's
  HIL-state mode fly (the default).
- SensedRatesEstimator: the truth's attitude, position and velocity, with the body rates, airspeed
  and altitude from the gyro, the pitot and the baro, so their noise and bias reach the loops
  without a filter's own errors (for in-process flights that ask for it).
- EkfEstimator (ekf/): the EKF on the sensors alone, as ArduPlane's EKF3 (AHRS_EKF_TYPE 3).

`estimator_for(params)` builds the one AHRS_EKF_TYPE names.
"""
from .estimate import Estimate, Estimator
from .sensed import BaroAltitude, SensedRatesEstimator, pitot_airspeed
from .truth import TruthEstimator
from .ekf import EkfEstimator

EKF_TYPE_EKF3, EKF_TYPE_SIM = 3, 10   # AHRS_EKF_TYPE's values (AP_AHRS: 3 EKF3, 10 SITL truth)


def estimator_for(params) -> Estimator:
    """AHRS_EKF_TYPE's estimator: 3 the EKF (with COMPASS_OFS, mGauss, on the compass), else the truth."""
    if int(params["AHRS_EKF_TYPE"]) == EKF_TYPE_EKF3:
        return EkfEstimator(tuple(params[f"COMPASS_OFS_{a}"] * 1e-7 for a in "XYZ"))
    return TruthEstimator()

__all__ = ["BaroAltitude", "EKF_TYPE_EKF3", "EKF_TYPE_SIM", "EkfEstimator", "Estimate", "Estimator",
           "estimator_for", "SensedRatesEstimator", "TruthEstimator", "pitot_airspeed"]
