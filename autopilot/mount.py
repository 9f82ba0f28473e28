"""A simulated servo gimbal, as ArduPilot's AP_Mount drives one with its Servo backend (MNT1_TYPE 1;
ArduPilot's default, 0, is no mount: nothing moves and nothing is reported).

Modes (MAV_MOUNT_MODE), as AP_Mount_Servo::update runs them at 50 Hz:
- RETRACT, NEUTRAL: the MNT1_RETRACT / MNT1_NEUTRAL angles (ArduPilot's defaults, all 0: those
  vector parameters are not in this vehicle's table).
- MAVLINK_TARGETING: the angle or rate target a command set (DO_MOUNT_CONTROL,
  DO_GIMBAL_MANAGER_PITCHYAW). Angle targets are clipped to MNT1_ limits as
  AP_Mount_Backend::set_angle_target clips them; rate targets are integrated each update.
- RC_TARGETING (MNT1_DEFLT_MODE's default): no RC channel carries mount inputs here (RCn_OPTION
  is 0 only), so with valid RC input the sticks read centre, the middle of each MNT1_ range, as
  ArduPilot's with no MOUNTn_ROLL/PITCH/YAW channel; without RC input the target holds.
- GPS_POINT (the ROI): the earth-frame angles from the vehicle to the location.
- HOME_LOCATION: the same toward home. SYSID_TARGET: held (no other system's position is tracked).

AP_Mount_Servo turns the earth-frame target into body-frame servo angles: body-frame yaw within
MNT1_YAW_MIN/MAX, the vehicle's roll and pitch (rotated into the gimbal's yaw) taken off.
SRV_Channels::move_servo then limits each servo to its MNT1_ range.

Where this differs from ArduPilot: the gimbal is simulated. Its three servos (roll, tilt, pan, as
if SERVOn_FUNCTION 8, 7 and 6 were assigned; this vehicle's free outputs carry no function, so
they do not show in SERVO_OUTPUT_RAW) move at most SLEW_RATE toward their limited angles;
ArduPilot's servo backend has no slew rate and, with no feedback from a servo, reports the angle
it commands. Here GIMBAL_DEVICE_ATTITUDE_STATUS and MNT report the servos' angles, which are the
commanded ones once reached within the limits. MNT1_TYPE is read live (ArduPilot: reboot).

Pure: the time, the vehicle's state, home and the parameters are arguments.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavmath.geodesy import geodetic_to_ned
from uavmath.rotations import wrap_pi

C = mavlink
RETRACT, NEUTRAL, MAVLINK_TARGETING, RC_TARGETING, GPS_POINT, SYSID_TARGET, HOME_LOCATION = range(7)
MODES = range(RETRACT, HOME_LOCATION + 1)  # (WPNEXT_OFFSET, 7, is not one ArduPlane 4.5 has)
MOUNT_COMMANDS = frozenset({C.MAV_CMD_DO_SET_ROI, C.MAV_CMD_DO_SET_ROI_LOCATION, C.MAV_CMD_DO_SET_ROI_NONE,
                            C.MAV_CMD_DO_SET_ROI_SYSID, C.MAV_CMD_DO_MOUNT_CONFIGURE, C.MAV_CMD_DO_MOUNT_CONTROL,
                            C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, C.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE})
# COMMAND_LONG carries these commands' param5/6 as degrees (GCS_MAVLINK::command_long_stores_location)
LOCATION_COMMANDS = frozenset({C.MAV_CMD_DO_SET_ROI, C.MAV_CMD_DO_SET_ROI_LOCATION})
RETRACT_ANGLES = NEUTRAL_ANGLES = (0.0, 0.0, 0.0)  # MNT1_RETRACT, MNT1_NEUTRAL defaults, rad
# A loaded hobby servo's 0.2 s per 60 degrees: the simulated gimbal's travel rate, rad/s.
SLEW_RATE = math.radians(300.0)
GIMBAL_DEVICE_ID = 1  # AP_Mount's first instance (_instance + 1)
# AP_Mount_Backend::send_warning_to_GCS's words
INVALID_ANGLES_TEXT = "Mount: invalid angle targets"
INVALID_POINT_TEXT = "Mount: GPS_POINT target invalid"
_ABSOLUTE = frozenset({C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT})
_ABOVE_HOME = frozenset({C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                         # (terrain heights taken as above home: no terrain lookup for the ROI)
                         C.MAV_FRAME_GLOBAL_TERRAIN_ALT, C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})


@dataclass
class Target:
    """Roll and pitch earth-frame; yaw earth-frame (north) when yaw_ef, else body-frame. rad or rad/s."""
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    yaw_ef: bool = False


@dataclass(frozen=True)
class Roi:
    lat_deg: float
    lon_deg: float
    alt_m: float
    absolute: bool  # alt_m AMSL, else above home


def angles_to(home, pos_ned, lat_deg: float, lon_deg: float, alt_above_home: float) -> Target:
    """AP_Mount_Backend::get_angle_target_to_location: the earth-frame pitch (up positive) and yaw
    (from north, east positive) from the vehicle at `pos_ned` (about home) to the location."""
    n, e, d = geodetic_to_ned(home, lat_deg, lon_deg, home.alt_m + alt_above_home)
    dn, de, dd = n - pos_ned[0], e - pos_ned[1], d - pos_ned[2]
    return Target(0.0, math.atan2(-dd, math.hypot(dn, de)), math.atan2(de, dn), True)


def limits(params) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """(roll, pitch, yaw) (min, max) in rad."""
    return tuple((params.si(f"MNT1_{a}_MIN"), params.si(f"MNT1_{a}_MAX")) for a in ("ROLL", "PITCH", "YAW"))


def _clip(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


class Mount:
    def __init__(self) -> None:
        self.mode: int | None = None        # set to MNT1_DEFLT_MODE when first configured
        self.rate_target = False            # mnt_target.target_type RATE, else ANGLE
        self.angle = Target()
        self.rate = Target()
        self.roi: Roi | None = None
        self.sysid = 0                      # DO_SET_ROI_SYSID's system
        self.control = (0, 0)               # GIMBAL_MANAGER_CONFIGURE's primary control (sysid, compid)
        self.output = (0.0, 0.0, 0.0)       # the commanded body-frame (roll, pitch, yaw), rad
        self.servos = (0.0, 0.0, 0.0)       # where the simulated servos are, rad
        self.yaw = 0.0                      # the vehicle's yaw at the last update (earth-frame yaw)
        self._t: float | None = None

    @staticmethod
    def present(params) -> bool:
        return int(params["MNT1_TYPE"]) != 0

    def _configure(self, params) -> bool:
        if not self.present(params):
            return False
        if self.mode is None:  # AP_Mount::init's set_mode_to_default
            self.set_mode_to_default(params)
        return True

    def set_mode(self, mode: int) -> bool:
        if mode not in MODES:
            return False
        self.mode = mode
        return True

    def set_mode_to_default(self, params) -> None:
        self.set_mode(int(params["MNT1_DEFLT_MODE"]))

    # --- targets (AP_Mount_Backend) ---
    def set_angle_target(self, params, roll: float, pitch: float, yaw: float, yaw_ef: bool) -> None:
        """An angle target (rad), roll and pitch within their limits, a body-frame yaw within its."""
        (r0, r1), (p0, p1), (y0, y1) = limits(params)
        if not yaw_ef:  # (an earth-frame yaw is limited once in the body frame)
            yaw = _clip(yaw - 2 * math.pi if yaw > math.pi else yaw, y0, y1)
        self.angle = Target(_clip(roll, r0, r1), _clip(pitch, p0, p1), yaw, yaw_ef)
        self.rate_target = False
        self.mode = MAVLINK_TARGETING

    def set_rate_target(self, roll: float, pitch: float, yaw: float, yaw_ef: bool) -> None:
        """A rate target (rad/s)."""
        self.rate = Target(roll, pitch, yaw, yaw_ef)
        self.rate_target = True
        self.mode = MAVLINK_TARGETING

    def set_roi(self, roi: Roi) -> None:
        self.roi = roi
        self.mode = GPS_POINT

    def clear_roi(self, params) -> None:
        self.roi = None
        if self.mode == GPS_POINT:
            self.set_mode_to_default(params)

    # --- the 50 Hz update (AP_Mount_Servo::update) ---
    def update(self, t: float, st, home, params, rc_valid: bool) -> None:
        if not self._configure(params):
            self._t = None
            return
        dt = 0.0 if self._t is None else min(max(t - self._t, 0.0), 0.2)
        self._t = t
        if st is None:
            return
        self.yaw = st.yaw
        lim = limits(params)
        mode = self.mode
        if mode in (RETRACT, NEUTRAL):
            fixed = RETRACT_ANGLES if mode == RETRACT else NEUTRAL_ANGLES
            self.angle, self.rate_target = Target(*fixed, False), False
        elif mode == RC_TARGETING and rc_valid:
            # centred sticks: the middle of each range, body-frame yaw (no yaw lock)
            self.angle = Target(*((lo + hi) / 2 for lo, hi in lim), False)
            self.rate_target = False
        elif mode in (GPS_POINT, HOME_LOCATION) and home is not None:
            if mode == HOME_LOCATION:
                self.angle, self.rate_target = angles_to(home, st.pos, home.lat_deg, home.lon_deg, 0.0), False
            elif self.roi is not None:
                r = self.roi
                alt = r.alt_m - home.alt_m if r.absolute else r.alt_m
                self.angle, self.rate_target = angles_to(home, st.pos, r.lat_deg, r.lon_deg, alt), False
        if self.rate_target:
            self._integrate(dt, lim, st.yaw)
        if mode in (RETRACT, NEUTRAL):
            self.output = fixed
        else:
            self.output = self._body_frame(self.angle, st, lim)
        step = SLEW_RATE * dt if dt > 0 else math.inf  # (at the first update the servos start there)
        self.servos = tuple(s + _clip(_clip(o, lo, hi) - s, -step, step)
                            for s, o, (lo, hi) in zip(self.servos, self.output, lim))

    def _integrate(self, dt: float, lim, vehicle_yaw: float) -> None:
        """update_angle_target_from_rate: the angle target moves at the rate target, limited."""
        a, r = self.angle, self.rate
        (r0, r1), (p0, p1), (y0, y1) = lim
        if a.yaw_ef != r.yaw_ef:  # into the rate's yaw frame
            a.yaw = wrap_pi(a.yaw + vehicle_yaw) if r.yaw_ef else wrap_pi(a.yaw - vehicle_yaw)
            a.yaw_ef = r.yaw_ef
        a.roll = _clip(a.roll + r.roll * dt, r0, r1)
        a.pitch = _clip(a.pitch + r.pitch * dt, p0, p1)
        a.yaw = wrap_pi(a.yaw + r.yaw * dt) if a.yaw_ef else _clip(a.yaw + r.yaw * dt, y0, y1)

    @staticmethod
    def _body_frame(a: Target, st, lim) -> tuple[float, float, float]:
        """AP_Mount_Servo::update_angle_outputs (no lead filter: MNT1_LEAD_RLL/PTCH's default 0)."""
        (_, _), (_, _), (y0, y1) = lim
        yaw_bf = _clip(wrap_pi(a.yaw - st.yaw) if a.yaw_ef else a.yaw, y0, y1)
        if y0 < y1:  # a pan servo: the lean is taken off in the gimbal's own axes
            c, s = math.cos(yaw_bf), math.sin(yaw_bf)
            lean_r, lean_p = st.roll * c + st.pitch * s, -st.roll * s + st.pitch * c
        else:
            lean_r, lean_p = st.roll, st.pitch
        return a.roll - lean_r, a.pitch - lean_p, yaw_bf

    # --- reporting ---
    def yaw_locked(self) -> bool:
        """Whether the yaw holds an earth-frame heading (AP_Mount_Backend::get_gimbal_device_flags)."""
        if self.mode == MAVLINK_TARGETING:
            return (self.rate if self.rate_target else self.angle).yaw_ef
        return self.mode in (GPS_POINT, SYSID_TARGET, HOME_LOCATION)  # (RC targeting: no yaw lock here)

    def device_flags(self) -> int:
        return ((C.GIMBAL_DEVICE_FLAGS_RETRACT if self.mode == RETRACT else 0)
                | (C.GIMBAL_DEVICE_FLAGS_NEUTRAL if self.mode == NEUTRAL else 0)
                | C.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | C.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
                | C.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
                | (C.GIMBAL_DEVICE_FLAGS_YAW_LOCK if self.yaw_locked() else 0))

    @staticmethod
    def manager_capabilities(params) -> int:
        """AP_Mount_Backend::get_gimbal_manager_capability_flags: an axis where its MIN < MAX."""
        flags = (C.GIMBAL_MANAGER_CAP_FLAGS_HAS_RETRACT | C.GIMBAL_MANAGER_CAP_FLAGS_HAS_NEUTRAL
                 | C.GIMBAL_MANAGER_CAP_FLAGS_HAS_RC_INPUTS | C.GIMBAL_MANAGER_CAP_FLAGS_CAN_POINT_LOCATION_LOCAL
                 | C.GIMBAL_MANAGER_CAP_FLAGS_CAN_POINT_LOCATION_GLOBAL)
        for axis, bits in (("ROLL", ("HAS_ROLL_AXIS", "HAS_ROLL_FOLLOW", "HAS_ROLL_LOCK")),
                           ("PITCH", ("HAS_PITCH_AXIS", "HAS_PITCH_FOLLOW", "HAS_PITCH_LOCK")),
                           ("YAW", ("HAS_YAW_AXIS", "HAS_YAW_FOLLOW", "HAS_YAW_LOCK"))):
            if params[f"MNT1_{axis}_MIN"] < params[f"MNT1_{axis}_MAX"]:
                for b in bits:
                    flags |= getattr(C, f"GIMBAL_MANAGER_CAP_FLAGS_{b}")
        return flags

    def log_row(self) -> tuple[float, ...]:
        """MNT's DRoll, Roll, DPitch, Pitch, DYawB, YawB, DYawE, YawE (deg; NaN: no such target)."""
        nan = math.nan
        r, p, yb = (math.degrees(v) for v in self.servos)
        ye = math.degrees(wrap_pi(self.servos[2] + self.yaw))
        if self.rate_target:
            return nan, r, nan, p, nan, yb, nan, ye
        a = self.angle
        dy = math.degrees(a.yaw)
        return (math.degrees(a.roll), r, math.degrees(a.pitch), p, nan if a.yaw_ef else dy, yb,
                dy if a.yaw_ef else nan, ye)

    # --- the commands (AP_Mount::handle_command, ArduPlane's start_command) ---
    def command(self, cmd: int, p, x: int, y: int, z: float, frame: int, home, params,
                mission: bool = False, source: tuple[int, int] = (0, 0)) -> tuple[int, str | None]:
        """(MAV_RESULT, a STATUSTEXT or None). x, y, z, frame as COMMAND_INT carries them."""
        ok, failed = C.MAV_RESULT_ACCEPTED, C.MAV_RESULT_FAILED
        if cmd in LOCATION_COMMANDS or cmd == C.MAV_CMD_DO_SET_ROI_NONE:
            return self._roi_command(cmd, x, y, z, frame, params, mission)
        if cmd == C.MAV_CMD_DO_SET_ROI_SYSID:
            if self._configure(params):
                self.sysid, self.mode = max(_i(p[0]), 0) & 0xFF, SYSID_TARGET
            return ok, None
        if not self._configure(params):
            return failed, None  # AP_Mount with no backend: no primary mount
        if cmd == C.MAV_CMD_DO_MOUNT_CONFIGURE:
            self.set_mode(_i(p[0]))  # (an invalid mode is ignored)
            return ok, None
        if cmd == C.MAV_CMD_DO_MOUNT_CONTROL:
            if mission:  # ArduPlane's start_command: the angles, whatever the item's mode
                self.set_angle_target(params, *_rad(_f(p[1]), _f(p[0]), _f(p[2])), False)
                return ok, None
            return self._mount_control(p, x, y, z, params)
        if cmd == C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
            return self._pitchyaw(p, x, z, params, mission)
        # DO_GIMBAL_MANAGER_CONFIGURE: who is in primary control
        if not (-3 <= p[0] <= 255 and -3 <= p[1] <= 255) or _i(z) not in (0, GIMBAL_DEVICE_ID):
            return failed, None
        sysid = int(p[0])
        if sysid == -2:
            self.control = source
        elif sysid == -3:
            if self.control == source:
                self.control = (0, 0)
        elif sysid != -1:
            self.control = (sysid, int(p[1]))
        return ok, None

    def _roi_command(self, cmd, x, y, z, frame, params, mission: bool) -> tuple[int, str | None]:
        """GCS_MAVLINK::handle_command_do_set_roi (ArduPlane's mission: the same): a location to
        point at; one all zeros clears it (the default mode if it was pointing there). DO_SET_ROI's
        ROI mode (param1) is not read: ArduPlane takes the location whatever the mode."""
        if cmd == C.MAV_CMD_DO_SET_ROI_NONE:
            if mission:  # ArduPlane's mission: a location never set
                x = y = 0
                z = 0.0
            else:
                if self._configure(params):
                    self.set_mode_to_default(params)  # AP_Mount::handle_command_do_set_roi_none
                return C.MAV_RESULT_ACCEPTED, None
        lat, lon = x / 1e7, y / 1e7
        if not (-90 <= lat <= 90 and -180 <= lon <= 180) or not math.isfinite(z) \
                or frame not in _ABSOLUTE | _ABOVE_HOME:
            return C.MAV_RESULT_DENIED, None  # location_from_command_t
        if self._configure(params):
            if x == 0 and y == 0 and z == 0:
                self.clear_roi(params)
            else:
                self.set_roi(Roi(lat, lon, z, frame in _ABSOLUTE))
        return C.MAV_RESULT_ACCEPTED, None

    def _mount_control(self, p, x, y, z, params) -> tuple[int, str | None]:
        """AP_Mount_Backend::handle_command_do_mount_control: param7 (z) the mode; MAVLINK_TARGETING
        takes pitch, roll, yaw (deg, yaw body-frame) from param1-3, GPS_POINT a location in x, y
        (1e7 degrees) at param4 m above home."""
        mode = _i(z)
        if mode in (RETRACT, NEUTRAL, RC_TARGETING, HOME_LOCATION):
            self.mode = mode
            return C.MAV_RESULT_ACCEPTED, None
        if mode == MAVLINK_TARGETING:
            pitch, roll, yaw = p[0], p[1], p[2]
            if not (abs(pitch) <= 90 and abs(roll) <= 180 and abs(yaw) <= 360):  # (centidegrees, NaN)
                return C.MAV_RESULT_FAILED, INVALID_ANGLES_TEXT
            self.set_angle_target(params, *_rad(roll, pitch, yaw), False)
            return C.MAV_RESULT_ACCEPTED, None
        if mode == GPS_POINT:
            if p[0] != 0 and p[1] != 0 and x == 0 and y == 0:  # lat, lon in param1, 2 (AP 4.2's bug)
                return C.MAV_RESULT_FAILED, INVALID_POINT_TEXT
            self.set_roi(Roi(x / 1e7, y / 1e7, int(_f(p[3])), False))
            return C.MAV_RESULT_ACCEPTED, None
        return C.MAV_RESULT_FAILED, None

    def _pitchyaw(self, p, flags, gimbal, params, mission: bool) -> tuple[int, str | None]:
        """DO_GIMBAL_MANAGER_PITCHYAW: x the GIMBAL_MANAGER_FLAGS, z the gimbal (0 primary, 1)."""
        if _i(gimbal) not in (0, GIMBAL_DEVICE_ID):
            return C.MAV_RESULT_FAILED, None
        if flags & C.GIMBAL_MANAGER_FLAGS_RETRACT:
            self.mode = RETRACT
            return C.MAV_RESULT_ACCEPTED, None
        if flags & C.GIMBAL_MANAGER_FLAGS_NEUTRAL:
            self.mode = NEUTRAL
            return C.MAV_RESULT_ACCEPTED, None
        yaw_ef = bool(flags & C.GIMBAL_MANAGER_FLAGS_YAW_LOCK)
        pitch, yaw, pitch_rate, yaw_rate = p[0], p[1], p[2], p[3]
        # AP_Mission's also wants the angles in range (|pitch| <= 90, |yaw| <= 360)
        in_range = not mission or (abs(pitch) <= 90 and abs(yaw) <= 360)
        if not (math.isnan(pitch) or math.isnan(yaw)) and in_range:
            self.set_angle_target(params, *_rad(0.0, pitch, yaw), yaw_ef)
            return C.MAV_RESULT_ACCEPTED, None
        if not (math.isnan(pitch_rate) or math.isnan(yaw_rate)):
            self.set_rate_target(*_rad(0.0, pitch_rate, yaw_rate), yaw_ef)
            return C.MAV_RESULT_ACCEPTED, None
        return C.MAV_RESULT_FAILED, None


def _f(v: float) -> float:
    return v if math.isfinite(v) else 0.0


def _i(v: float) -> int:
    """A float parameter's integer part; -1 for NaN or infinity (no mode, no gimbal)."""
    return int(v) if math.isfinite(v) else -1


def _rad(*deg: float) -> tuple[float, ...]:
    """A command's degrees (or deg/s), the MAVLink edge's unit, in rad."""
    return tuple(math.radians(d) for d in deg)
