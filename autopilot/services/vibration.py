"""Vibration levels and accelerometer clipping for VIBRATION, as ArduPilot measures them.

AP_InertialSensor::calc_vibration_and_clipping, on every accelerometer sample: the sample minus
its 5 Hz low-pass (the vehicle's own motion taken out), squared, low-passed at 2 Hz; the level is
that filter's square root, per axis. A sample beyond AP_INERTIAL_SENSOR_ACCEL_CLIP_THRESH_MSS
(15.5 g) on any axis counts as a clip. Here the samples are the simulated IMU's readings as they
arrive over the HIL link (one per exchange), so the levels are those of what that IMU reports.
"""
from __future__ import annotations

import math

from uavmath.constants import STANDARD_GRAVITY

FLOOR_HZ = 5.0     # AP_INERTIAL_SENSOR_ACCEL_VIBE_FLOOR_FILT_HZ
VIBE_HZ = 2.0      # AP_INERTIAL_SENSOR_ACCEL_VIBE_FILT_HZ
CLIP_MSS = 15.5 * STANDARD_GRAVITY


def _alpha(dt: float, cutoff_hz: float) -> float:
    """A first-order low-pass's gain for one step (ArduPilot's calc_lowpass_alpha_dt)."""
    rc = 1.0 / (2.0 * math.pi * cutoff_hz)
    return dt / (dt + rc)


class VibrationMonitor:
    def __init__(self) -> None:
        self._floor: list[float] | None = None   # the 5 Hz low-pass of the samples
        self._square = [0.0, 0.0, 0.0]           # the 2 Hz low-pass of the squared deviations
        self._last_t: float | None = None
        self.clips = 0
        self._alpha_dt: float | None = None   # the step the filter gains were computed for
        self._alphas = (0.0, 0.0)

    def add(self, t: float, accel: tuple[float, float, float]) -> None:
        """One accelerometer sample (body, m/s^2) at time t (s); a sample not newer than the last
        is the same reading again, and is not counted twice."""
        if self._last_t is not None and t <= self._last_t:
            return
        ax, ay, az = accel
        if abs(ax) > CLIP_MSS or abs(ay) > CLIP_MSS or abs(az) > CLIP_MSS:
            self.clips += 1
        if self._floor is None:  # the filters start at the first sample, as ArduPilot's do
            self._floor, self._last_t = list(accel), t
            return
        dt, self._last_t = t - self._last_t, t
        if dt != self._alpha_dt:   # (every exchange the same step: the gains once)
            self._alphas, self._alpha_dt = (_alpha(dt, FLOOR_HZ), _alpha(dt, VIBE_HZ)), dt
        a_floor, a_vibe = self._alphas
        floor, square = self._floor, self._square
        for i, a in enumerate(accel):
            floor[i] += (a - floor[i]) * a_floor
            deviation = a - floor[i]
            square[i] += (deviation * deviation - square[i]) * a_vibe

    def levels(self) -> tuple[float, float, float]:
        """The vibration levels (m/s^2) per body axis."""
        return tuple(math.sqrt(max(s, 0.0)) for s in self._square)
