"""The EKF as the autopilot's estimator (AHRS_EKF_TYPE 3): sensors in, Estimate and status out.

Every exchange: predict with the IMU sample; every aid_period_s fuse baro, airspeed, synthetic
sideslip and compass; when a GPS fix has arrived, fuse its velocity and position at the time it was
valid (the fix is gps latency old: its innovation is taken against the state then, kept in a short
history, and the correction applied now). The ground truth passed in is never read.
"""
from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink.hil_types import GpsFix, HilState, SensorReadings
from uavmath.geodesy import Home, geodetic_to_ned, ned_to_geodetic
from uavmath.rotations import quat_to_euler

from ..estimate import Estimate
from ..sensed import pitot_airspeed
from . import kernels
from .core import P, TH, V, Filter, dcm_quat, triad
from uavmath.magfield import dipole_field_ned
from .tuning import EKF3_PLANE, Tuning

HISTORY = 64   # states kept for delayed fusion: 1.28 s at 50 Hz, beyond GPS_DELAY_MS's 250 ms range
TILT_DRIFT_MAX_S = 15.0   # EKF3's tiltDriftTimeMax_ms: no GPS nor airspeed fused this long -> no aiding
_INFO, _WARNING = mavlink.MAV_SEVERITY_INFO, mavlink.MAV_SEVERITY_WARNING


class EkfStatus(NamedTuple):
    """EKF_STATUS_REPORT's fields: EKF3's flags and the square roots of its test ratios (1: at the gate)."""
    flags: int
    velocity: float
    pos_horiz: float
    pos_vert: float
    compass: float
    terrain_alt: float
    airspeed: float


class EkfEstimator:
    """The 17-state error-state EKF (core.Filter) fed by HIL_SENSOR and HIL_GPS in SI.

    `mag_offsets_t`: added to the compass reading (COMPASS_OFS, tesla). No estimate (None) until
    the filter has aligned, at the first GPS fix: tilt from the accelerometer, yaw from the
    compass, position and velocity from the fix."""

    def __init__(self, mag_offsets_t=(0.0, 0.0, 0.0), tuning: Tuning = EKF3_PLANE) -> None:
        self.tuning = tuning
        self.mag_offsets = np.array(mag_offsets_t, float)
        self.filter: Filter | None = None
        self.origin: Home | None = None
        self._field = np.zeros(3)
        self._baro0 = 0.0
        self._t = -math.inf
        self._next_aid = -math.inf
        self._history: deque = deque(maxlen=HISTORY)
        self._last: Estimate | None = None
        # What the status reports: the latest test ratio of each measurement, and when each source
        # last passed its gate.
        self.ratios = {"vel": 0.0, "pos": 0.0, "hgt": 0.0, "mag": 0.0, "tas": 0.0}
        self.last_pos_pass = self.last_tas_pass = self.last_hgt_pass = -math.inf
        self.gps_rejected = False   # the latest fix's position failed its gate
        self.resets = 0             # position resets to the GPS (after a loss or a long glitch)
        self.in_flight = False      # since a launch the IMU did not see (_launch_reset)
        self.use_pitot = True       # ARSPD_USE: fuse the pitot and fly on it, else on the synthetic airspeed
        self.tas_innovation: tuple[float, float] | None = None   # (m/s, its variance) at the latest aid in flight
        self._launched_at = -math.inf
        self._at_rest_since = math.inf   # in flight, slow and still since (landed_after_s)
        self.aiding = False         # EKF3's PV_AidingMode AID_ABSOLUTE (else AID_NONE)
        self.said: list[tuple[int, str]] = []   # EKF3's STATUSTEXTs, for the link to pass on

    # --- the Estimator protocol ------------------------------------------------------------------
    def estimate(self, state: HilState, sensors: SensorReadings | None) -> Estimate | None:
        if sensors is None:
            return None
        t = sensors.time_s
        f = self.filter
        if f is None:
            if sensors.gps is None:
                return None
            self._align(sensors)
            f = self.filter
            rates = np.asarray(sensors.gyro, float)
        elif t <= self._t:
            return self._last   # the same readings again: nothing new to predict with
        else:
            rates = f.predict(sensors.gyro, sensors.accel, t - self._t)
        self._t = t
        p, v = f.p, f.v
        airspeed = pitot_airspeed(sensors.diff_pressure_pa, self.origin.alt_m - float(p[2]))
        tu = self.tuning
        if not self.in_flight and airspeed > tu.launch_airspeed and v @ v < tu.rest_speed ** 2:
            self._launch_reset(sensors, airspeed)
        elif self.in_flight and airspeed < tu.launch_airspeed and v @ v < tu.rest_speed ** 2:
            # Landed and at rest this long: the next throw is a launch again (a battery swap's sortie).
            if t - self._at_rest_since >= tu.landed_after_s:
                self.in_flight = False
                self.tas_innovation = None   # (the pitot's health is judged in flight only)
        else:
            self._at_rest_since = t
        if t >= self._next_aid:
            self._next_aid = max(self._next_aid + self.tuning.aid_period_s, t)
            self._fuse_baro(sensors.pressure_alt_m, t)
            self._fuse_compass(sensors.mag)
            if self.in_flight or airspeed > self.tuning.min_airspeed:
                self._fuse_air_data(airspeed, t)
            if self.aiding and t - max(self.last_pos_pass, self.last_tas_pass) > TILT_DRIFT_MAX_S:
                self._set_aiding(False)
        if sensors.gps_new and sensors.gps is not None:
            self._fuse_gps(sensors.gps, t)
        self._history.append((t, p.copy(), v.copy()))
        # The estimate leaves as plain floats (the same values): the loops' arithmetic on numpy
        # scalars would cost several times Python's, on every step.
        lat, lon, alt = ned_to_geodetic(self.origin, *p.tolist())
        self._last = Estimate(lat, lon, alt, tuple(v.tolist()), quat_to_euler(*f.q), tuple(rates.tolist()),
                              airspeed if self.use_pitot else self.synthetic_airspeed())
        return self._last

    # --- alignment -------------------------------------------------------------------------------
    def _align(self, s: SensorReadings) -> None:
        fix = s.gps
        self.origin = Home(fix.lat_deg, fix.lon_deg, fix.alt_m)
        self._field = np.array(dipole_field_ned(fix.lat_deg, fix.lon_deg))
        q = dcm_quat(triad(s.accel, np.asarray(s.mag) + self.mag_offsets, self._field))
        self.filter = Filter(self.tuning, q, fix.vel_ned, (0.0, 0.0, 0.0))
        self._baro0 = s.pressure_alt_m   # the baro's height is zeroed at the origin's altitude
        self.last_pos_pass = self.last_hgt_pass = s.time_s
        # EKF3's words, here all at the first fix (it initialises before the GPS has one)
        self.said += [(_INFO, "EKF3 IMU0 initialised"), (_INFO, "EKF3 IMU0 tilt alignment complete"),
                      (_INFO, "EKF3 IMU0 MAG0 initial yaw alignment complete"), (_INFO, "EKF3 IMU0 origin set")]
        self._set_aiding(True)

    def _set_aiding(self, aiding: bool) -> None:
        """EKF3's setAidingMode transitions and their words."""
        if aiding != self.aiding:
            self.aiding = aiding
            self.said.append((_INFO, "EKF3 IMU0 is using GPS") if aiding else (_WARNING, "EKF3 IMU0 stopped aiding"))

    def _launch_reset(self, s: SensorReadings, airspeed: float) -> None:
        """The simulator's hand launch sets the aircraft flying in one step (launch pitch, into the
        wind, at launch airspeed): no throw for the IMU to integrate. Flying air over a filter that
        believes itself at rest is that; as EKF3 realigns yaw when it first detects flight, the
        attitude is reset wings level with the compass's heading and the velocity to the airspeed
        along that heading, with uncertainties wide enough for the GPS and compass to correct them."""
        f, tu = self.filter, self.tuning
        level = triad((0.0, 0.0, -1.0), np.asarray(s.mag) + self.mag_offsets, self._field)
        f.q = dcm_quat(level)
        f.v[:] = level[:, 0] * airspeed
        f.reset_block(TH, 3, tu.launch_attitude)
        f.reset_block(V, 3, tu.init_wind)
        self.in_flight = True
        self._launched_at = s.time_s
        self.said.append((_INFO, "EKF3 IMU0 MAG0 in-flight yaw alignment complete"))
        self._history.clear()

    # --- measurements ----------------------------------------------------------------------------
    def _fuse_baro(self, pressure_alt_m: float, t: float) -> None:
        f, tu = self.filter, self.tuning
        innov = -(pressure_alt_m - self._baro0) - f.p[2]   # on the down position
        var = tu.baro_alt ** 2
        ratio = innov * innov / (tu.hgt_gate ** 2 * (f.cov[P + 2, P + 2] + var))
        self.ratios["hgt"] = ratio
        if ratio < 1.0:
            f.fuse_direct(P + 2, innov, var)
            self.last_hgt_pass = t

    def _fuse_compass(self, mag_raw) -> None:
        """Three axes against the earth field: h = R^T B, dh/dtheta = [R^T B]x. Fused only when
        all three pass their gates, as EKF3 does."""
        f, tu = self.filter, self.tuning
        m = np.asarray(mag_raw) + self.mag_offsets
        var = tu.mag ** 2
        ratios = f.compass_ratios(self._field, m, var, tu.mag_gate)
        self.ratios["mag"] = max(ratios)
        if max(ratios) >= 1.0:
            return
        f.fuse_compass(self._field, m, var)   # each axis against the state the last one left

    def _fuse_air_data(self, airspeed: float, t: float) -> None:
        """The pitot reads the air's speed along body x; a fixed wing flies with little sideslip,
        so the body-y air speed is a measurement of zero (EKF3's synthetic sideslip)."""
        f, tu = self.filter, self.tuning
        h, a = self._air_jacobian(0)
        innov = airspeed - a[0]
        var = tu.airspeed ** 2
        s = f.innovation_variance(h, var)
        ratio = innov * innov / (tu.tas_gate ** 2 * s)
        self.ratios["tas"] = ratio
        if self.in_flight:
            self.tas_innovation = (innov, s)
        if ratio < 1.0 and self.use_pitot and airspeed > tu.min_airspeed:
            f.fuse(h, innov, var)
            self.last_tas_pass = t
        air = airspeed if self.use_pitot else a[0]
        h, a = self._air_jacobian(1)
        var = (tu.sideslip * air) ** 2
        if f.test_ratio(h, -a[1], var, tu.beta_gate) < 1.0:
            f.fuse(h, -a[1], var)

    def _air_jacobian(self, axis: int):
        """h = (R^T (v - w))[axis] and its row: d/dtheta from a' = a - theta x a."""
        f = self.filter
        h = np.empty(17)
        return h, kernels.air_row(f.x, f.r, axis, h)

    def _fuse_gps(self, fix: GpsFix, t: float) -> None:
        f, tu = self.filter, self.tuning
        if fix.time_s < self._launched_at:
            return   # measured at rest, before the reset to flight: it describes a state gone
        past_p, past_v = self._state_at(fix.time_s)
        dp, dv = f.p - past_p, f.v - past_v   # the motion since the fix was valid
        z_p = np.array(geodetic_to_ned(self.origin, fix.lat_deg, fix.lon_deg, fix.alt_m))
        z_v = np.asarray(fix.vel_ned, float)
        var_p = tu.gps_pos_ne ** 2 + (tu.gps_acc_scale * fix.eph_m) ** 2
        var_v = (tu.gps_vel_ne ** 2, tu.gps_vel_ne ** 2, tu.gps_vel_d ** 2)
        lost = t - self.last_pos_pass > tu.gps_retry_s
        if lost or f.cov[P, P] + f.cov[P + 1, P + 1] > tu.glitch_radius ** 2:
            # EKF3's ResetPosition / ResetVelocity: the GPS is taken as it is, moved to now.
            f.p[0:2] = z_p[0:2] + dp[0:2]
            f.v[:] = z_v + dv
            f.reset_block(P, 2, math.sqrt(var_p))
            f.reset_block(V, 3, tu.gps_vel_ne)
            self.resets += 1
            self.last_pos_pass = t
            self._set_aiding(True)
            self.gps_rejected = False
            self._shift_history(f.p - past_p - dp, f.v - past_v - dv)
            return
        innov_v = z_v - past_v
        self.ratios["vel"] = float(innov_v @ innov_v) / (tu.vel_gate ** 2 * (sum(f.cov[V + i, V + i] for i in range(3))
                                                                          + sum(var_v)))
        innov_p = z_p[0:2] - past_p[0:2]
        self.ratios["pos"] = float(innov_p @ innov_p) / (tu.pos_gate ** 2 * (f.cov[P, P] + f.cov[P + 1, P + 1] + 2 * var_p))
        if self.ratios["vel"] < 1.0:
            for i in range(3):
                f.fuse_direct(V + i, z_v[i] - (f.v[i] - dv[i]), var_v[i])
        self.gps_rejected = self.ratios["pos"] >= 1.0
        if not self.gps_rejected:
            for i in range(2):
                f.fuse_direct(P + i, z_p[i] - (f.p[i] - dp[i]), var_p)
            self.last_pos_pass = t

    def _state_at(self, t: float):
        """The position and velocity at time t from the history (the oldest kept if t is older)."""
        for entry in reversed(self._history):
            if entry[0] <= t + 1e-6:
                return entry[1], entry[2]
        if self._history:
            return self._history[0][1], self._history[0][2]
        return self.filter.p.copy(), self.filter.v.copy()

    def _shift_history(self, dp, dv) -> None:
        """A reset moves the past with the present, so the next fix compares like with like."""
        for _, p, v in self._history:
            p += dp
            v += dv

    # --- status ----------------------------------------------------------------------------------
    def status(self) -> EkfStatus:
        """EKF_STATUS_REPORT as AP_NavEKF3's send_status_report fills it from getFilterStatus."""
        if self.filter is None:
            return EkfStatus(mavlink.EKF_UNINITIALIZED, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        tu, t = self.tuning, self._t
        gps_nav = t - self.last_pos_pass <= tu.gps_retry_s          # EKF3's !posTimeout in AID_ABSOLUTE
        wind_rel_nav = t - self.last_tas_pass <= tu.tas_timeout_s   # doingWindRelNav
        height = t - self.last_hgt_pass <= tu.hgt_timeout_s         # !hgtTimeout
        flags = mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_VERT
        if gps_nav or wind_rel_nav:
            flags |= mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_POS_HORIZ_REL | mavlink.EKF_PRED_POS_HORIZ_REL
        if gps_nav:
            flags |= mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_PRED_POS_HORIZ_ABS
        if height:
            flags |= mavlink.EKF_POS_VERT_ABS
        if not (gps_nav or wind_rel_nav):
            flags |= mavlink.EKF_CONST_POS_MODE
        if self.gps_rejected:
            flags |= mavlink.EKF_GPS_GLITCHING
        r = self.ratios
        return EkfStatus(flags, math.sqrt(r["vel"]), math.sqrt(r["pos"]), math.sqrt(r["hgt"]), math.sqrt(r["mag"]),
                         0.0, math.sqrt(r["tas"]))

    def synthetic_airspeed(self) -> float:
        """The airspeed without a pitot: the EKF's velocity less its wind (AP_AHRS's estimate)."""
        f = self.filter
        return math.hypot(f.v[0] - f.w[0], f.v[1] - f.w[1], f.v[2])

    def wind_ned(self) -> tuple[float, float, float]:
        w = self.filter.w if self.filter is not None else (0.0, 0.0)
        return float(w[0]), float(w[1]), 0.0

