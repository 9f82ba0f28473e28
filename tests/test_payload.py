"""The payload commands as ArduPlane runs them: output channels and relays (AP_ServoRelayEvents),
the camera's shots (AP_Camera) with their CAMERA_FEEDBACK and CAM log message, from a mission and
from COMMAND_LONG."""
import math

import pytest
from pymavlink.DFReader import DFReader_binary
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.camera import Camera
from autopilot.mission import MissionItem
from autopilot.navigator import NavState
from autopilot.params import Params
from autopilot.servo_relay import ServoRelay, in_use_text
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.services.telemetry import SENDERS
from autopilot.vehicle import Actuators, Autopilot
from harness.inprocess import fly
from harness.plan import mission
from sitl.simulator import DEFAULT_HOME as HOME
from uavmath.geodesy import geodetic_to_ned

C = mav
GCS = (255, 190)


def camera_params(**extra) -> Params:
    p = Params()
    p.set("CAM1_TYPE", 1)
    for k, v in extra.items():
        p.set(k, v)
    return p


def at(t: float, n: float = 0.0, e: float = 0.0, roll: float = 0.0) -> NavState:
    return NavState(t, (n, e, -50.0), (18.0, 0.0, 0.0), roll, 0.05, 0.0, 0.0, 0.0, 0.0, 18.0)


# --- servos and relays, the pure core --------------------------------------------------------

def test_set_servo_on_a_free_channel_and_refused_on_one_the_flight_controller_drives():
    p, s = Params(), ServoRelay()
    assert s.set_servo(p, 6, 1900) == (True, None) and s.output(6, 0) == 1900
    assert s.set_servo(p, 1, 1900) == (False, in_use_text(1))  # SERVO1_FUNCTION: a surface
    assert s.set_servo(p, 4, 1200) == (False, in_use_text(4))  # the throttle
    assert s.set_servo(p, 17, 1500) == (False, None) and s.set_servo(p, 0, 1500) == (False, None)
    p.set("SERVO1_FUNCTION", 0)  # Disabled: the channel is free, as ArduPilot's k_none
    assert s.set_servo(p, 1, 1100)[0]


def test_repeat_servo_toggles_pwm_and_trim_for_its_count_and_period():
    p, s = Params(), ServoRelay()
    p.set("SERVO7_TRIM", 1400)
    assert s.repeat_servo(p, 7, 1900, 3, 2.0, 10.0) == (True, None)
    seen = []
    t = 10.0
    while t < 20.0:
        s.update(t)
        seen.append((round(t, 2), s.output(7, 0)))
        t += 0.02
    changes = [seen[0]] + [b for a, b in zip(seen, seen[1:]) if a[1] != b[1]]
    # the PWM at once, then every half period the trim or the PWM, three cycles, ending on the trim
    assert changes == [(10.0, 1900), (11.0, 1400), (12.0, 1900), (13.0, 1400), (14.0, 1900), (15.0, 1400)]
    assert not s.repeating


def test_a_set_servo_cancels_the_repeat_on_its_channel():
    p, s = Params(), ServoRelay()
    s.repeat_servo(p, 5, 1900, 10, 1.0, 0.0)
    s.set_servo(p, 5, 1200)
    for k in range(100):
        s.update(k * 0.02)
    assert s.output(5, 0) == 1200 and not s.repeating


def test_relays_act_only_with_relay_function_and_repeat_toggles():
    p, s = Params(), ServoRelay()
    assert s.set_relay(p, 0, 1) == (False, None)  # RELAY1_FUNCTION 0: none (ArduPilot's default)
    p.set("RELAY1_FUNCTION", 1)
    assert s.set_relay(p, 0, 1)[0] and s.relays[0]
    assert s.set_relay(p, 0, 2)[0] and not s.relays[0]  # anything else toggles
    assert s.relay_masks(p) == (0, 1)
    s.repeat_relay(p, 0, 2, 1.0, 0.0)
    states = []
    for k in range(150):
        s.update(k * 0.02)
        states.append(s.relays[0])
    assert sum(a != b for a, b in zip(states, states[1:])) == 3  # 4 toggles, the first at once


# --- the camera, the pure core ----------------------------------------------------------------

def test_no_camera_no_shots():
    cam, p = Camera(), Params()  # CAM1_TYPE 0, ArduPilot's default
    assert not cam.take_picture(1.0, at(1.0), HOME, p)
    p.set("CAM1_TRIGG_DIST", 10)
    for k in range(100):
        cam.update(k * 0.1, at(k * 0.1, n=k * 2.0), HOME, p, True)
    assert cam.image_index == 0


def test_a_shot_within_the_minimum_interval_waits_and_is_then_taken():
    cam, p = Camera(), camera_params(CAM1_INTRVAL_MIN=2.0)
    assert cam.take_picture(5.0, at(5.0), HOME, p)
    assert not cam.take_picture(6.0, at(6.0), HOME, p)
    for k in range(31):
        cam.update(6.0 + 0.1 * k, at(6.0 + 0.1 * k), HOME, p, True)
    assert [s.img_idx for s in cam.shots] == [1, 2] and cam.shots[1].t == pytest.approx(7.0)


def test_time_triggering_takes_its_count_at_its_interval():
    cam, p = Camera(), camera_params()
    assert cam.take_multiple(2.0, 3, p)
    for k in range(500):
        cam.update(10 + 0.02 * k, at(10 + 0.02 * k), HOME, p, True)
    assert [round(s.t, 2) for s in cam.shots] == [10.0, 12.0, 14.0]


def test_distance_triggering_waits_while_banked_beyond_cam_max_roll():
    cam, p = Camera(), camera_params(CAM1_TRIGG_DIST=20, CAM_MAX_ROLL=15)
    cam.update(0.0, at(0.0), HOME, p, True)
    cam.update(1.0, at(1.0, n=25.0, roll=math.radians(30)), HOME, p, True)
    assert cam.image_index == 0
    cam.update(1.1, at(1.1, n=27.0), HOME, p, True)
    assert cam.image_index == 1


# --- flown: a survey leg, a shot at an item, a servo from the mission, the CAM log --------------

def survey_flight(tmp_path=None, extra=()):
    items = mission(HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_NAV_WAYPOINT, 200, 0, 50.0),
                    (C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 50.0, 0, 1),  # every 50 m, and one at once
                    (C.MAV_CMD_DO_SET_SERVO, 6, 1900), (C.MAV_CMD_DO_SET_SERVO, 1, 1900),
                    (C.MAV_CMD_NAV_WAYPOINT, 600, 0, 50.0), (C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 0.0),
                    (C.MAV_CMD_NAV_WAYPOINT, 800, 0, 50.0), *extra)
    return items, fly(items, params=camera_params(), max_s=120, stop_when=lambda l: 6 in l.ap.reached,
                      log_dir=tmp_path)


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    d = tmp_path_factory.mktemp("survey")
    items, flight = survey_flight(d)
    return items, flight, d


def test_a_survey_leg_with_trigger_distance_50_m_over_400_m_gives_8_shots_50_m_apart(survey):
    _, f, _ = survey
    shots = list(f.ap.payload.camera.shots)
    assert 7 <= len(shots) <= 9
    ned = [geodetic_to_ned(HOME, s.lat_deg, s.lon_deg, s.alt_msl_m) for s in shots]
    gaps = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(ned, ned[1:])]
    assert all(50.0 <= g < 53.0 for g in gaps), gaps
    assert all(190 < n < 610 and abs(e) < 25 for n, e, _ in ned)  # along the leg
    assert all(abs(s.alt_rel_m - 50) < 12 for s in shots) and [s.img_idx for s in shots] == list(range(1, len(shots) + 1))


def test_the_mission_s_set_servo_sets_channel_6_and_channel_1_is_refused(survey):
    _, f, _ = survey
    ap = f.ap
    assert ap.payload.servos.output(6, 0) == 1900 and 1 not in ap.payload.servos.pwm
    assert (mav.MAV_SEVERITY_INFO, in_use_text(1)) in ap.events
    pwm = ap.output_pwm(Actuators(0.0, 0.0, 0.5, False))
    assert len(pwm) == 16 and pwm[5] == 1900 and pwm[0] == 1500


def test_each_shot_is_logged_as_cam(survey):
    _, f, d = survey
    [path] = sorted(d.glob("*.BIN"))
    r = DFReader_binary(str(path))
    cams, rco = [], []
    while (m := r.recv_match(type=["CAM", "RCOU"])) is not None:
        (cams if m.get_type() == "CAM" else rco).append(m)
    shots = list(f.ap.payload.camera.shots)
    assert [c.Img for c in cams] == [s.img_idx for s in shots]
    assert cams[0].Lat == pytest.approx(shots[0].lat_deg, abs=1e-6) and cams[0].RelAlt == pytest.approx(
        shots[0].alt_rel_m, abs=0.02)
    assert rco[-1].C6 == 1900


def test_digicam_control_shoots_once_where_the_item_is_met():
    shoot = MissionItem(3, C.MAV_CMD_DO_DIGICAM_CONTROL, C.MAV_FRAME_MISSION, lat_deg=1e-7)  # x = 1: shoot
    items = mission(HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_NAV_WAYPOINT, 200, 0, 50.0),
                    (C.MAV_CMD_DO_DIGICAM_CONFIGURE,), (C.MAV_CMD_NAV_WAYPOINT, 400, 0, 50.0))
    items = items[:3] + (shoot,) + items[4:]
    f = fly(items, params=camera_params(), max_s=90, stop_when=lambda l: 4 in l.ap.reached)
    [shot] = f.ap.payload.camera.shots
    n, e, _ = geodetic_to_ned(HOME, shot.lat_deg, shot.lon_deg, shot.alt_msl_m)
    assert abs(n - 200) < 20 and abs(e) < 20  # where waypoint 2 was reached, the item after it met


# --- from a ground station ---------------------------------------------------------------------

def located_session(ap: Autopilot | None = None) -> GcsSession:
    ap = ap or Autopilot(camera_params())
    ap.home = HOME
    ap.set_state(at(3.0, n=100.0))
    hub = VehicleHub(ap, 0.0)
    hub.actuators = Actuators(0.0, 0.0, 0.3, False)
    return GcsSession(hub, 0.0)


def command(s: GcsSession, cmd: int, *params: float) -> list:
    p = list(params) + [0.0] * (7 - len(params))
    gcs = mav.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    msg = mav.MAVLink_command_long_message(s.sysid, 1, cmd, 0, *p)
    return mav.MAVLink(None).parse_buffer(s.receive(msg.pack(gcs), 1.0)) or []


def ack(msgs) -> int:
    [a] = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    return a.result


def test_command_long_set_servo_6_shows_in_servo_output_raw_and_channel_1_fails():
    s = located_session()
    assert ack(command(s, C.MAV_CMD_DO_SET_SERVO, 6, 1900)) == C.MAV_RESULT_ACCEPTED
    assert SENDERS["SERVO_OUTPUT_RAW"](s).servo6_raw == 1900
    assert ack(command(s, C.MAV_CMD_DO_SET_SERVO, 12, 1234)) == C.MAV_RESULT_ACCEPTED
    assert SENDERS["SERVO_OUTPUT_RAW"](s).servo12_raw == 1234  # the extension's channels 9-16
    out = command(s, C.MAV_CMD_DO_SET_SERVO, 1, 1900)
    assert ack(out) == C.MAV_RESULT_FAILED
    assert in_use_text(1) in [m.text for m in out if m.get_type() == "STATUSTEXT"]


def test_command_long_relay_and_relay_status():
    s = located_session()
    assert ack(command(s, C.MAV_CMD_DO_SET_RELAY, 0, 1)) == C.MAV_RESULT_FAILED  # no relay configured
    s.hub.params.set("RELAY1_FUNCTION", 1)
    assert ack(command(s, C.MAV_CMD_DO_SET_RELAY, 0, 1)) == C.MAV_RESULT_ACCEPTED
    rs = SENDERS["RELAY_STATUS"](s)
    assert (rs.on, rs.present) == (1, 1)


def test_a_shot_commanded_sends_camera_feedback_to_every_link():
    ap = Autopilot(camera_params())
    a = located_session(ap)
    b = GcsSession(a.hub, 0.0, name="second")
    out = command(a, C.MAV_CMD_DO_DIGICAM_CONTROL, 0, 0, 0, 0, 1)  # param5 1: shoot
    assert ack(out) == C.MAV_RESULT_ACCEPTED
    [fb] = [m for m in out if m.get_type() == "CAMERA_FEEDBACK"]
    [fb2] = [m for m in mav.MAVLink(None).parse_buffer(b.stream(3.0)) or [] if m.get_type() == "CAMERA_FEEDBACK"]
    assert fb.img_idx == fb2.img_idx == 1 and fb.flags == C.CAMERA_FEEDBACK_PHOTO
    n, e, _ = geodetic_to_ned(HOME, fb.lat / 1e7, fb.lng / 1e7, fb.alt_msl)
    assert (round(n), round(e), round(fb.alt_rel)) == (100, 0, 50)
    assert fb.pitch == pytest.approx(math.degrees(0.05), abs=1e-3) and fb.time_usec == 3_000_000


def test_image_start_capture_answers_as_arduplane():
    s = located_session(Autopilot(Params()))  # CAM1_TYPE 0: no camera
    assert ack(command(s, C.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1)) == C.MAV_RESULT_FAILED
    s = located_session()
    assert ack(command(s, C.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 5)) == C.MAV_RESULT_DENIED  # no interval
    assert ack(command(s, C.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1)) == C.MAV_RESULT_ACCEPTED
    assert s.hub.ap.payload.camera.image_index == 1


# --- uav-gcs fly's report ------------------------------------------------------------------------

def test_fly_report_lists_the_geotags_once_each_and_json_has_them():
    from gcs_tools.fly import Report, geotags
    from autopilot.services.telemetry import camera_feedback
    from autopilot.camera import Shot
    shots = [Shot(k, 10.0 + k, 23.1 + k * 1e-4, 113.2, 80.0, 50.0, 0.0, 0.0, 0.0) for k in (1, 2)]
    msgs = [camera_feedback(s) for s in shots]
    tags = geotags(msgs + msgs[1:])  # a repeated message counts once
    assert [t["img_idx"] for t in tags] == [1, 2]
    assert tags[1] == {"img_idx": 2, "t_s": 12.0, "lat": pytest.approx(23.1002), "lon": pytest.approx(113.2),
                       "alt": 80.0}
    r = Report("m", geotags=tags, geotag_count=len(tags))
    d = r.as_dict()
    assert d["geotag_count"] == 2 and d["geotags"][0]["img_idx"] == 1
