"""The autopilot's EKF (AHRS_EKF_TYPE 3): a 17-state error-state extended Kalman filter.

Attitude, velocity, position, gyro and accelerometer biases and the horizontal wind from the IMU
at the exchange rate, the baro, the pitot, the compass and the GPS with its latency. Pure: time
comes with the readings. docs/ekf.md derives it.

- core.py: the nominal state, the covariance, predict and scalar fusion (the mathematics)
- estimator.py: EkfEstimator, the Estimator the HIL link calls; alignment, the measurements'
  schedule and gates, GPS delay, loss and reset; EKF_STATUS_REPORT's flags and test ratios
- tuning.py: noise, gates and timeouts (ArduPlane's EKF3 defaults)
- the field the compass is fused against: uavmath/magfield.py (the one the simulator's compass measures)
"""
from .estimator import EkfEstimator, EkfStatus
from .tuning import EKF3_PLANE, Tuning

__all__ = ["EKF3_PLANE", "EkfEstimator", "EkfStatus", "Tuning"]
