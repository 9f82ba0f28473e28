"""Sensors with seeded noise, bias, rate and latency: IMU, barometer, airspeed, magnetometer, GPS.

Outputs are SI (m/s^2, rad/s, Pa, K, tesla, degrees only for latitude/longitude) in the HIL
contract's types (uavlink.hil_types); conversion to MAVLink units happens at the link. Biases are drawn once per flight from the rng passed in; noise is
drawn in a fixed order every sample, so the same seed gives the same readings.
"""
from __future__ import annotations

import copy
import math
import random
from collections import deque

import numpy as np

from uavlink.hil_types import GpsFix, SensorReadings
from uavmath.atmosphere import isa, pressure_altitude
from uavmath.geodesy import Home, ned_to_geodetic
from uavmath.magfield import dipole_field_ned

from .airframe import Airframe
from .copying import deepcopy_object

# The magnetometer's hard-iron offset, ArduPilot SITL's SIM_MAG1_OFS (5, 13, -18) milligauss,
# subtracted from the field as AP_Compass_SITL does (the autopilot's COMPASS_OFS adds it back).
MAG_HARD_IRON_T = (5e-7, 13e-7, -18e-7)


class _NoiseRows:
    """Rows of standard normal draws from one seeded stream, made a block at a time: one numpy call
    per 256 samples instead of eleven Python gauss() calls per sample (a third of the sampling)."""

    def __init__(self, rng: random.Random, width: int, block: int = 256) -> None:
        self._gen = np.random.Generator(np.random.PCG64(rng.getrandbits(128)))
        self._shape = (block, width)
        self._rows: list[list[float]] = []
        self._i = 0

    def next(self) -> list[float]:
        if self._i == len(self._rows):
            self._rows, self._i = self._gen.standard_normal(self._shape).tolist(), 0
        row = self._rows[self._i]
        self._i += 1
        return row

    def __deepcopy__(self, memo) -> "_NoiseRows":
        # The rows drawn are only read: a copy shares them (a Monte Carlo run copies its simulator
        # three times; copying a block's 2816 floats was most of that) and goes on from the same row.
        new = copy.copy(self)
        new._gen = copy.deepcopy(self._gen, memo)
        return new


class Sensors:
    def __init__(self, af: Airframe, home: Home, rng: random.Random) -> None:
        self.af = af
        self.home = home
        self.rng = rng
        g = rng.gauss
        self.gyro_bias = tuple(g(0.0, af.gyro_bias) for _ in range(3))
        self.accel_bias = tuple(g(0.0, af.accel_bias) for _ in range(3))
        self.baro_bias = g(0.0, af.baro_bias)
        self.airspeed_bias = g(0.0, af.airspeed_bias)
        self.field_ned = dipole_field_ned(home.lat_deg, home.lon_deg)
        self._gps_err = [g(0.0, af.gps_h_sigma), g(0.0, af.gps_h_sigma), g(0.0, af.gps_v_sigma)]
        self._gps_period = 1.0 / af.gps_rate
        self._next_gps_t = 0.0
        self._pending: deque[tuple[float, GpsFix]] = deque()
        self._gps: GpsFix | None = None
        self._noise = _NoiseRows(rng, 11)  # drawn after the biases, so these keep their values
        # The SIM_ parameters' faults (sitl/faults.py sets them); these values are none.
        self.gps_enabled = True
        self.gps_glitch = (0.0, 0.0, 0.0)   # latitude deg, longitude deg, altitude m
        self.gps_satellites = GpsFix.satellites  # the dataclass default: 12
        self.gps_latency = af.gps_latency
        self.airspeed_failed = False
        self.airspeed_scale = 1.0
        self.baro_drift = 0.0               # m/s of altitude error
        self.mag_offset = MAG_HARD_IRON_T
        self._extra: tuple[float, float, _NoiseRows] | None = None  # gyro, accel sigma and their draws

    def __deepcopy__(self, memo) -> "Sensors":
        return deepcopy_object(self, memo)

    def set_extra_noise(self, gyro_rad_s: float, accel_m_s2: float, rng: random.Random) -> None:
        """White noise added to the IMU (SIM_GYR1_RND, SIM_ACC1_RND), drawn from its own stream
        (`rng`, taken up the first time) so the other readings keep theirs."""
        if gyro_rad_s == 0.0 and accel_m_s2 == 0.0:
            self._extra = None
            return
        rows = self._extra[2] if self._extra is not None else _NoiseRows(rng, 6)
        self._extra = (gyro_rad_s, accel_m_s2, rows)

    def _gps_sample(self, t: float, pos_ned, vel_ned) -> GpsFix:
        af, g = self.af, self.rng.gauss
        # First-order Gauss-Markov errors, discretised exactly for the sample interval.
        a = math.exp(-self._gps_period / af.gps_tau)
        s = math.sqrt(1.0 - a * a)
        e = self._gps_err
        e[0] = a * e[0] + s * g(0.0, af.gps_h_sigma)
        e[1] = a * e[1] + s * g(0.0, af.gps_h_sigma)
        e[2] = a * e[2] + s * g(0.0, af.gps_v_sigma)
        lat, lon, alt = ned_to_geodetic(self.home, pos_ned[0] + e[0], pos_ned[1] + e[1], pos_ned[2] + e[2])
        vn = af.gps_vel_noise
        vel = (vel_ned[0] + g(0.0, vn), vel_ned[1] + g(0.0, vn), vel_ned[2] + g(0.0, vn))
        if self.gps_glitch != (0.0, 0.0, 0.0):  # SIM_GPS_GLITCH: as SIM_GPS adds it to the fix
            dlat, dlon, dalt = self.gps_glitch
            lat, lon, alt = lat + dlat, lon + dlon, alt + dalt
        return GpsFix(t, lat, lon, alt, vel, max(af.gps_h_sigma, 0.3), max(af.gps_v_sigma, 0.5),
                      satellites=self.gps_satellites)

    def sample(self, t: float, pos_ned, vel_ned, dcm, rates, specific_force, u_rel: float) -> SensorReadings:
        af = self.af
        gn, an, mn = af.gyro_noise, af.accel_noise, af.mag_noise
        # One row of unit draws per sample: gyro x y z, accel x y z, mag x y z, baro, airspeed.
        n0, n1, n2, n3, n4, n5, n6, n7, n8, n9, n10 = self._noise.next()
        (wx, wy, wz), (gbx, gby, gbz) = rates, self.gyro_bias
        gyro = (wx + gbx + gn * n0, wy + gby + gn * n1, wz + gbz + gn * n2)
        (fx, fy, fz), (abx, aby, abz) = specific_force, self.accel_bias
        accel = (fx + abx + an * n3, fy + aby + an * n4, fz + abz + an * n5)
        if self._extra is not None:
            sg, sa, rows = self._extra
            e0, e1, e2, e3, e4, e5 = rows.next()
            gyro = (gyro[0] + sg * e0, gyro[1] + sg * e1, gyro[2] + sg * e2)
            accel = (accel[0] + sa * e3, accel[1] + sa * e4, accel[2] + sa * e5)
        fn, fe, fd = self.field_ned
        r = dcm
        hx, hy, hz = self.mag_offset
        mag = (r[0] * fn + r[3] * fe + r[6] * fd + mn * n6 - hx,
               r[1] * fn + r[4] * fe + r[7] * fd + mn * n7 - hy,
               r[2] * fn + r[5] * fe + r[8] * fd + mn * n8 - hz)
        temp, p_static, rho = isa(self.home.alt_m - pos_ned[2])
        p_baro = p_static if self.baro_drift == 0.0 else isa(self.home.alt_m - pos_ned[2] + self.baro_drift * t)[1]
        p_abs = p_baro + self.baro_bias + af.baro_noise * n9
        q_pitot = 0.5 * rho * u_rel * abs(u_rel)
        if self.airspeed_failed:    # SIM_ARSPD_FAIL: the sensor reads SIM_ARSPD_FAILP's 0 Pa
            q_pitot = 0.0
        elif self.airspeed_scale != 1.0:
            q_pitot *= self.airspeed_scale
        diff = q_pitot + self.airspeed_bias + af.airspeed_noise * n10
        # GPS: sample on its own schedule, deliver after the latency.
        while t + 1e-9 >= self._next_gps_t:
            fix = self._gps_sample(self._next_gps_t, pos_ned, vel_ned)
            self._pending.append((self._next_gps_t + self.gps_latency, fix))
            self._next_gps_t += self._gps_period
        new = False
        while self._pending and self._pending[0][0] <= t + 1e-9:
            self._gps = self._pending.popleft()[1]
            new = True
        if not self.gps_enabled:    # SIM_GPS_DISABLE: the receiver is silent
            self._gps, new = None, False
        return SensorReadings(t, accel, gyro, mag, p_abs, diff, temp, pressure_altitude(p_abs), self._gps, new)
