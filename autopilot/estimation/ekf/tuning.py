"""The filter's noise, gates and timeouts: ArduPlane's EKF3 defaults where EKF3 has the number.

Source: ArduPilot libraries/AP_NavEKF3/AP_NavEKF3.cpp, "plane defaults" (EK3_* parameters) and
AP_NavEKF3_core.h / AP_NavEKF3_core.cpp for the constants that are not parameters. Each value is
SI; EKF3's gates are in percent of a standard deviation (500 -> 5 sigma), kept here as sigmas.
"""
from __future__ import annotations

from typing import NamedTuple


class Tuning(NamedTuple):
    # Process noise (each a standard deviation per second; the variance added per step is (sigma dt)^2
    # as EKF3's CovariancePrediction forms it from delta angles and delta velocities).
    gyro_noise: float = 0.015        # rad/s, EK3_GYRO_P_NSE
    accel_noise: float = 0.35        # m/s^2, EK3_ACC_P_NSE
    gyro_bias_noise: float = 1.0e-3  # rad/s^2, EK3_GBIAS_P_NSE
    accel_bias_noise: float = 2.0e-2  # m/s^3, EK3_ABIAS_P_NSE
    wind_noise: float = 0.1          # m/s^2, EK3_WIND_P_NSE (plane)
    # Measurement noise (standard deviations).
    gps_vel_ne: float = 0.5          # m/s, EK3_VELNE_M_NSE
    gps_vel_d: float = 0.7           # m/s, EK3_VELD_M_NSE
    gps_pos_ne: float = 0.5          # m, EK3_POSNE_M_NSE
    gps_acc_scale: float = 0.05      # EKF3's gpsPosVarAccScale: the receiver's own accuracy adds this share
    baro_alt: float = 3.0            # m, EK3_ALT_M_NSE (plane)
    mag: float = 5.0e-6              # T, EK3_MAG_M_NSE 0.05 gauss
    airspeed: float = 1.4            # m/s, EK3_EAS_M_NSE
    sideslip: float = 0.03 ** 0.5    # rad, EKF's R_BETA 0.03 rad^2 ("a sideslip angle RMS of ~10 deg")
    # Innovation gates, in standard deviations.
    vel_gate: float = 5.0            # EK3_VEL_I_GATE 500
    pos_gate: float = 5.0            # EK3_POS_I_GATE 500
    hgt_gate: float = 5.0            # EK3_HGT_I_GATE 500
    mag_gate: float = 3.0            # EK3_MAG_I_GATE 300
    tas_gate: float = 4.0            # EK3_EAS_I_GATE 400
    beta_gate: float = 5.0           # EKF3 fuses synthetic sideslip with a 5-sigma gate
    glitch_radius: float = 25.0      # m, EK3_GLITCH_RAD: past this position uncertainty, reset to GPS
    # Timeouts and rates.
    gps_retry_s: float = 10.0        # s, gpsRetryTimeUseTAS_ms: GPS rejected this long -> reset to it
    tas_timeout_s: float = 1.0       # s, no airspeed fused this long: no wind-relative navigation
    hgt_timeout_s: float = 5.0       # s, hgtRetryTime: no height fused this long
    aid_period_s: float = 0.1        # s, baro, airspeed, sideslip and compass fused at 10 Hz (betaAvg_ms 100)
    min_airspeed: float = 5.0        # m/s, below this the pitot is not fused (EKF3: tasDataDelayed.tas > 5)
    # The launch the IMU does not see (estimator._launch_reset).
    launch_airspeed: float = 8.0     # m/s, EKF3's detectFlight: airspeed above 8 m/s is flying
    rest_speed: float = 3.0          # m/s, while the filter's own speed is below this
    launch_attitude: float = 0.3     # rad, wings level and the compass's heading: launch pitch unknown
    landed_after_s: float = 3.0      # s, at rest (slower than both) this long after a flight: landed
    # Initial uncertainty (standard deviations).
    init_tilt: float = 0.1           # rad, after the accelerometer's levelling
    init_yaw: float = 0.2            # rad, after the compass's alignment
    init_gyro_bias: float = 0.0436   # rad/s, EKF3's InitialGyroBiasUncertainty 2.5 deg/s
    init_accel_bias: float = 0.2     # m/s^2, EKF3: ACCEL_BIAS_LIM_SCALER 0.2 x EK3_ABIAS_LIM 1.0
    init_wind: float = 5.0           # m/s, wind unknown until the airspeed is fused in flight


EKF3_PLANE = Tuning()
