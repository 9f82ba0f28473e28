"""The telemetry messages a ground-station session sends, one sender each, as ArduPilot's
GCS_MAVLINK::try_send_message gives every message its send_attitude(), send_global_position_int().

A sender takes the session and returns a pymavlink message, or None when it has nothing to say
(no home yet, no actuator output yet). `SENDERS` maps the message name to its sender; the stream
scheduler, REQUEST_MESSAGE and the heartbeat all look a message up there. All the unit conversion
between the autopilot's SI state and MAVLink's integers for telemetry lives here.
"""
from __future__ import annotations

import functools
import math
import time as _time_module  # only for SYSTEM_TIME's unix time, which is wall time by definition
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavmath.constants import STANDARD_GRAVITY
from uavmath.geodesy import ned_to_geodetic
from uavmath.rotations import euler_to_quat, quat_to_euler, wrap_2pi

from .. import modes as M
from ..mount import GIMBAL_DEVICE_ID, limits as mount_limits
from ..navigator import on_ground
from . import firmware
from .param_service import PARAM_CAPABILITIES

if TYPE_CHECKING:
    from .gcs import GcsSession

# ArduPlane's capabilities (GCS_MAVLINK_Plane::capabilities and GCS_MAVLINK::capabilities), only
# those this vehicle has: missions as MISSION_ITEM and MISSION_ITEM_INT, COMMAND_INT, MAVLink 2,
# fence and rally plans, the parameter protocol, MAVLink FTP (@PARAM/param.pck); TERRAIN while
# TERRAIN_ENABLE is 1 (AP_Terrain::update sets it so). Left out as it does not do them:
# SET_POSITION_TARGET_GLOBAL_INT, SET_ATTITUDE_TARGET, COMPASS_CALIBRATION, FLIGHT_TERMINATION.
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
                | mavlink.MAV_PROTOCOL_CAPABILITY_FTP | PARAM_CAPABILITIES)
SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | mavlink.MAV_SYS_STATUS_SENSOR_GPS
           | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY)

Sender = Callable[["GcsSession"], object]
SENDERS: dict[str, Sender] = {}


def sender(name: str, located: bool = False):
    """Register the sender of message `name`. `located`: it reports the aircraft's state, so it
    sends nothing until there is a state and a home to place it against."""
    def register(fn: Sender) -> Sender:
        if name in SENDERS:
            raise ValueError(f"{name} has a sender already: {SENDERS[name].__name__}")
        if located:
            @functools.wraps(fn)
            def send(link):
                ap = link.hub.ap
                return None if ap.state is None or ap.home is None else fn(link)
            SENDERS[name] = send
        else:
            SENDERS[name] = fn
        return fn
    return register


def _time_ms(ap) -> int:
    return int((ap.state_time or 0.0) * 1000) & 0xFFFFFFFF


def _position(ap) -> tuple[float, float, float]:
    """Latitude, longitude (deg) and altitude (m AMSL) of the aircraft."""
    return ned_to_geodetic(ap.home, *ap.state.pos)


def _heading_cdeg(st) -> int:
    return int(math.degrees(wrap_2pi(st.yaw)) * 100) % 36000


# --- state of the vehicle -----------------------------------------------------------------------

@sender("HEARTBEAT")
def send_heartbeat(link):
    ap, C = link.hub.ap, mavlink
    base = C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if ap.armed:
        base |= C.MAV_MODE_FLAG_SAFETY_ARMED
    if ap.mode in (M.STABILIZE, M.FBWA) or ap.mode in M.NEEDS_POSITION:
        base |= C.MAV_MODE_FLAG_STABILIZE_ENABLED
    if ap.mode in (M.AUTO, M.RTL, M.LOITER, M.CIRCLE, M.TAKEOFF, M.GUIDED):
        base |= C.MAV_MODE_FLAG_GUIDED_ENABLED
    if ap.mode == M.AUTO:
        base |= C.MAV_MODE_FLAG_AUTO_ENABLED
    if ap.mode in (M.MANUAL, M.STABILIZE, M.FBWA):
        base |= C.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    status = (C.MAV_STATE_CRITICAL if (ap.failsafe or not link.hub.sim_link_ok) and ap.armed else
              C.MAV_STATE_ACTIVE if ap.armed else C.MAV_STATE_STANDBY)
    return C.MAVLink_heartbeat_message(C.MAV_TYPE_FIXED_WING, C.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                       ap.mode, status, 3)


@sender("AUTOPILOT_VERSION")
def send_autopilot_version(link):
    """As ArduPilot SITL fills it: no middleware, OS version 0 (no --build-dates), board 0, no USB
    vendor or product; the git hash as flight_custom_version; uid2 empty (no board id)."""
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES | (mavlink.MAV_PROTOCOL_CAPABILITY_TERRAIN if link.hub.params["TERRAIN_ENABLE"] == 1 else 0),
        firmware.flight_sw_version(), 0, 0, 0, firmware.custom_version(), [0] * 8, [0] * 8,
        0, 0, firmware.uid(link.sysid), [0] * 18)


@sender("SYS_STATUS")
def send_sys_status(link):
    ap = link.hub.ap
    present = SENSORS
    health = present if link.hub.sim_link_ok else 0
    # Geofence: present and enabled as ArduPilot reports it, healthy while not breached
    # (MAVProxy and QGC read a missing health bit as a breach).
    fence = mavlink.MAV_SYS_STATUS_GEOFENCE
    enabled = present | (fence if ap.params["FENCE_ENABLE"] else 0)
    present |= fence
    if "fence" not in ap.failsafe:
        health |= fence
    # The prearm checks, as GCS::update_sensor_status_flags gives them: present always, enabled
    # when any arming check is (ARMING_CHECK not 0), healthy when armed or the checks pass
    # (QGroundControl's "Ready To Fly" / "Not Ready" is this bit: Vehicle::_handleSysStatus).
    prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    present |= prearm
    if ap.params["ARMING_CHECK"]:
        enabled |= prearm
        if ap.armed or not ap.arming_problems():
            health |= prearm
    b = ap.battery
    return mavlink.MAVLink_sys_status_message(present, enabled, health, 0, int(b.voltage * 1000),
                                              int(b.current * 100), int(round(b.remaining * 100)),
                                              0, 0, 0, 0, 0, 0)


@sender("BATTERY_STATUS")
def send_battery_status(link):
    b = link.hub.ap.battery
    return mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767,
        [min(65534, int(b.voltage * 1000))] + [65535] * 9, int(b.current * 100), int(b.consumed_mah), -1,
        int(round(b.remaining * 100)))


@sender("HOME_POSITION")
def send_home_position(link):
    """As ArduPilot: the position about the navigation origin (here home itself: 0, 0, 0), no
    surface orientation (NaN), the time of the report."""
    ap = link.hub.ap
    h = ap.home
    if h is None:
        return None
    return mavlink.MAVLink_home_position_message(int(h.lat_deg * 1e7), int(h.lon_deg * 1e7), int(h.alt_m * 1000),
                                                 0.0, 0.0, 0.0, [math.nan] * 4, 0.0, 0.0, 0.0,
                                                 int((ap.state_time or 0.0) * 1e6))


@sender("MISSION_CURRENT")
def send_mission_current(link):
    return link.mission_svc.mission_current(link.hub.ap.mission_current)


@sender("POWER_STATUS")
def send_power_status(link):
    """The board supply as ArduPilot SITL reports it (AnalogIn::board_voltage is a fixed 5.0 V,
    no servo rail, no flags): this vehicle models no board supply either."""
    return mavlink.MAVLink_power_status_message(5000, 0, 0)


@sender("RC_CHANNELS")
def send_rc_channels(link):
    """GCS_MAVLINK::send_rc_channels with no receiver: each channel's PWM as RC input has set it
    (RC_CHANNELS_OVERRIDE, MANUAL_CONTROL: autopilot/rc_input.py; 0 before any), chancount 0 (the
    receiver's channel count) and RSSI 0 (AP_RSSI with RSSI_TYPE 0 reads 0, which ArduPilot sends;
    MAVLink's "unknown" would be 255)."""
    ap = link.hub.ap
    pwm = list(ap.rc.radio_in) + [0, 0]
    return mavlink.MAVLink_rc_channels_message(_time_ms(ap), 0, *pwm, 0)


@sender("AHRS")
def send_ahrs(link):
    """GCS_MAVLINK::send_ahrs: the gyro drift, which with the EKF is minus its gyro bias estimate
    (AP_AHRS takes the EKF's; on the truth, AHRS_EKF_TYPE 10, none), and DCM's filtered attitude
    and heading errors (AP_AHRS_DCM's error_rp, error_yaw)."""
    ap = link.hub.ap
    f = ap.ekf.filter if ap.ekf is not None else None
    drift = (-f.bg[0], -f.bg[1], -f.bg[2]) if f is not None else (0.0, 0.0, 0.0)
    dcm = ap.dcm
    errors = (dcm.error_rp, dcm.error_yaw) if dcm is not None else (0.0, 0.0)
    return mavlink.MAVLink_ahrs_message(*drift, 0.0, 0.0, *errors)


@sender("AHRS2")
def send_ahrs2(link):
    """GCS_MAVLINK::send_ahrs2: the secondary estimator, DCM beside the EKF or the truth
    (AP_AHRS::get_secondary_attitude, get_secondary_position): its Euler angles, and its position
    (last fix and dead reckoning) with the baro's altitude AMSL; latitude and longitude 0 before
    the first fix, as ArduPilot's. Nothing before the first sensor reading."""
    dcm = link.hub.ap.dcm
    if dcm is None or dcm.r is None:
        return None
    lat, lon, alt, _ = dcm.location()
    return mavlink.MAVLink_ahrs2_message(*dcm.euler, alt, int(round(lat * 1e7)), int(round(lon * 1e7)))


# AP_AHRS_SIM::send_ekf_status_report: every estimate good, zero variances.
_TRUTH_SOLUTION = (mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_VELOCITY_VERT
                   | mavlink.EKF_POS_HORIZ_REL | mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_POS_VERT_ABS
                   | mavlink.EKF_POS_VERT_AGL | mavlink.EKF_PRED_POS_HORIZ_REL | mavlink.EKF_PRED_POS_HORIZ_ABS)


@sender("EKF_STATUS_REPORT")
def send_ekf_status_report(link):
    """What estimates the attitude and position. The EKF (AHRS_EKF_TYPE 3): its flags and test
    ratios as AP_NavEKF3's send_status_report (estimation/ekf). The simulator's truth
    (AHRS_EKF_TYPE 10): a healthy solution and zero variances, as AP_AHRS_SIM reports it; no flags
    before the first state has arrived."""
    ap = link.hub.ap
    if ap.ekf is not None:
        return mavlink.MAVLink_ekf_status_report_message(*ap.ekf.status())
    flags = _TRUTH_SOLUTION if ap.state is not None else 0
    return mavlink.MAVLink_ekf_status_report_message(flags, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@sender("SYSTEM_TIME")
def send_system_time(link):
    return mavlink.MAVLink_system_time_message(int(_time_module.time() * 1e6), _time_ms(link.hub.ap))


# --- the aircraft's state, once it has one and a home ---------------------------------------------

@sender("ATTITUDE", located=True)
def send_attitude(link):
    ap = link.hub.ap
    st = ap.state
    return mavlink.MAVLink_attitude_message(_time_ms(ap), st.roll, st.pitch, st.yaw, st.p, st.q, st.r)


@sender("GLOBAL_POSITION_INT", located=True)
def send_global_position_int(link):
    ap = link.hub.ap
    st = ap.state
    lat, lon, alt = _position(ap)
    return mavlink.MAVLink_global_position_int_message(
        _time_ms(ap), int(lat * 1e7), int(lon * 1e7), int(alt * 1000), int(st.altitude * 1000),
        *(max(-32768, min(32767, int(v * 100))) for v in st.vel), _heading_cdeg(st))


@sender("LOCAL_POSITION_NED", located=True)
def send_local_position_ned(link):
    ap = link.hub.ap
    return mavlink.MAVLink_local_position_ned_message(_time_ms(ap), *ap.state.pos, *ap.state.vel)


@sender("GPS_RAW_INT", located=True)
def send_gps_raw_int(link):
    ap = link.hub.ap
    sensors = link.hub.sensors
    if sensors is not None:  # the receiver's fix, as ArduPilot reports its GPS (faults: SIM_GPS_*)
        g = sensors.gps
        if g is None:
            return mavlink.MAVLink_gps_raw_int_message(int((ap.state_time or 0) * 1e6), mavlink.GPS_FIX_TYPE_NO_GPS,
                                                       0, 0, 0, 65535, 65535, 0, 65535, 0)
        vn, ve, _ = g.vel_ned
        return mavlink.MAVLink_gps_raw_int_message(
            int(g.time_s * 1e6), g.fix_type, int(round(g.lat_deg * 1e7)), int(round(g.lon_deg * 1e7)),
            int(round(g.alt_m * 1000)), min(65535, int(g.eph_m * 100)), min(65535, int(g.epv_m * 100)),
            int(math.hypot(vn, ve) * 100), int(math.degrees(math.atan2(ve, vn)) * 100) % 36000, g.satellites)
    st = ap.state
    lat, lon, alt = _position(ap)
    cog = int(math.degrees(wrap_2pi(st.course)) * 100) % 36000
    return mavlink.MAVLink_gps_raw_int_message(int((ap.state_time or 0) * 1e6), mavlink.GPS_FIX_TYPE_3D_FIX,
                                               int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 80, 120,
                                               int(st.groundspeed * 100), cog, 12)


@sender("VFR_HUD", located=True)
def send_vfr_hud(link):
    hub = link.hub
    st = hub.ap.state
    _, _, alt = _position(hub.ap)
    thr = int(round((hub.actuators.throttle if hub.actuators else 0.0) * 100))
    return mavlink.MAVLink_vfr_hud_message(st.airspeed, st.groundspeed, _heading_cdeg(st) // 100, thr, alt,
                                           st.climb_rate)


@sender("NAV_CONTROLLER_OUTPUT", located=True)
def send_nav_controller_output(link):
    if link.hub.ap.mode == M.MANUAL:  # ArduPlane: nothing is navigated in MANUAL
        return None
    t = link.hub.ap.telemetry
    return mavlink.MAVLink_nav_controller_output_message(
        math.degrees(t.nav_roll), math.degrees(t.nav_pitch), int(math.degrees(t.nav_bearing)),
        int(math.degrees(t.target_bearing)), int(min(65535, max(0.0, t.wp_dist))), t.alt_error,
        t.aspd_error, t.xtrack_error)


@sender("SERVO_OUTPUT_RAW", located=True)
def send_servo_output_raw(link):
    a = link.hub.actuators
    if a is None:
        return None
    # channels 1-8 and the extension's 9-16, from the one place that knows them all
    return mavlink.MAVLink_servo_output_raw_message(_time_ms(link.hub.ap) * 1000 & 0xFFFFFFFF, 0,
                                                    *link.hub.ap.output_pwm(a))


@sender("RELAY_STATUS")
def send_relay_status(link):
    """AP_Relay::send_relay_status (ArduPilot 4.5): which relays are there (RELAYn_FUNCTION 1) and
    which are on. ArduPlane streams it in no group: sent when asked (REQUEST_MESSAGE,
    SET_MESSAGE_INTERVAL)."""
    ap = link.hub.ap
    on, present = ap.payload.servos.relay_masks(ap.params)
    return mavlink.MAVLink_relay_status_message(_time_ms(ap), on, present)


def _mount(link):
    """The gimbal, or None without one (MNT1_TYPE 0: AP_Mount has no backend and sends nothing)."""
    ap = link.hub.ap
    return ap.payload.mount if ap.payload.mount.present(ap.params) and ap.payload.mount.mode is not None else None


@sender("GIMBAL_DEVICE_ATTITUDE_STATUS")
def send_gimbal_device_attitude_status(link):
    """AP_Mount_Backend::send_gimbal_device_attitude_status (EXTRA3): the servos' roll and pitch
    and body-frame yaw as a quaternion (yaw in the vehicle frame), no rates (NaN), no failures,
    gimbal device 1. ArduPlane 4.5 sends no MOUNT_STATUS (AP_Mount sends this instead)."""
    m = _mount(link)
    if m is None:
        return None
    nan = math.nan
    return mavlink.MAVLink_gimbal_device_attitude_status_message(
        0, 0, _time_ms(link.hub.ap), m.device_flags(), euler_to_quat(*m.servos), nan, nan, nan, 0, nan, nan,
        GIMBAL_DEVICE_ID)


@sender("GIMBAL_MANAGER_INFORMATION")
def send_gimbal_manager_information(link):
    """AP_Mount_Backend::send_gimbal_manager_information (on request): capabilities and the
    MNT1_ limits in rad."""
    m = _mount(link)
    if m is None:
        return None
    p = link.hub.ap.params
    (r0, r1), (p0, p1), (y0, y1) = mount_limits(p)
    return mavlink.MAVLink_gimbal_manager_information_message(
        _time_ms(link.hub.ap), m.manager_capabilities(p), GIMBAL_DEVICE_ID, r0, r1, p0, p1, y0, y1)


@sender("GIMBAL_MANAGER_STATUS")
def send_gimbal_manager_status(link):
    """AP_Mount_Backend::send_gimbal_manager_status (on request, and when control changes): roll
    and pitch locked, who is in primary control (DO_GIMBAL_MANAGER_CONFIGURE), no secondary."""
    m = _mount(link)
    if m is None:
        return None
    flags = mavlink.GIMBAL_MANAGER_FLAGS_ROLL_LOCK | mavlink.GIMBAL_MANAGER_FLAGS_PITCH_LOCK  # (no RC yaw lock)
    return mavlink.MAVLink_gimbal_manager_status_message(_time_ms(link.hub.ap), flags, GIMBAL_DEVICE_ID,
                                                         *m.control, 0, 0)


def camera_feedback(shot):
    """AP_Camera_Backend::send_camera_feedback for one shot (sent to every link as it is taken,
    not streamed): camera 0, ArduPilot's image index, where the vehicle was and its attitude in
    degrees (yaw 0..360, as its yaw_sensor), no focal length, a photo. completed_captures counts
    the camera's hot-shoe feedback, which ArduPilot leaves 0 without a feedback pin; there is none
    here. time_usec: ArduPilot stamps the GPS's UTC; the simulated GPS has no clock, so this is
    the time since boot (the simulator's), as the log's TimeUS."""
    return mavlink.MAVLink_camera_feedback_message(
        int(round(shot.t * 1e6)), 0, 0, shot.img_idx & 0xFFFF, int(round(shot.lat_deg * 1e7)),
        int(round(shot.lon_deg * 1e7)), shot.alt_msl_m, shot.alt_rel_m, math.degrees(shot.roll),
        math.degrees(shot.pitch), math.degrees(wrap_2pi(shot.yaw)), 0.0, mavlink.CAMERA_FEEDBACK_PHOTO, 0)


@sender("WIND", located=True)
def send_wind(link):
    """AP_AHRS's wind estimate: the EKF's wind states, else (on the truth) the wind triangle."""
    ekf = link.hub.ap.ekf
    wn, we, _ = ekf.wind_ned() if ekf is not None else link.hub.ap.state.wind
    speed = math.hypot(wn, we)
    from_deg = math.degrees(math.atan2(-we, -wn)) % 360.0 if speed > 0.1 else 0.0
    return mavlink.MAVLink_wind_message(from_deg, speed, 0.0)


def terrain_report(ap, lat_e7: int, lon_e7: int):
    """AP_Terrain::send_terrain_report for a location (1e7 degrees): with terrain data there and at
    home, the grid spacing (TERRAIN_SPACING), the terrain's height there (m AMSL) and the aircraft's
    height above it (its height above home plus home's terrain minus that terrain's); without, all
    three 0. `pending` and `loaded`: the 4x4 grids still asked of the ground station and those
    held (terrain from the ground station, autopilot/terrain_grid.py); with tiles on disk
    (--terrain) nothing is pending and `loaded` counts the tiles opened."""
    home, st = ap.home, ap.state
    here = ap.terrain_at(lat_e7 / 1e7, lon_e7 / 1e7)
    at_home = ap.terrain_at(home.lat_deg, home.lon_deg) if home is not None else None
    spacing, height, current = 0, 0.0, 0.0
    if st is not None and here is not None and at_home is not None:
        spacing, height = int(ap.params["TERRAIN_SPACING"]), here
        current = st.altitude + at_home - here
    pending, loaded = 0, 0
    if ap.terrain_enabled:
        stats = getattr(ap.terrain, "statistics", None)
        pending, loaded = stats() if stats is not None else (0, ap.terrain.tiles_loaded)
    return mavlink.MAVLink_terrain_report_message(lat_e7, lon_e7, spacing, height, current,
                                                  min(pending, 0xFFFF), min(loaded, 0xFFFF))


@sender("TERRAIN_REPORT", located=True)
def send_terrain_report(link):
    """MSG_TERRAIN (AP_Terrain::send_request): the report at the aircraft, unless TERRAIN_ENABLE
    is 0, and, with terrain asked of the ground stations, a TERRAIN_REQUEST for what is missing
    around the aircraft (at most every 2 s on each link)."""
    ap = link.hub.ap
    if ap.params["TERRAIN_ENABLE"] != 1:
        return None
    lat, lon, _ = _position(ap)
    report = terrain_report(ap, int(round(lat * 1e7)), int(round(lon * 1e7)))
    ask = getattr(ap.terrain, "request", None)
    now = ap.state_time or 0.0
    wanted = ask(now, lat, lon, link.terrain_asked) if ask is not None else None
    if wanted is None:
        return report
    link.terrain_asked = now
    return [report, mavlink.MAVLink_terrain_request_message(*wanted)]


@sender("SIMSTATE", located=True)
def send_simstate(link):
    """ArduPilot SITL's own report of the simulated truth: the HIL link's ground truth, beside
    which ATTITUDE and GLOBAL_POSITION_INT show what the EKF makes of the sensors. The truth's
    accelerations are not in the HIL contract: NaN (unknown)."""
    truth = link.hub.truth
    if truth is not None:
        roll, pitch, yaw = quat_to_euler(*truth.quat)
        (p, q, r), lat, lon = truth.rates, truth.lat_deg, truth.lon_deg
    else:  # no truth handed over: the state, which is the truth with the HIL link's default estimator
        st = link.hub.ap.state
        roll, pitch, yaw, p, q, r = st.roll, st.pitch, st.yaw, st.p, st.q, st.r
        lat, lon, _ = _position(link.hub.ap)
    yaw = math.remainder(yaw, 2 * math.pi)  # ArduPilot's -180..180 (DCM's convention)
    return mavlink.MAVLink_simstate_message(roll, pitch, yaw, math.nan, math.nan, math.nan, p, q, r,
                                            int(lat * 1e7), int(lon * 1e7))


# --- the simulated sensors' readings, as the HIL link decoded them -----------------------------

def _int16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


@sender("RAW_IMU")
def send_raw_imu(link):
    """GCS_MAVLINK::send_raw_imu's units: mG, mrad/s, milligauss, id 0, temperature in cdegC (the
    IMU has no temperature of its own here: the sensors' air temperature)."""
    r = link.hub.sensors
    if r is None:
        return None
    p = link.hub.params  # the calibration (autopilot/params.py): (raw - offset) * scale, compass + offset
    acc = [_int16((a - p[f"INS_ACCOFFS_{x}"]) * p[f"INS_ACCSCAL_{x}"] * 1000.0 / STANDARD_GRAVITY)
           for a, x in zip(r.accel, "XYZ")]
    gyro = [_int16((g - p[f"INS_GYROFFS_{x}"]) * 1000.0) for g, x in zip(r.gyro, "XYZ")]
    mag = [_int16(m * 1e7 + p[f"COMPASS_OFS_{x}"]) for m, x in zip(r.mag, "XYZ")]  # tesla -> milligauss
    return mavlink.MAVLink_raw_imu_message(int(r.time_s * 1e6), *acc, *gyro, *mag, 0,
                                           _int16((r.temperature_k - 273.15) * 100))


@sender("SCALED_PRESSURE")
def send_scaled_pressure(link):
    """The baro (hPa, cdegC) and the pitot's differential pressure (hPa); the pitot has no
    temperature of its own (0: no data, as ArduPilot's field means)."""
    r = link.hub.sensors
    if r is None:
        return None
    return mavlink.MAVLink_scaled_pressure_message(int(r.time_s * 1000) & 0xFFFFFFFF, r.abs_pressure_pa / 100.0,
                                                   r.diff_pressure_pa / 100.0,
                                                   _int16((r.temperature_k - 273.15) * 100), 0)


@sender("VIBRATION")
def send_vibration(link):
    """GCS_MAVLINK::send_vibration: the levels per axis and the clips of the one accelerometer."""
    hub = link.hub
    if hub.sensors is None:
        return None
    x, y, z = hub.vibration.levels()
    return mavlink.MAVLink_vibration_message(int(hub.sensors.time_s * 1e6), x, y, z, hub.vibration.clips, 0, 0)


@sender("EXTENDED_SYS_STATE", located=True)
def send_extended_sys_state(link):
    landed = (mavlink.MAV_LANDED_STATE_ON_GROUND if on_ground(link.hub.ap.state)
              else mavlink.MAV_LANDED_STATE_IN_AIR)
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)
