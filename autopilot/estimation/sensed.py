"""The loops fly on what the sensors say: rates from the gyro, airspeed from the pitot, altitude
from the baro. Attitude, position, velocity and course stay true (there is no filter to fuse the
rest), so the sensors' noise and turn-on biases reach the controllers without an estimator's own
errors in the way."""
from __future__ import annotations

import math

from uavlink.hil_types import HilState, SensorReadings
from uavmath.atmosphere import isa

from .estimate import Estimate
from .truth import TruthEstimator


def pitot_airspeed(diff_pressure_pa: float, alt_m: float) -> float:
    """True airspeed (m/s) from a pitot's differential pressure, in the ISA's air at alt_m AMSL."""
    rho = isa(alt_m)[2]
    return math.sqrt(2.0 * max(diff_pressure_pa, 0.0) / rho)  # a pitot reads no reverse flow


class BaroAltitude:
    """Altitude AMSL from the baro's pressure altitude, zeroed at its first reading against the
    altitude known then (as an autopilot zeroes its baro at boot)."""

    def __init__(self) -> None:
        self._baro0: float | None = None
        self._alt0 = 0.0

    def altitude(self, pressure_alt_m: float, alt_m: float) -> float:
        if self._baro0 is None:
            self._baro0, self._alt0 = pressure_alt_m, alt_m
        return self._alt0 + pressure_alt_m - self._baro0


class SensedRatesEstimator:
    """The truth (TruthEstimator) with the gyro's rates, the pitot's airspeed and the baro's
    altitude; the truth alone until the first HIL_SENSOR."""

    def __init__(self) -> None:
        self._truth = TruthEstimator()
        self._baro = BaroAltitude()

    def estimate(self, state: HilState, sensors: SensorReadings | None) -> Estimate:
        truth = self._truth.estimate(state, sensors)
        if sensors is None:
            return truth
        return truth._replace(rates=sensors.gyro, airspeed=pitot_airspeed(sensors.diff_pressure_pa, state.alt_m),
                              alt_m=self._baro.altitude(sensors.pressure_alt_m, state.alt_m))
