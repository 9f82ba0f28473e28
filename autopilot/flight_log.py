"""What goes into the onboard log and when: ArduPlane's messages, on simulator time.

`FlightLogger` watches the autopilot. With LOG_DISARMED 0 (ArduPilot's default) arming opens a
new log in the `LogStore` and disarming closes it: each armed flight its own file. With
LOG_DISARMED 1 the vehicle logs disarmed too: a log opens at once (at boot, or when the parameter
is set), carries on through arming, and disarming closes it and opens the next (as ArduPilot's
with LOG_FILE_DSRMROT 1); setting it back to 0 while disarmed closes the log. A log starts as ArduPilot's does
(LoggerMessageWriter_DFLogStart): the FMT of every type, the units (UNIT, MULT, FMTU: every
column's unit and multiplier, ArduPilot's characters), every parameter (PARM), the firmware
banner (MSG "ArduPlane V4.5.7 (...)"), "New mission" and the stored mission (CMD), then the mode
(MODE). Then, keyed on the time passed in (so the same flight writes the same bytes):

    ATT, IMU           25 Hz        CTUN, NTUN, RCIN, RCOU, BARO, BAT   10 Hz
    GPS                each new fix MODE on a change, MSG each STATUSTEXT, PARM each change,
    CMD                each mission item started, and the whole mission when a new one is stored
    CAM                each camera shot (autopilot/camera.py)
    MNT                10 Hz with a gimbal (MNT1_TYPE 1, autopilot/mount.py; ArduPlane's update_logging10)

Names and columns are ArduPilot's (LogStructure.h, ArduPlane/Log.cpp); a column this vehicle
cannot fill honestly is left out (the FMT says which columns there are), e.g. CTUN's RdrOut (a
flying wing has no rudder) and ThrDem, ATT's ErrRP, NTUN's XTi, BAT's VoltR, Temp and Res.
Pure apart from the file the store opens: `step(t, actuators, sensors)` after each control step,
`text(severity, text)` for each STATUSTEXT (the Autopilot's on_text hook).
"""
from __future__ import annotations

import math

from uavmath.geodesy import ned_to_geodetic
from uavmath.rotations import quat_to_euler, wrap_2pi

from . import modes as M
from .dataflash import DataFlashWriter
from .log_store import LogStore
from .mission import MISSION
from .params import BY_NAME
from .services import firmware

# (name, format, columns, units, multipliers): ArduPilot's, less the columns this vehicle cannot
# fill; the unit and multiplier characters are ArduPilot's for each column (LogStructure.h and the
# libraries' and ArduPlane's log structures), the multiplier of the raw stored value (c: B)
FORMATS = (
    ("PARM", "QNff", "TimeUS,Name,Value,Default", "s---", "F---"),
    ("MSG", "QZ", "TimeUS,Message", "s-", "F-"),
    ("MODE", "QMB", "TimeUS,Mode,ModeNum", "s--", "F--"),
    # DesYaw: ArduPlane logs 0 in fixed-wing flight ("Plane does not have the concept of navyaw")
    ("ATT", "QccccCC", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw", "sddddhh", "FBBBBBB"),
    ("IMU", "QBffffffIIBB", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,GH,AH", "s#EEEooo----", "F-000000----"),
    # GMS, GWk 0: no GPS time (AP_GPS's before it has one; the simulator's GPS has no clock)
    ("GPS", "QBBIHBcLLefff", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ",
     "s#-s-S-DUmnhn", "F--C-0BGGB000"),
    ("BARO", "QBffcIB", "TimeUS,I,Alt,Press,Temp,SMS,Health", "s#mPOs-", "F-00BC-"),
    # ThO: throttle output in percent, As: the airspeed estimate (ArduPlane's CTUN.As, the column
    # MAVExplorer's and Mission Planner's airspeed graphs read)
    ("CTUN", "Qccccff", "TimeUS,NavRoll,Roll,NavPitch,Pitch,ThO,As", "sdddd-n", "FBBBB-0"),
    ("NTUN", "QfcccffLLii", "TimeUS,Dist,TBrg,NavBrg,AltErr,XT,AspdE,TLat,TLng,TAlt,TAspd",
     "smddmmnDUmn", "F0BBB00GGBB"),
    ("CMD", "QHHHffffLLfB", "TimeUS,CTot,CNum,CId,Prm1,Prm2,Prm3,Prm4,Lat,Lng,Alt,Frame",
     "s-------DUm-", "F-------GG0-"),
    # CurrTot in mAh: ArduPilot's unit Ah with multiplier C
    ("BAT", "QBfffB", "TimeUS,Inst,Volt,Curr,CurrTot,RemPct", "s#vAa%", "F-00C0"),
    ("RCIN", "QHHHHHHHHHHHHHH", "TimeUS,C1,C2,C3,C4,C5,C6,C7,C8,C9,C10,C11,C12,C13,C14",
     "s" + "Y" * 14, "F" + "-" * 14),
    ("RCOU", "QHHHHHHHHHHHHHH", "TimeUS,C1,C2,C3,C4,C5,C6,C7,C8,C9,C10,C11,C12,C13,C14",
     "s" + "Y" * 14, "F" + "-" * 14),
    ("RCO2", "QHHHH", "TimeUS,C15,C16,C17,C18", "sYYYY", "F----"),
    # each camera shot (AP_Camera_Logging's Write_Camera, 4.5's columns: R and P centidegrees,
    # Y 0..360 centidegrees); GPSTime, GPSWeek 0: the simulated GPS has no clock
    ("CAM", "QBHIHLLeeeccC", "TimeUS,I,Img,GPSTime,GPSWeek,Lat,Lng,Alt,RelAlt,GPSAlt,R,P,Y",
     "s#---DUmmmddh", "F----GGBBBBBB"),
    # the gimbal's desired and actual angles (AP_Mount's LogStructure; Dist NaN: no rangefinder)
    # the simulator's truth, as ArduPilot SITL logs it (AP_SITL's SIM): what the EKF is judged by
    ("SIM", "QccCfLLffff", "TimeUS,Roll,Pitch,Yaw,Alt,Lat,Lng,Q1,Q2,Q3,Q4", "sddhmDU????", "FBBB0GG????"),
    ("MNT", "QBfffffffff", "TimeUS,I,DRoll,Roll,DPitch,Pitch,DYawB,YawB,DYawE,YawE,Dist",
     "s#ddddddddm", "F---------0"),
)
FAST_US = 40_000     # 25 Hz
MEDIUM_US = 100_000  # 10 Hz


def _deg(rad: float) -> float:
    return math.degrees(rad)


def _deg180(rad: float) -> float:
    return math.degrees(math.remainder(rad, 2 * math.pi))


class FlightLogger:
    def __init__(self, autopilot, store: LogStore) -> None:
        self.ap = autopilot
        self.store = store
        self.log: DataFlashWriter | None = None
        self.number: int | None = None        # of the log being written
        self.ground_alt: float | None = None  # the baro's pressure altitude at boot (its calibration)
        self._due: dict[str, int] = {}
        self._mode = None
        self._params: dict[str, float] = {}
        self._params_version = -1
        self._mission_version = -1
        self._current = None
        self._gps_time = None
        self._gps_alt = 0.0   # the last fix's altitude (CAM's GPSAlt)
        self._shot_idx = autopilot.payload.camera.image_index  # the last shot logged
        self._flew = False    # the open log has seen the vehicle armed: disarming ends it
        autopilot.on_text = self.text

    @property
    def t(self) -> float:
        return self.ap.state_time or 0.0

    # --- opening and closing ---
    def _wanted(self) -> bool:
        """AP_Logger's should_log, as far as this vehicle goes: armed, or LOG_DISARMED."""
        return self.ap.armed or self.ap.params["LOG_DISARMED"] == 1

    def _sync(self) -> None:
        """Open a log when one is wanted; close it once the vehicle has disarmed after arming in
        it (the next one, if LOG_DISARMED, opens on the following step), or when none is wanted."""
        if self.log is None:
            if self._wanted():
                self._open()
        elif self.ap.armed:
            self._flew = True
        elif self._flew or not self._wanted():
            self.close()

    def _open(self) -> None:
        self.number, f = self.store.new_log()
        log = self.log = DataFlashWriter(f)
        for spec in FORMATS:
            log.define(*spec)
        t, p = self.t, self.ap.params
        log.start(t)
        for name, value in p.items():
            log.write("PARM", t, name, float(value), BY_NAME[name].default)
        self._params, self._params_version = dict(p.items()), p.version
        for line in firmware.banner():
            log.write("MSG", t, line)
        self._write_mission(t)
        self._due.clear()
        self._mode = None
        self._current = None
        self._gps_time = None
        self._flew = self.ap.armed

    def close(self) -> None:
        if self.log is not None:
            self.log.close()
            self.log = None
            self.store.writing = None

    # --- events ---
    def text(self, severity: int, text: str) -> None:
        """A STATUSTEXT (MSG). Arming says "Throttle armed" after arming, disarming "Throttle
        disarmed" after disarming: the first is the log's, and so is the last."""
        if self.log is None and self._wanted():
            self._open()
        if self.log is not None:
            self.log.write("MSG", self.t, text)
            if self.ap.armed:
                self._flew = True
            elif self._flew:
                self.close()

    def _write_mission(self, t: float) -> None:
        plans = self.ap.plans
        self._mission_version = plans.version(MISSION)
        items = plans.get(MISSION)
        self.log.write("MSG", t, "New mission")
        for it in items:
            self._cmd(t, it, len(items))

    def _cmd(self, t: float, it, total: int) -> None:
        self.log.write("CMD", t, total, it.seq, it.command, it.param1, it.param2, it.param3, it.param4,
                       it.lat_deg, it.lon_deg, it.alt_m, it.frame)

    # --- the step ---
    def step(self, t: float, actuators=None, sensors=None, truth=None) -> None:
        """After each control step at simulator time t: what is due (`truth`: the frame's
        HIL_STATE_QUATERNION, uavlink.hil_types.HilState)."""
        self._sync()
        log = self.log
        if log is None:
            self._shot_idx = self.ap.payload.camera.image_index  # (a shot disarmed is not this log's)
            return
        ap = self.ap
        t_us = int(round(t * 1e6))
        if ap.mode != self._mode:
            self._mode = ap.mode
            log.write("MODE", t, ap.mode, ap.mode)
        if ap.params.version != self._params_version:
            self._params_version = ap.params.version
            for name, value in ap.params.items():
                if self._params.get(name) != value:
                    log.write("PARM", t, name, float(value), BY_NAME[name].default)
                    self._params[name] = value
        plans = ap.plans
        if plans.version(MISSION) != self._mission_version:
            self._write_mission(t)
        items = plans.get(MISSION)
        if ap.mode == M.AUTO and ap.runner is not None and ap.mission_current != self._current:
            self._current = ap.mission_current
            if 0 <= self._current < len(items):
                self._cmd(t, items[self._current], len(items))
        if sensors is not None and sensors.gps is not None and sensors.gps.time_s != self._gps_time:
            self._gps_time = sensors.gps.time_s
            self._gps(t, sensors.gps)
        self._shots()
        if self._due_now("fast", t_us, FAST_US):
            self._fast(t, sensors)
            if truth is not None:
                roll, pitch, yaw = quat_to_euler(*truth.quat)
                log.write("SIM", t, _deg(roll), _deg(pitch), _deg(wrap_2pi(yaw)), truth.alt_m, truth.lat_deg,
                          truth.lon_deg, *truth.quat)
        if self._due_now("medium", t_us, MEDIUM_US):
            self._medium(t, actuators, sensors)

    def _due_now(self, key: str, t_us: int, period_us: int) -> bool:
        due = self._due.get(key)
        if due is not None and t_us < due:
            return False
        self._due[key] = (t_us // period_us + 1) * period_us
        return True

    def _fast(self, t: float, sensors) -> None:
        ap, log = self.ap, self.log
        st = ap.state
        if st is not None:
            tel = ap.telemetry
            log.write("ATT", t, _deg(tel.nav_roll), _deg(st.roll), _deg(tel.nav_pitch), _deg(st.pitch), 0.0,
                      _deg(wrap_2pi(st.yaw)))
        if sensors is not None:
            log.write("IMU", t, 0, *sensors.gyro, *sensors.accel, 0, 0, 1, 1)

    def _medium(self, t: float, actuators, sensors) -> None:
        ap, log = self.ap, self.log
        st, tel = ap.state, ap.telemetry
        if st is not None:
            thr = actuators.throttle if actuators is not None else 0.0
            log.write("CTUN", t, _deg(tel.nav_roll), _deg(st.roll), _deg(tel.nav_pitch), _deg(st.pitch),
                      100.0 * thr, st.airspeed)
            nav = getattr(ap, "_nav", None)
            target = nav[0].target if nav is not None else None
            if target is not None and ap.home is not None and ap.mode != M.MANUAL:
                lat, lon, _ = ned_to_geodetic(ap.home, target[0], target[1], 0.0)
                log.write("NTUN", t, tel.wp_dist, _deg180(tel.target_bearing), _deg180(tel.nav_bearing),
                          tel.alt_error, tel.xtrack_error, tel.aspd_error, lat, lon,
                          round(100 * tel.target_altitude), round(100 * tel.target_airspeed))
        if sensors is not None:
            if self.ground_alt is None:
                self.ground_alt = sensors.pressure_alt_m
            log.write("BARO", t, 0, sensors.pressure_alt_m - self.ground_alt, sensors.abs_pressure_pa,
                      sensors.temperature_k - 273.15, int(sensors.time_s * 1000) & 0xFFFFFFFF, 1)
        if ap.battery_time is not None:
            b = ap.battery
            log.write("BAT", t, 0, b.voltage, b.current, b.consumed_mah, round(100 * b.remaining))
        mount = ap.payload.mount
        if mount.present(ap.params) and mount.mode is not None:
            log.write("MNT", t, 0, *mount.log_row(), math.nan)
        # RC input and outputs as RC_CHANNELS and SERVO_OUTPUT_RAW report them
        log.write("RCIN", t, *ap.rc.radio_in[:14])
        if actuators is not None:
            pwm = ap.output_pwm(actuators)
            log.write("RCOU", t, *pwm[:14])
            log.write("RCO2", t, *pwm[14:], 0, 0)  # (no channels 17 and 18)

    def _shots(self) -> None:
        camera = self.ap.payload.camera
        if camera.image_index != self._shot_idx:
            for shot in camera.since(self._shot_idx):
                self._cam(shot)
            self._shot_idx = camera.image_index

    def _cam(self, shot) -> None:
        self.log.write("CAM", shot.t, 0, shot.img_idx & 0xFFFF, 0, 0, shot.lat_deg, shot.lon_deg, shot.alt_msl_m,
                       shot.alt_rel_m, self._gps_alt, _deg(shot.roll), _deg(shot.pitch), _deg(wrap_2pi(shot.yaw)))

    def _gps(self, t: float, fix) -> None:
        self._gps_alt = fix.alt_m
        vn, ve, vd = fix.vel_ned
        log = self.log
        log.write("GPS", t, 0, fix.fix_type, 0, 0, fix.satellites, fix.eph_m, fix.lat_deg, fix.lon_deg, fix.alt_m,
                  math.hypot(vn, ve), math.degrees(math.atan2(ve, vn)) % 360.0, vd)
