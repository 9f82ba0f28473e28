"""The gimbal as ArduPlane drives a servo mount (AP_Mount, AP_Mount_Servo): ROI pointing, limits,
modes, the ROI and mount commands from COMMAND_LONG/INT and from a mission, the gimbal messages,
and what ArduPlane answers with no mount (MNT1_TYPE 0)."""
import math

import pytest
from pymavlink.DFReader import DFReader_binary
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import mount as MT
from autopilot.mission import MissionItem
from autopilot.mount import Mount, angles_to
from autopilot.navigator import NavState
from autopilot.params import Params
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.services.telemetry import SENDERS
from autopilot.vehicle import Actuators, Autopilot
from harness.inprocess import fly
from harness.plan import mission
from sitl.simulator import DEFAULT_HOME as HOME
from uavmath.geodesy import ned_to_geodetic
from uavmath.rotations import quat_to_euler

C = mav
GCS = (255, 190)
REL = C.MAV_FRAME_GLOBAL_RELATIVE_ALT


def mount_params(**extra) -> Params:
    p = Params()
    p.set("MNT1_TYPE", 1)
    for k, v in extra.items():
        p.set(k, v)
    return p


def state(n=0.0, e=0.0, alt=100.0, roll=0.0, pitch=0.0, yaw=0.0, t=0.0) -> NavState:
    return NavState(t, (n, e, -alt), (18.0, 0.0, 0.0), roll, pitch, yaw, 0.0, 0.0, 0.0, 18.0)


def e7(n: float, e: float) -> tuple[int, int]:
    lat, lon, _ = ned_to_geodetic(HOME, n, e, 0.0)
    return round(lat * 1e7), round(lon * 1e7)


def settle(m: Mount, st: NavState, params, rc_valid=False, seconds=1.0) -> None:
    for k in range(int(seconds / 0.02) + 1):
        m.update(st.t + k * 0.02, st, HOME, params, rc_valid)


def roi(m: Mount, params, n, e, alt_above_home) -> int:
    x, y = e7(n, e)
    return m.command(C.MAV_CMD_DO_SET_ROI_LOCATION, [0.0] * 4, x, y, alt_above_home, REL, HOME, params)[0]


def deg(v):
    return tuple(round(math.degrees(a), 1) for a in v)


# --- geometry ---------------------------------------------------------------------------------

def test_a_location_ahead_and_as_far_below_is_pitch_minus_45_and_to_the_right_is_yaw_90():
    a = angles_to(HOME, (0.0, 0.0, -100.0), *ned_to_geodetic(HOME, 100.0, 0.0, 0.0)[:2], 0.0)
    assert (math.degrees(a.pitch), math.degrees(a.yaw), a.yaw_ef) == (pytest.approx(-45, abs=0.01),
                                                                      pytest.approx(0, abs=0.01), True)
    a = angles_to(HOME, (0.0, 0.0, -100.0), *ned_to_geodetic(HOME, 0.0, 200.0, 0.0)[:2], 100.0)
    assert math.degrees(a.pitch) == pytest.approx(0, abs=0.01) and math.degrees(a.yaw) == pytest.approx(90, abs=0.01)


def test_roi_points_the_servos_in_the_body_frame_lean_and_heading_taken_off():
    p, m = mount_params(), Mount()
    assert roi(m, p, 100.0, 0.0, 0.0) == C.MAV_RESULT_ACCEPTED and m.mode == MT.GPS_POINT
    settle(m, state(pitch=math.radians(10)), p)
    assert deg(m.servos) == (0.0, -55.0, 0.0)  # 45 below the horizon from a nose 10 up
    m2 = Mount()
    roi(m2, p, 0.0, 100.0, 100.0)  # east, level; the vehicle heading east: straight ahead
    settle(m2, state(yaw=math.radians(90), roll=math.radians(20)), p)
    assert deg(m2.servos) == (-20.0, 0.0, 0.0)


def test_limits_as_the_servo_backend_applies_them():
    p, m = mount_params(MNT1_YAW_MIN=-45, MNT1_YAW_MAX=45), Mount()
    roi(m, p, 0.0, 100.0, 100.0)  # due east from a vehicle heading north: body yaw 90, limited
    settle(m, state(), p)
    assert deg(m.servos)[2] == 45.0
    roi(m, p, 100.0, 0.0, 200.0)  # 45 above the horizon: the tilt servo stops at MNT1_PITCH_MAX 20
    settle(m, state(), p)
    assert deg(m.servos)[1] == 20.0 and round(math.degrees(m.output[1])) == 45
    # an angle target is limited where it is set (set_angle_target)
    m.command(C.MAV_CMD_DO_MOUNT_CONTROL, [-120.0, 50.0, 0.0, 0.0], 0, 0, MT.MAVLINK_TARGETING, REL, HOME, p,
              mission=True)
    assert deg((m.angle.roll, m.angle.pitch)) == (30.0, -90.0)


def test_the_servos_slew_at_their_rate():
    p, m = mount_params(), Mount()
    m.command(C.MAV_CMD_DO_MOUNT_CONTROL, [-60.0, 0, 0, 0], 0, 0, MT.MAVLINK_TARGETING, REL, HOME, p)
    st = state()
    m.update(0.0, st, HOME, p, False)  # the first update places the servos at once
    m.command(C.MAV_CMD_DO_MOUNT_CONTROL, [0.0, 0, 0, 0], 0, 0, MT.MAVLINK_TARGETING, REL, HOME, p)
    m.update(0.02, st, HOME, p, False)
    assert math.degrees(m.servos[1]) == pytest.approx(-60 + 300 * 0.02)
    settle(m, st._replace(t=0.04), p, seconds=0.3)
    assert deg(m.servos)[1] == 0.0


# --- modes ------------------------------------------------------------------------------------

def test_default_rc_targeting_centres_with_rc_and_holds_without():
    p, m = mount_params(), Mount()
    settle(m, state(), p, rc_valid=False)
    assert m.mode == MT.RC_TARGETING and deg(m.servos) == (0.0, 0.0, 0.0)
    settle(m, state(), p, rc_valid=True)
    assert deg(m.servos) == (0.0, -35.0, 0.0)  # the middle of -90..20


def test_retract_neutral_rates_and_roi_none_back_to_the_default_mode():
    p, m = mount_params(MNT1_DEFLT_MODE=MT.NEUTRAL), Mount()
    assert m.command(C.MAV_CMD_DO_MOUNT_CONFIGURE, [MT.RETRACT, 0, 0, 0], 0, 0, 0.0, REL, HOME, p)[0] == 0
    settle(m, state(), p)
    assert m.device_flags() & C.GIMBAL_DEVICE_FLAGS_RETRACT and m.mode == MT.RETRACT
    # pitch down at 10 deg/s for a second, yaw locked to north at 20 deg/s
    flags = C.GIMBAL_MANAGER_FLAGS_YAW_LOCK
    assert m.command(C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, [math.nan, math.nan, -10.0, 20.0], flags, 0, 0.0,
                     REL, HOME, p)[0] == C.MAV_RESULT_ACCEPTED
    settle(m, state(), p, seconds=0.98)
    assert math.degrees(m.angle.pitch) == pytest.approx(-10, abs=0.3) and math.degrees(m.angle.yaw) == pytest.approx(20, abs=0.5)
    assert m.angle.yaw_ef and m.device_flags() & C.GIMBAL_DEVICE_FLAGS_YAW_LOCK
    roi(m, p, 100.0, 0.0, 0.0)
    assert m.command(C.MAV_CMD_DO_SET_ROI_NONE, [0.0] * 4, 0, 0, 0.0, REL, HOME, p)[0] == C.MAV_RESULT_ACCEPTED
    assert m.mode == MT.NEUTRAL
    roi(m, p, 100.0, 0.0, 0.0)
    zeros = m.command(C.MAV_CMD_DO_SET_ROI_LOCATION, [0.0] * 4, 0, 0, 0.0, REL, HOME, p)[0]
    assert zeros == C.MAV_RESULT_ACCEPTED and m.roi is None and m.mode == MT.NEUTRAL  # all zeros: cleared
    m.command(C.MAV_CMD_DO_MOUNT_CONTROL, [0, 0, 0, 0], 0, 0, MT.HOME_LOCATION, REL, HOME, p)
    settle(m, state(n=100.0), p)
    assert deg(m.servos)[1:] == (-45.0, 180.0) or deg(m.servos)[1:] == (-45.0, -180.0)  # home: behind, below


def test_a_mission_s_roi_none_clears_only_a_roi_and_mount_control_s_gps_point_takes_x_y():
    p, m = mount_params(), Mount()
    m.command(C.MAV_CMD_DO_MOUNT_CONTROL, [-20.0, 0, 0, 0], 0, 0, 0.0, REL, HOME, p, mission=True)
    m.command(C.MAV_CMD_DO_SET_ROI_NONE, [0.0] * 4, 0, 0, 0.0, REL, HOME, p, mission=True)
    assert m.mode == MT.MAVLINK_TARGETING  # ArduPlane's start_command: no ROI, nothing to clear
    x, y = e7(100.0, 0.0)
    assert m.command(C.MAV_CMD_DO_MOUNT_CONTROL, [0, 0, 0, 0.0], x, y, MT.GPS_POINT, REL, HOME, p)[0] == 0
    m.command(C.MAV_CMD_DO_SET_ROI_NONE, [0.0] * 4, 0, 0, 0.0, REL, HOME, p, mission=True)
    assert m.mode == MT.RC_TARGETING and m.roi is None
    # lat, lon in param1, 2 (ArduPilot 4.2's reading) are refused with ArduPilot's words
    assert m.command(C.MAV_CMD_DO_MOUNT_CONTROL, [23.1, 113.3, 0, 0], 0, 0, MT.GPS_POINT, REL, HOME, p) == (
        C.MAV_RESULT_FAILED, MT.INVALID_POINT_TEXT)


# --- from a ground station -------------------------------------------------------------------

def session(params: Params) -> GcsSession:
    ap = Autopilot(params)
    ap.home = HOME
    ap.set_state(state(n=0.0, alt=100.0, t=3.0))
    hub = VehicleHub(ap, 0.0)
    hub.actuators = Actuators(0.0, 0.0, 0.3, False)
    return GcsSession(hub, 0.0)


def send(s: GcsSession, msg) -> list:
    gcs = mav.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    return mav.MAVLink(None).parse_buffer(s.receive(msg.pack(gcs), 1.0)) or []


def long(s, cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    return send(s, mav.MAVLink_command_long_message(s.sysid, 1, cmd, 0, *p))


def ack(msgs) -> int:
    [a] = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    return a.result


def step(s: GcsSession, seconds=1.0) -> None:
    ap = s.hub.ap
    for k in range(int(seconds / 0.02)):
        ap.payload.update(3.0 + k * 0.02, ap.state, ap.home, ap.params, False)


def test_mount_commands_by_command_long_and_int_and_the_gimbal_messages():
    s = session(mount_params())
    m = s.hub.ap.payload.mount
    lat, lon, _ = ned_to_geodetic(HOME, 100.0, 0.0, 0.0)
    assert ack(long(s, C.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, lat, lon, 0.0)) == C.MAV_RESULT_ACCEPTED
    step(s)
    assert m.mode == MT.GPS_POINT and deg(m.servos)[:2] == (0.0, -45.0)
    assert abs(math.degrees(m.servos[2])) < 0.5  # (COMMAND_LONG's float32 degrees: 0.1 m at 100 m)
    st = SENDERS["GIMBAL_DEVICE_ATTITUDE_STATUS"](s)
    assert deg(quat_to_euler(*st.q)) == deg(m.servos) and st.gimbal_device_id == 1
    assert st.flags == (C.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | C.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
                        | C.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME | C.GIMBAL_DEVICE_FLAGS_YAW_LOCK)
    assert math.isnan(st.angular_velocity_x) and st.time_boot_ms == 3000
    # COMMAND_INT, an AMSL location 100 m east at the vehicle's own height: yaw 90
    x, y = e7(0.0, 100.0)
    out = send(s, mav.MAVLink_command_int_message(s.sysid, 1, C.MAV_FRAME_GLOBAL, C.MAV_CMD_DO_SET_ROI_LOCATION,
                                                  0, 0, 0, 0, 0, 0, x, y, HOME.alt_m + 100.0))
    step(s)
    assert ack(out) == C.MAV_RESULT_ACCEPTED and deg(m.servos) == (0.0, 0.0, 90.0)
    # DO_MOUNT_CONTROL: angles in MAVLINK_TARGETING (param7 2), refused in centidegrees
    assert ack(long(s, C.MAV_CMD_DO_MOUNT_CONTROL, -30, 0, 10, 0, 0, 0, MT.MAVLINK_TARGETING)) == 0
    assert deg((m.angle.pitch, m.angle.yaw)) == (-30.0, 10.0) and not m.angle.yaw_ef
    out = long(s, C.MAV_CMD_DO_MOUNT_CONTROL, -3000, 0, 0, 0, 0, 0, MT.MAVLINK_TARGETING)
    assert ack(out) == C.MAV_RESULT_FAILED and MT.INVALID_ANGLES_TEXT in [t.text for t in out if t.get_type() == "STATUSTEXT"]
    assert ack(long(s, C.MAV_CMD_DO_MOUNT_CONTROL, 0, 0, 0, 0, 0, 0, MT.SYSID_TARGET)) == C.MAV_RESULT_FAILED
    # DO_GIMBAL_MANAGER_PITCHYAW: angles, or FAILED with neither angles nor rates
    assert ack(long(s, C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -20, 30, math.nan, math.nan, 0, 0, 0)) == 0
    assert deg((m.angle.pitch, m.angle.yaw)) == (-20.0, 30.0)
    nan = math.nan
    assert ack(long(s, C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, nan, nan, nan, nan, 0, 0, 0)) == C.MAV_RESULT_FAILED
    # DO_GIMBAL_MANAGER_CONFIGURE -2: the sender takes primary control, and GIMBAL_MANAGER_STATUS says so
    other = GcsSession(s.hub, 0.0, name="second")
    out = long(s, C.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -2, -2, -1, -1, 0, 0, 0)
    assert ack(out) == 0
    [gms] = [x for x in out if x.get_type() == "GIMBAL_MANAGER_STATUS"]
    assert (gms.primary_control_sysid, gms.primary_control_compid, gms.gimbal_device_id) == (*GCS, 1)
    told = [x for x in mav.MAVLink(None).parse_buffer(other.stream(3.0)) or [] if x.get_type() == "GIMBAL_MANAGER_STATUS"]
    assert len(told) == 1 and told[0].primary_control_sysid == GCS[0]  # every link hears of it
    out = long(s, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION)
    [info] = [x for x in out if x.get_type() == "GIMBAL_MANAGER_INFORMATION"]
    assert (round(math.degrees(info.pitch_min)), round(math.degrees(info.pitch_max))) == (-90, 20)
    assert info.cap_flags & C.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_AXIS and info.cap_flags & C.GIMBAL_MANAGER_CAP_FLAGS_HAS_RETRACT
    # a location no vehicle can have: DENIED (location_from_command_t)
    assert ack(long(s, C.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, 95.0, 0.0, 0.0)) == C.MAV_RESULT_DENIED


def test_without_a_mount_arduplane_s_answers_and_no_gimbal_messages():
    s = session(Params())  # MNT1_TYPE 0
    lat, lon, _ = ned_to_geodetic(HOME, 100.0, 0.0, 0.0)
    assert ack(long(s, C.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, lat, lon, 0.0)) == C.MAV_RESULT_ACCEPTED
    assert ack(long(s, C.MAV_CMD_DO_SET_ROI, 3, 0, 0, 0, lat, lon, 0.0)) == C.MAV_RESULT_ACCEPTED
    assert ack(long(s, C.MAV_CMD_DO_SET_ROI_NONE)) == C.MAV_RESULT_ACCEPTED
    for cmd in (C.MAV_CMD_DO_MOUNT_CONTROL, C.MAV_CMD_DO_MOUNT_CONFIGURE, C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
                C.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE):
        assert ack(long(s, cmd, 0, 0, 0, 0, 0, 0, MT.MAVLINK_TARGETING)) == C.MAV_RESULT_FAILED, cmd
    assert SENDERS["GIMBAL_DEVICE_ATTITUDE_STATUS"](s) is None
    out = long(s, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION)
    assert ack(out) == C.MAV_RESULT_ACCEPTED and [x.get_type() for x in out] == ["COMMAND_ACK"]
    assert not any(x.get_type().startswith("GIMBAL") for x in send(s, mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
                   + (mav.MAVLink(None).parse_buffer(s.stream(10.0)) or []))


# --- in a mission, flown --------------------------------------------------------------------------

ROI_NORTH = 900.0


def roi_mission():
    lat, lon, _ = ned_to_geodetic(HOME, ROI_NORTH, 0.0, 0.0)
    items = list(mission(HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_DO_MOUNT_CONTROL, -10, 0, 0),
                         (C.MAV_CMD_DO_SET_ROI_NONE,), (C.MAV_CMD_NAV_WAYPOINT, 350, 0, 50.0),
                         (C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -5, 0, 0, 0), (C.MAV_CMD_DO_SET_ROI_NONE,),
                         (C.MAV_CMD_NAV_WAYPOINT, 700, 0, 50.0)))
    # at waypoint 4: point at the ground ahead (in the second DO_SET_ROI_NONE's place)
    items[6] = MissionItem(6, C.MAV_CMD_DO_SET_ROI_LOCATION, REL, lat_deg=lat, lon_deg=lon, alt_m=0.0)
    return tuple(items)


@pytest.fixture(scope="module")
def roi_flight(tmp_path_factory):
    d = tmp_path_factory.mktemp("mnt")
    since = []

    def pointing_a_second(l) -> bool:  # a second after the ROI item ran: the servos are there
        if 6 in l.ap.reached and not since:
            since.append(l.sim.time_s)
        return bool(since) and l.sim.time_s > since[0] + 1.0
    f = fly(roi_mission(), params=mount_params(), max_s=60, stop_when=pointing_a_second, log_dir=d)
    return f, d


def test_a_mission_s_roi_points_the_gimbal_at_the_ground_ahead_and_mnt_is_logged(roi_flight):
    f, d = roi_flight
    ap = f.ap
    m = ap.payload.mount
    assert m.mode == MT.GPS_POINT and m.roi is not None
    st = ap.state
    # the earth-frame target from where the vehicle is, and the tilt servo taking off its pitch
    n, e, _ = st.pos
    assert math.degrees(m.angle.pitch) == pytest.approx(
        math.degrees(math.atan2(-st.altitude, math.hypot(ROI_NORTH - n, e))), abs=0.5)
    assert math.degrees(m.angle.yaw) == pytest.approx(math.degrees(math.atan2(-e, ROI_NORTH - n)), abs=0.5)
    assert abs(math.degrees(st.roll)) < 10 and abs(math.degrees(st.yaw)) < 10  # flying on north
    assert math.degrees(m.servos[1]) == pytest.approx(math.degrees(m.angle.pitch - st.pitch), abs=3.0)
    [path] = sorted(d.glob("*.BIN"))
    r = DFReader_binary(str(path))
    rows = []
    while (x := r.recv_match(type="MNT")) is not None:
        rows.append(x)
    assert rows and rows[-1].YawE == pytest.approx(math.degrees(st.yaw + m.servos[2]), abs=3)
    # the DO_MOUNT_CONTROL after the takeoff: a mission's DO_SET_ROI_NONE leaves it (no ROI to clear)
    assert any(abs(x.DPitch + 10) < 0.01 for x in rows)


def test_a_mission_with_mount_items_flies_without_a_mount():
    f = fly(roi_mission(), max_s=60, stop_when=lambda l: 4 in l.ap.reached)  # MNT1_TYPE 0
    assert 4 in f.ap.reached and f.ap.payload.mount.mode is None
    assert not any("Skipping" in text for _, text in f.ap.events)
