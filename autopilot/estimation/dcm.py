"""The second estimator: a direction-cosine-matrix complementary filter, as ArduPilot's AP_AHRS_DCM.

ArduPlane always runs DCM beside its EKF (or the SITL truth) and sends it as AHRS2: a check on the
primary a ground station can plot. The design is Premerlani and Bizard's ("Direction Cosine
Matrix IMU: Theory", 2009), as AP_AHRS_DCM.cpp implements it:

- the gyro (plus the learned drift omega_I and the correction omega_P) turns the matrix each
  sample, which is then made orthonormal again;
- roll and pitch: the accelerometer, summed in the earth frame between two GPS fixes, against
  gravity plus the GPS velocity's change over that time (the centripetal correction a turning
  aircraft needs); without a good fix, the airspeed along the nose plus the wind stands in for it;
- yaw: the compass's horizontal field against the declination (or the GPS course when the two
  have disagreed by over 45 deg for 2 s);
- position: the last fix moved on by its lag, or dead reckoning from airspeed and wind; height
  from the baro.

Gains are ArduPilot's parameters AHRS_RP_P, AHRS_YAW_P and AHRS_GPS_USE; AHRS_GPS_GAIN and
AHRS_GPS_MINSATS are their defaults here, constants; the rest are AP_AHRS_DCM's. One difference: the simulator's hand launch
sets the aircraft flying in one step the gyro never sees, so the first flying airspeed resets the
attitude wings level on the compass's heading (as AP_AHRS_DCM::reset does from the sensors)
instead of leaving the launch's jump of heading to be corrected over 10 s (with the pitot in use:
ARSPD_USE 0 leaves the jump to the corrections).
"""
from __future__ import annotations

import math

from uavlink.hil_types import SensorReadings
from uavmath.constants import STANDARD_GRAVITY
from uavmath.geodesy import Home, ned_to_geodetic
from uavmath.magfield import dipole_field_ned
from uavmath.rotations import euler_to_quat, quat_to_dcm

from .sensed import pitot_airspeed

GPS_SPEED_MIN = 3.0          # m/s: the GPS course is a heading above this (AP_AHRS_DCM)
SPIN_RATE_LIMIT = math.radians(20.0)   # rad/s: no drift learning above this ("dizzy" DCM)
KI, KI_YAW = 0.0087, 0.01    # the drift integrators' gains (AP_AHRS_DCM's _ki, _ki_yaw)
GYRO_DRIFT_LIMIT = math.radians(0.5 / 60.0)   # rad/s per s of learning (AP_InertialSensor's drift rate)
FAST_GAINS_S = 20.0          # disarmed and this young: gains x8 to find the attitude quickly
NO_GPS_PERIOD_S = 0.2        # without a fix, correct roll and pitch this often
MAX_STEP_S = 0.2             # a longer gap between samples is not integrated
LAUNCH_AIRSPEED = 8.0        # m/s: flying air over a DCM at rest is the simulator's throw
HEADING_DISAGREE_S = 2.0     # compass and GPS course apart this long: yaw from the GPS
FRESH_S = 0.5                # s: a GPS velocity this young teaches the wind and moves the fix on
GPS_GAIN = 1.0               # AHRS_GPS_GAIN: the GPS velocity's change fully in the tilt reference
GPS_MINSATS = 6              # AHRS_GPS_MINSATS: fewer and the GPS velocity corrects nothing


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _scaled(a, k):
    return (a[0] * k, a[1] * k, a[2] * k)


def _unit(a):
    n = math.sqrt(_dot(a, a))
    return None if n < 1e-9 else _scaled(a, 1.0 / n)


def _from_euler(roll: float, pitch: float, yaw: float) -> list[tuple[float, float, float]]:
    """Body-to-NED rows (ZYX Euler angles), from uavmath's one conversion."""
    r = quat_to_dcm(*euler_to_quat(roll, pitch, yaw))
    return [r[0:3], r[3:6], r[6:9]]


def _p_gain(spin_rate: float) -> float:
    """The correction's gain rises with the spin rate (Premerlani's fastRotations)."""
    return min(10.0, max(1.0, spin_rate / math.radians(50.0)))


class DcmAhrs:
    """AP_AHRS_DCM on HIL_SENSOR and HIL_GPS in SI. `update` once per sample; then `euler`,
    `location()`, `error_rp`, `error_yaw` and `omega_i` say what AHRS2 and AHRS report."""

    def __init__(self, mag_offsets_t=(0.0, 0.0, 0.0)) -> None:
        self.mag_offsets = tuple(mag_offsets_t)
        self.r: list[tuple[float, float, float]] | None = None   # rows a, b, c of body-to-NED
        self.omega_i = (0.0, 0.0, 0.0)    # the learned gyro drift (rad/s), added to the gyro
        self.omega_p = (0.0, 0.0, 0.0)
        self.omega_yaw_p = (0.0, 0.0, 0.0)
        self.error_rp = self.error_yaw = 0.0
        self.wind = (0.0, 0.0, 0.0)
        self.euler = (0.0, 0.0, 0.0)
        self.flying = False
        self._t = self._started = -math.inf
        self._omega = (0.0, 0.0, 0.0)
        self._i_sum, self._i_time = (0.0, 0.0, 0.0), 0.0
        self._ra_sum, self._ra_dt, self._ra_prev = (0.0, 0.0, 0.0), 0.0, None
        self._ra_fix_t: float | None = None   # the fix the sum started at
        self._last_vel = self._vel = (0.0, 0.0, 0.0)
        self._vel_t = -math.inf   # when the GPS velocity last measured (its fix's time)
        self._fix_lag = 0.0
        self._gps_lock = False
        self._accel_ef = (0.0, 0.0, 0.0)
        self._gps_use = True
        self._mag_earth = (1.0, 0.0)   # the horizontal field's direction: (cos, sin) of the declination
        self._consistent_heading_t = self._gps_yaw_t = -math.inf
        self._last_airspeed = 0.0
        self._fix = None
        self._origin: Home | None = None
        self._offset_ne = (0.0, 0.0)
        self._reckoning = False
        self._baro0 = None
        self._height = 0.0
        self._wind_t, self._last_fuse, self._last_wind_vel = -math.inf, None, None

    # --- one sample ------------------------------------------------------------------------------
    def update(self, s: SensorReadings, params, armed: bool) -> None:
        t = s.time_s
        if t <= self._t:
            return
        dt, self._t = t - self._t, t
        self._gps_use = params["AHRS_GPS_USE"] > 0
        if s.gps is not None and self._origin is None:
            self._origin = Home(s.gps.lat_deg, s.gps.lon_deg, s.gps.alt_m)
            n, e, _ = dipole_field_ned(s.gps.lat_deg, s.gps.lon_deg)   # COMPASS_AUTODEC's declination
            dec = math.atan2(e, n)
            self._mag_earth = (math.cos(dec), math.sin(dec))
        (mx, my, mz), (ox, oy, oz) = s.mag, self.mag_offsets
        mag = (mx + ox, my + oy, mz + oz)
        alt = self._origin.alt_m if self._origin is not None else 0.0
        if self._baro0 is None:
            self._baro0 = s.pressure_alt_m
        self._height = s.pressure_alt_m - self._baro0
        airspeed = pitot_airspeed(s.diff_pressure_pa, alt + self._height) if params["ARSPD_USE"] > 0 else None
        gps_speed = math.hypot(s.gps.vel_ned[0], s.gps.vel_ned[1]) if s.gps is not None else 0.0
        fast_air = airspeed is not None and airspeed > LAUNCH_AIRSPEED
        if self.r is None or (not self.flying and fast_air and gps_speed < GPS_SPEED_MIN):
            self._reset(s, mag, t, level=fast_air)
            self.flying = fast_air
            return
        if self.flying and not fast_air and gps_speed < GPS_SPEED_MIN:
            self.flying = False   # landed: the next throw is a launch again
        if dt > MAX_STEP_S:
            self._ra_sum, self._ra_dt = (0.0, 0.0, 0.0), 0.0
            return
        if not self._rotate(s.gyro, dt):
            self._reset(s, mag, t)   # the solution blew up: start again from the sensors
            return
        fast = not armed and t - self._started < FAST_GAINS_S
        self._drift_correction(s, mag, airspeed, gps_speed, dt, params, fast)
        self._estimate_wind(airspeed, t)
        a, b, c = self.r
        self.euler = (math.atan2(c[1], c[2]), -math.asin(max(-1.0, min(1.0, c[0]))), math.atan2(b[0], a[0]))

    def _reset(self, s: SensorReadings, mag, t: float, level: bool = False) -> None:
        """AP_AHRS_DCM::reset: roll and pitch from the accelerometer, yaw from the compass. In the
        air after the throw (`level`) the accelerometer reads the deceleration, not the tilt: wings
        level, as a thrower releases it (the launch's 10 deg pitch is then corrected in flight)."""
        ax, ay, az = s.accel
        roll, pitch = (0.0, 0.0) if level else (math.atan2(-ay, -az), math.atan2(ax, math.hypot(ay, az)))
        self.r = _from_euler(roll, pitch, self._compass_heading(roll, pitch, mag))
        self.omega_p = self.omega_yaw_p = (0.0, 0.0, 0.0)
        self._ra_sum, self._ra_dt, self._ra_prev, self._ra_fix_t = (0.0, 0.0, 0.0), 0.0, None, None
        if self._started == -math.inf:
            self._started = t
        self.euler = (roll, pitch, math.atan2(self.r[1][0], self.r[0][0]))

    def _compass_heading(self, roll: float, pitch: float, mag) -> float:
        """The tilt-compensated heading (Compass::calculate_heading), declination added."""
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        mx = mag[0] * cp + (mag[1] * sr + mag[2] * cr) * sp
        my = mag[1] * cr - mag[2] * sr
        return math.atan2(-my, mx) + math.atan2(self._mag_earth[1], self._mag_earth[0])

    def _rotate(self, gyro, dt: float) -> bool:
        """R <- R (I + [w dt]x), each row r becoming r + r x (w dt); then Premerlani's
        renormalisation (the rows' non-orthogonality shared, c rebuilt as a x b). Written out in
        floats: it runs every sample. False when the matrix has collapsed."""
        oi, op, oy = self.omega_i, self.omega_p, self.omega_yaw_p
        wx, wy, wz = gyro[0] + oi[0], gyro[1] + oi[1], gyro[2] + oi[2]
        self._omega = (wx, wy, wz)
        gx, gy, gz = (wx + op[0] + oy[0]) * dt, (wy + op[1] + oy[1]) * dt, (wz + op[2] + oy[2]) * dt
        (a0, a1, a2), (b0, b1, b2), _ = self.r
        a0, a1, a2 = a0 + a1 * gz - a2 * gy, a1 + a2 * gx - a0 * gz, a2 + a0 * gy - a1 * gx
        b0, b1, b2 = b0 + b1 * gz - b2 * gy, b1 + b2 * gx - b0 * gz, b2 + b0 * gy - b1 * gx
        e = 0.5 * (a0 * b0 + a1 * b1 + a2 * b2)
        a0, a1, a2, b0, b1, b2 = a0 - b0 * e, a1 - b1 * e, a2 - b2 * e, b0 - a0 * e, b1 - a1 * e, b2 - a2 * e
        c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        na, nb, nc = a0 * a0 + a1 * a1 + a2 * a2, b0 * b0 + b1 * b1 + b2 * b2, c0 * c0 + c1 * c1 + c2 * c2
        if min(na, nb, nc) < 1e-12:
            return False
        ka, kb, kc = 1.0 / math.sqrt(na), 1.0 / math.sqrt(nb), 1.0 / math.sqrt(nc)
        self.r = [(a0 * ka, a1 * ka, a2 * ka), (b0 * kb, b1 * kb, b2 * kb), (c0 * kc, c1 * kc, c2 * kc)]
        return True

    # --- drift correction ------------------------------------------------------------------------
    def _use_compass(self, s, gps_speed: float, t: float) -> bool:
        """AP_AHRS_DCM::use_compass: the compass, unless it has disagreed with a fast GPS course
        by over 45 deg for 2 s while the wind is under 80 % of the ground speed."""
        if not self._have_gps(s) or gps_speed < GPS_SPEED_MIN:
            return True
        course = math.atan2(s.gps.vel_ned[1], s.gps.vel_ned[0])
        if (abs(math.remainder(self.euler[2] - course, 2 * math.pi)) > math.radians(45.0)
                and math.hypot(*self.wind) < 0.8 * gps_speed):
            return t - self._consistent_heading_t <= HEADING_DISAGREE_S
        self._consistent_heading_t = t
        return True

    def _have_gps(self, s) -> bool:
        """A fix to use (AP_AHRS_DCM::have_gps), and a fresh one: ArduPilot waits for AP_GPS's 4 s
        timeout, holding the last fix's position meanwhile (60 m behind in a turn); here a fix
        not renewed FRESH_S past its latency is a silent receiver, and dead reckoning starts."""
        g = s.gps
        return (g is not None and g.fix_type >= 2 and self._gps_use
                and s.time_s - g.time_s <= self._fix_lag + FRESH_S + NO_GPS_PERIOD_S)

    def _yaw_correction(self, s, mag, gps_speed: float, dt: float, fast: bool, params, compass: bool) -> None:
        a, b, c = self.r
        if compass:
            rx = a[0] * mag[0] + a[1] * mag[1] + a[2] * mag[2]
            ry = b[0] * mag[0] + b[1] * mag[1] + b[2] * mag[2]
            n = math.hypot(rx, ry)
            if n < 1e-12:
                return
            me = self._mag_earth
            error, yaw_dt = (rx * me[1] - ry * me[0]) / n, dt
        elif self._have_gps(s) and s.gps_new and gps_speed >= GPS_SPEED_MIN:
            course = math.atan2(s.gps.vel_ned[1], s.gps.vel_ned[0])
            err_rad = math.remainder(course - self.euler[2], 2 * math.pi)
            error, yaw_dt, self._gps_yaw_t = math.sin(err_rad), s.time_s - self._gps_yaw_t, s.time_s
            if yaw_dt > 20.0 or (gps_speed >= 3 * GPS_SPEED_MIN and abs(err_rad) >= 1.047):
                self.r = _from_euler(self.euler[0], self.euler[1], course)   # a very poor yaw: take the GPS's
                self.omega_yaw_p, error = (0.0, 0.0, 0.0), 0.0
        else:
            self.omega_yaw_p = _scaled(self.omega_yaw_p, 0.97)   # the yaw source is lost: decay
            return
        error_z = c[2] * error   # the earth-frame z error in the body frame (as AP_AHRS_DCM's)
        w = self._omega
        spin = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        horiz_acc = math.hypot(self._accel_ef[0], self._accel_ef[1])
        yaw_gain = 0.2 * (4.5 - horiz_acc) if horiz_acc <= 4.0 else 0.1   # less where turns show the heading
        kp_yaw = max(0.05, params["AHRS_YAW_P"])
        wz = error_z * _p_gain(spin) * kp_yaw * yaw_gain * (8.0 if fast else 1.0)
        self.omega_yaw_p = (0.0, 0.0, wz)
        if yaw_dt < 2.0 and spin < SPIN_RATE_LIMIT:
            i = self._i_sum
            self._i_sum = (i[0], i[1], i[2] + error_z * KI_YAW * yaw_dt)
        self.error_yaw = 0.8 * self.error_yaw + 0.2 * abs(error)

    def _drift_correction(self, s, mag, airspeed, gps_speed: float, dt: float, params, fast: bool) -> None:
        t = s.time_s
        compass = self._use_compass(s, gps_speed, t)
        self._yaw_correction(s, mag, gps_speed, dt, fast, params, compass)
        a, b, c = self.r
        fx, fy, fz = s.accel
        n, e, d = a[0] * fx + a[1] * fy + a[2] * fz, b[0] * fx + b[1] * fy + b[2] * fz, c[0] * fx + c[1] * fy + c[2] * fz
        self._accel_ef = (n, e, d)
        sn, se, sd = self._ra_sum
        self._ra_sum = (sn + n * dt, se + e * dt, sd + d * dt)
        self._ra_dt += dt
        fix = s.gps if self._have_gps(s) else None
        good = fix is not None and fix.fix_type >= 3 and fix.satellites >= GPS_MINSATS
        if not good:
            if self._ra_dt < NO_GPS_PERIOD_S:
                return
            speed = airspeed if airspeed is not None else self._last_airspeed
            vel = tuple(x * speed + w for x, w in zip((a[0], b[0], c[0]), self.wind))
            correction_t = t
            self._gps_lock = False
        else:
            if fix.time_s == self._ra_fix_t:
                return   # no new fix
            vel = fix.vel_ned
            correction_t = self._vel_t = fix.time_s
            self._fix_lag = t - fix.time_s   # the receiver's latency, as AP_GPS::get_lag knows it
            if not self._gps_lock:
                self._last_vel = vel
            self._gps_lock = True
            self._last_airspeed = math.hypot(vel[0] - self.wind[0], vel[1] - self.wind[1])
        self._vel = vel
        if fix is not None:
            self._fix, self._offset_ne, self._reckoning = fix, (0.0, 0.0), False
        elif self._fix is not None:
            if not self._reckoning:   # from where the last fix has gone since it was valid
                last, since = self._fix, t - self._ra_dt - self._fix.time_s
                self._offset_ne = (last.vel_ned[0] * since, last.vel_ned[1] * since)
                self._reckoning = True
            self._offset_ne = (self._offset_ne[0] + vel[0] * self._ra_dt, self._offset_ne[1] + vel[1] * self._ra_dt)
        if self._ra_fix_t is None:
            self._ra_fix_t, self._last_vel = correction_t, vel
            return
        scale = 1.0 / (self._ra_dt * STANDARD_GRAVITY)
        gv = GPS_GAIN * scale
        ga_e = _unit(tuple(g + (v - lv) * gv for g, v, lv in zip((0.0, 0.0, -1.0), vel, self._last_vel)))
        ra, ra_dt = _scaled(self._ra_sum, scale), self._ra_dt
        if good:   # one fix behind, as the GPS velocity lags (ra_delayed)
            ra, self._ra_prev = (self._ra_prev or ra), ra
        ga_b = _unit(ra)
        self._ra_sum, self._ra_dt, self._ra_fix_t, self._last_vel = (0.0, 0.0, 0.0), 0.0, correction_t, vel
        if ga_e is None or ga_b is None:
            return
        error = _cross(ga_b, ga_e)
        best = math.sqrt(_dot(error, error)) if _dot(ga_b, ga_e) >= 0.0 else 1.0
        if compass:   # two yaw controllers: the accelerometers' share only when banked
            ez = error[2] * math.sin(abs(self.euler[0])) if self._have_gps(s) else 0.0
            error = (error[0], error[1], ez)
        error = (a[0] * error[0] + b[0] * error[1] + c[0] * error[2],
                 a[1] * error[0] + b[1] * error[1] + c[1] * error[2],
                 a[2] * error[0] + b[2] * error[1] + c[2] * error[2])   # to the body frame: R^T e
        self.error_rp = 0.8 * self.error_rp + 0.2 * best
        spin = math.sqrt(_dot(self._omega, self._omega))
        gain = _p_gain(spin) * max(0.05, params["AHRS_RP_P"]) * (8.0 if fast else 1.0)
        if (fix is not None and gps_speed < GPS_SPEED_MIN and s.accel[0] >= 7.0
                and abs(self.euler[1]) < math.radians(30.0)):
            gain *= 0.5   # a launch's acceleration: less weight on the lagging GPS
        self.omega_p = _scaled(error, gain)
        if spin < SPIN_RATE_LIMIT:
            self._i_sum = tuple(i + e * KI * ra_dt for i, e in zip(self._i_sum, error))
            self._i_time += ra_dt
        if self._i_time >= 5.0:
            lim = GYRO_DRIFT_LIMIT * self._i_time
            self.omega_i = tuple(w + max(-lim, min(lim, i)) for w, i in zip(self.omega_i, self._i_sum))
            self._i_sum, self._i_time = (0.0, 0.0, 0.0), 0.0

    def _estimate_wind(self, airspeed, t: float) -> None:
        """Premerlani's wind from the change of the nose's direction against the ground velocity's
        in a turn; flying straight with a pitot, velocity minus airspeed along the nose. Only on a
        fresh GPS velocity: AP_AHRS_DCM also learns from the last fix while the receiver is silent
        (up to 4 s before it counts as lost), and a turn then teaches it a wrong wind that dead
        reckoning carries on with (seen here: 5 m/s off, 110 m in 30 s)."""
        if t - self._vel_t > FRESH_S:
            return
        nose = (self.r[0][0], self.r[1][0], self.r[2][0])
        vel, last = self._vel, self._last_fuse
        if last is None or t - self._wind_t > 10.0:
            self._wind_t, self._last_fuse, self._last_wind_vel = t, nose, vel
            return
        d_nose = (nose[0] - last[0], nose[1] - last[1], nose[2] - last[2])
        d_len = math.sqrt(d_nose[0] * d_nose[0] + d_nose[1] * d_nose[1] + d_nose[2] * d_nose[2])
        if d_len > 0.2:
            d_vel = tuple(x - y for x, y in zip(vel, self._last_wind_vel))
            v = math.sqrt(_dot(d_vel, d_vel)) / d_len
            s_nose = tuple(x + y for x, y in zip(nose, self._last_fuse))
            s_vel = tuple(x + y for x, y in zip(vel, self._last_wind_vel))
            th = math.atan2(d_vel[1], d_vel[0]) - math.atan2(d_nose[1], d_nose[0])
            ct, st = math.cos(th), math.sin(th)
            w = (0.5 * (s_vel[0] - v * (ct * s_nose[0] - st * s_nose[1])),
                 0.5 * (s_vel[1] - v * (st * s_nose[0] + ct * s_nose[1])),
                 0.5 * (s_vel[2] - v * s_nose[2]))
            if math.sqrt(_dot(w, w)) < math.sqrt(_dot(self.wind, self.wind)) + 20.0:
                self.wind = tuple(0.95 * a + 0.05 * b for a, b in zip(self.wind, w))
            self._wind_t, self._last_fuse, self._last_wind_vel = t, nose, vel
        elif t - self._wind_t > 2.0 and airspeed is not None:
            w = tuple(v - n * airspeed for v, n in zip(vel, nose))
            self.wind = tuple(0.92 * a + 0.08 * b for a, b in zip(self.wind, w))

    # --- what it reports -------------------------------------------------------------------------
    def location(self) -> tuple[float, float, float, bool]:
        """AP_AHRS_DCM::get_location: the last fix moved on along its velocity (or by dead
        reckoning since it), and the baro's height over the origin (the first fix); whether there
        has been a fix (before one, latitude and longitude are 0, as ArduPilot's). ArduPilot moves
        the fix on by the receiver's latency only, a staircase at the GPS rate; here by the time
        since it was valid, for at most FRESH_S past its latency (a silent receiver's last fix is
        not carried on along a turn it no longer sees)."""
        fix, o = self._fix, self._origin
        alt = (o.alt_m if o is not None else 0.0) + self._height
        if fix is None:
            return 0.0, 0.0, alt, False
        lag = 0.0 if self._reckoning else min(self._t - fix.time_s, self._fix_lag + FRESH_S)
        n = self._offset_ne[0] + fix.vel_ned[0] * lag
        e = self._offset_ne[1] + fix.vel_ned[1] * lag
        lat, lon, _ = ned_to_geodetic(Home(fix.lat_deg, fix.lon_deg, 0.0), n, e, 0.0)
        return lat, lon, alt, True
