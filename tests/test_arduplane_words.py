"""The vehicle says what ArduPlane says for the events it has (ArduPilot-style test scripts wait
for these exact STATUSTEXTs), and nothing where ArduPlane says nothing. The format strings are
ArduPilot's: AP_Mission.cpp, ArduPlane/commands_logic.cpp, AP_Landing_Slope.cpp, events.cpp,
AP_BattMonitor, AC_Fence, AP_Arming."""
import re

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.fence import Fence, fence_message
from autopilot.mission import FENCE, MISSION
from autopilot.navigator import MISSION_COMPLETE_TEXT, NavState
from autopilot.params import Params
from autopilot.vehicle import Autopilot, Battery, failsafe_kind
from harness.inprocess import fly
from harness.plan import fence_box, mission, square
from sitl.simulator import DEFAULT_HOME

C = mavlink
INFO, WARNING, CRITICAL, NOTICE = (C.MAV_SEVERITY_INFO, C.MAV_SEVERITY_WARNING, C.MAV_SEVERITY_CRITICAL,
                                   C.MAV_SEVERITY_NOTICE)


def texts(ap, since=0):
    return [t for _, t in ap.events[since:]]


def vehicle(volts=16.8, mission_items=None) -> Autopilot:
    """At rest at home with a battery reading, the mission stored (the square by default)."""
    ap = Autopilot()
    assert ap.plans.replace(MISSION, mission_items or square(DEFAULT_HOME)) == []
    ap.set_state_geodetic(0.0, DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_m, (0.0, 0.0, 0.0),
                          (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    ap.set_battery(0.0, Battery(voltage=volts, remaining=1.0))
    return ap


def airborne(ap, n=300.0, alt=80.0) -> None:
    ap.set_state(NavState(0.0, (n, 0.0, -alt), (18.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 18.0))


def test_no_home_set_text_and_throttle_armed():
    ap = vehicle()
    assert texts(ap) == []  # ArduPlane has no "Home set": HOME_POSITION tells
    assert ap.set_mode(M.FBWA)[0] and ap.arm()[0]
    assert ap.events == [(INFO, "Throttle armed")]
    assert ap.disarm()[0] and ap.events[-1] == (INFO, "Throttle disarmed")


def test_each_failed_arming_check_is_its_own_arm_text():
    ap = Autopilot()
    ok, why = ap.arm()
    assert not ok
    assert ap.events == [(CRITICAL, "Arm: AHRS: not healthy"), (CRITICAL, "Arm: AHRS: waiting for home"),
                         (CRITICAL, "Arm: Battery 1 unhealthy")]
    low = vehicle(volts=14.9)
    assert low.arm() == (False, "Arm: Battery 1 below minimum arming voltage")
    assert texts(low) == ["Arm: Battery 1 below minimum arming voltage"]


def test_disarm_refused_in_flight_says_nothing():
    ap = vehicle()
    assert ap.set_mode(M.FBWA)[0] and ap.arm()[0]
    airborne(ap)
    said = len(ap.events)
    assert ap.disarm() == (False, "Disarm refused: flying (use force)")
    assert ap.events[said:] == []  # the reason is the command's answer, as ArduPlane's refusal


def test_battery_failsafes_in_ap_battmonitor_words():
    ap = vehicle()
    assert ap.set_mode(M.FBWA)[0] and ap.arm()[0]
    airborne(ap)
    ap.set_battery(1.0, Battery(voltage=14.3, consumed_mah=1753.4, remaining=0.2))
    ap.step(1.0)
    assert ap.events[-1] == (WARNING, "Battery 1 is low 14.30V used 1753 mAh")
    assert ap.mode == M.RTL  # BATT_FS_LOW_ACT 1; no text of its own: the HEARTBEAT shows it
    ap.set_battery(2.0, Battery(voltage=13.5, consumed_mah=2000.0, remaining=0.08))
    ap.step(2.0)
    assert (WARNING, "Battery 1 is critical 13.50V used 2000 mAh") in ap.events
    assert failsafe_kind("Battery 1 is low 14.30V used 1753 mAh") == "battery low"


def test_gcs_failsafe_on_and_cleared():
    ap = vehicle()
    assert ap.set_mode(M.AUTO)[0] and ap.arm()[0]
    airborne(ap)
    ap.gcs_lost()
    assert ap.mode == M.RTL and ap.events[-1] == (WARNING, "GCS Failsafe On: switched to RTL")
    ap.gcs_regained()
    assert ap.events[-1] == (WARNING, "GCS Failsafe Cleared")


def test_gcs_failsafe_names_the_mode_as_arduplane_does():
    p = Params()
    p.set("FS_LONG_ACTN", 0)  # continue
    ap = vehicle()
    ap.params = p
    assert ap.set_mode(M.FBWA)[0] and ap.arm()[0]
    airborne(ap)
    ap.gcs_lost()
    assert ap.events[-1] == (WARNING, "GCS Failsafe On: switched to FLY_BY_WIRE_A")


def test_fence_breach_names_the_fences():
    assert fence_message(["Polygon"], "breached") == "Polygon fence breached"
    assert fence_message(["Max Alt", "Polygon"], "breached") == "Max Alt and Polygon fences breached"
    assert fence_message(["Max Alt", "Circle", "Polygon"], "disabled") == "Max Alt, Circle and Polygon fences disabled"
    fence = Fence.from_items(fence_box(DEFAULT_HOME, -100, -100, 100, 100), DEFAULT_HOME, alt_max_m=120.0)
    assert fence.breached_types((0.0, 0.0, -50.0)) == []
    assert fence.breached_types((200.0, 0.0, -50.0)) == ["Polygon"]
    assert fence.breached_types((200.0, 0.0, -150.0)) == ["Max Alt", "Polygon"]
    ap = vehicle()
    assert ap.plans.replace(FENCE, fence_box(DEFAULT_HOME, -100, -100, 100, 100)) == []
    assert ap.set_mode(M.AUTO)[0] and ap.arm()[0]
    airborne(ap, n=200.0)
    ap.step(1.0)
    assert (NOTICE, "Polygon fence breached") in ap.events and ap.mode == M.RTL
    assert failsafe_kind("Polygon fence breached") == "fence breach"


@pytest.fixture(scope="module")
def jump_flight():
    """Takeoff, a speed change, a leg, a counted DO_JUMP, another leg: no landing, so the mission
    completes and RTL takes over."""
    items = mission(DEFAULT_HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_DO_CHANGE_SPEED, 0, 20, -1),
                    (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0), (C.MAV_CMD_DO_JUMP, 2, 1),
                    (C.MAV_CMD_NAV_WAYPOINT, 300, 300, 50.0))
    return fly(items, seed=1, max_s=300,
               stop_when=lambda ls: any(t == MISSION_COMPLETE_TEXT for _, t in ls.ap.events))


def test_mission_items_are_announced_and_completed_in_arduplane_words(jump_flight):
    said = [t for t in texts(jump_flight.ap) if not t.startswith(("Reached waypoint", "EKF3 "))]  # (EKF3: test_faults_on_ekf)
    assert said == ["Throttle armed", "Mission: 1 Takeoff", said[2], "Mission: 2 ChangeSpeed", "Set airspeed 20 m/s",
                    "Mission: 3 WP", "Mission: 4 Jump 1/1", "Mission: 2 ChangeSpeed", "Set airspeed 20 m/s",
                    "Mission: 3 WP", "Mission: 5 WP", MISSION_COMPLETE_TEXT]
    assert re.fullmatch(r"Takeoff complete at \d+\.\d\dm", said[2])
    reached = [t for t in texts(jump_flight.ap) if t.startswith("Reached waypoint")]
    assert [re.fullmatch(r"Reached waypoint #(\d+) dist \d+m", t).group(1) for t in reached] == ["3", "3", "5"]


def test_the_end_of_a_mission_is_rtl(jump_flight):
    ap = jump_flight.ap
    assert ap.mode == M.RTL and ap.armed
    assert ap.events[-1] == (INFO, MISSION_COMPLETE_TEXT)
    # MISSION_ITEM_REACHED for the takeoff, the waypoints and the DO_CHANGE_SPEED ArduPlane verifies
    assert ap.reached == [1, 2, 3, 2, 3, 5]


# --- DO_CHANGE_SPEED as ArduPlane's do_change_speed --------------------------------------

def test_an_airspeed_within_the_limits_is_flown_and_said():
    ap = vehicle()
    assert ap.set_mode(M.AUTO)[0] and ap.arm()[0]
    assert ap.change_speed(16.0) == (True, "airspeed 16")
    assert ap.airspeed_target == 16.0 and ap.events[-1] == (INFO, "Set airspeed 16 m/s")
    assert ap.change_speed(21.7)[0] and ap.events[-1] == (INFO, "Set airspeed 21 m/s")  # %u: truncated


@pytest.mark.parametrize("speed", [9.0, 0.0, -1.0, 40.0, float("nan")])
def test_an_airspeed_outside_the_limits_is_ignored_not_clamped_and_nothing_said(speed):
    ap = vehicle()
    assert ap.set_mode(M.AUTO)[0] and ap.arm()[0] and ap.change_speed(16.0)[0]
    said = len(ap.events)
    ok, _ = ap.change_speed(speed)
    assert not ok and ap.airspeed_target == 16.0 and ap.events[said:] == []


def test_minus_two_goes_back_to_cruise_and_a_mode_change_or_disarm_clears_it():
    ap = vehicle()
    assert ap.set_mode(M.AUTO)[0] and ap.arm()[0]
    assert ap.change_speed(16.0)[0] and ap.change_speed(-2.0)[0] and ap.airspeed_target is None
    assert ap.change_speed(16.0)[0] and ap.set_mode(M.LOITER)[0] and ap.airspeed_target is None
    assert ap.change_speed(16.0)[0] and ap.disarm()[0] and ap.airspeed_target is None


def test_a_groundspeed_change_is_not_an_airspeed():
    ap = vehicle()
    assert not ap.change_speed(16.0, speed_type=1)[0] and ap.airspeed_target is None


def test_a_mission_speed_below_the_minimum_is_ignored_in_flight():
    items = mission(DEFAULT_HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_DO_CHANGE_SPEED, 0, 9, -1),
                    (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0))
    f = fly(items, seed=1, max_s=200, stop_when=lambda ls: 3 in ls.ap.reached)
    said = texts(f.ap)
    assert "Mission: 2 ChangeSpeed" in said and not any(t.startswith("Set airspeed") for t in said)
    leg = [s for s in f.lockstep.log if s.current == 3]
    assert all(s.airspeed_target == Params()["AIRSPEED_CRUISE"] for s in leg)
