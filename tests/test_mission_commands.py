"""ArduPlane's mission command set: what an upload takes and refuses (AP_Mission's
mavlink_int_to_mission_cmd and sanity_check_params), and what the vehicle does with each item as
the mission meets it (ArduPlane's start_command/verify_command, AP_Mission's own DO commands)."""
import dataclasses
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.mission import (MISSION, MISSION_COMMANDS, MissionItem, PlanStore, mission_type_name,
                               validate_item, validate_plan)
from autopilot.navigator import MissionRunner, NavState
from autopilot.params import Params
from autopilot.vehicle import TERRAIN_TEXT
from harness.inprocess import fly
from harness.plan import fence_box
from sitl.simulator import DEFAULT_HOME
from uavmath.geodesy import ned_to_geodetic

C = mavlink
NOPOS, REL, GLOBAL = C.MAV_FRAME_MISSION, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL
TERRAIN, TERRAIN_INT = C.MAV_FRAME_GLOBAL_TERRAIN_ALT, C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT
TAKEOFF = (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0)


def home_item():
    h = DEFAULT_HOME
    return MissionItem(0, C.MAV_CMD_NAV_WAYPOINT, GLOBAL, lat_deg=h.lat_deg, lon_deg=h.lon_deg, alt_m=h.alt_m)


def located(seq, command, n=300.0, e=0.0, alt=60.0, frame=REL, **params):
    lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, n, e, 0.0)
    return MissionItem(seq, command, frame, lat_deg=lat, lon_deg=lon, alt_m=alt, **params)


def mission(home, *steps):
    """As harness.plan.mission, for every command of the plane set: (command, north, east, alt, p1..p4)
    for those with a location, (command, p1..p4) for the others."""
    items = [home_item()]
    for seq, (cmd, *rest) in enumerate(steps, start=1):
        if MISSION_COMMANDS[cmd].position == "required":
            n, e, alt, *p = rest
            items.append(located(seq, cmd, n, e, alt, **{f"param{i}": v for i, v in enumerate(p, start=1)}))
        else:
            items.append(MissionItem(seq, cmd, NOPOS, *rest))
    return tuple(items)


# --- what an upload takes ------------------------------------------------------------------

THE_PLANE_SET = {  # MAV_CMD: its AP_Mission name (ArduPlane's mission command set, notes section 3.1)
    C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT: "ContinueAndChangeAlt", C.MAV_CMD_NAV_ALTITUDE_WAIT: "AltitudeWait",
    C.MAV_CMD_NAV_DELAY: "Delay", C.MAV_CMD_NAV_GUIDED_ENABLE: "GuidedEnable", C.MAV_CMD_CONDITION_YAW: "CondYaw",
    C.MAV_CMD_DO_SET_RELAY: "SetRelay", C.MAV_CMD_DO_REPEAT_RELAY: "RepeatRelay", C.MAV_CMD_DO_SET_SERVO: "SetServo",
    C.MAV_CMD_DO_REPEAT_SERVO: "RepeatServo", C.MAV_CMD_DO_GO_AROUND: "Go Around", C.MAV_CMD_DO_SET_ROI: "SetROI",
    C.MAV_CMD_DO_DIGICAM_CONFIGURE: "DigiCamCfg", C.MAV_CMD_DO_DIGICAM_CONTROL: "DigiCamCtrl",
    C.MAV_CMD_DO_MOUNT_CONTROL: "MountControl", C.MAV_CMD_DO_SET_CAM_TRIGG_DIST: "SetCamTrigDst",
    C.MAV_CMD_DO_FENCE_ENABLE: "FenceEnable", C.MAV_CMD_DO_PARACHUTE: "Parachute",
    C.MAV_CMD_DO_INVERTED_FLIGHT: "InvertedFlight", C.MAV_CMD_DO_AUTOTUNE_ENABLE: "AutoTuneEnable",
    C.MAV_CMD_DO_GUIDED_LIMITS: "GuidedLimits", C.MAV_CMD_DO_ENGINE_CONTROL: "EngineControl",
    C.MAV_CMD_DO_SET_RESUME_REPEAT_DIST: "SetRepeatDist", C.MAV_CMD_DO_SET_REVERSE: "SetReverse",
    C.MAV_CMD_JUMP_TAG: "Tag", C.MAV_CMD_DO_JUMP_TAG: "JumpToTag", C.MAV_CMD_NAV_VTOL_TAKEOFF: "VTOLTakeoff",
    C.MAV_CMD_NAV_VTOL_LAND: "VTOLLand", C.MAV_CMD_DO_VTOL_TRANSITION: "VTOLTransition",
    C.MAV_CMD_IMAGE_START_CAPTURE: "ImageStartCapture", C.MAV_CMD_IMAGE_STOP_CAPTURE: "ImageStopCapture",
    C.MAV_CMD_VIDEO_START_CAPTURE: "VideoStartCapture", C.MAV_CMD_VIDEO_STOP_CAPTURE: "VideoStopCapture",
}


@pytest.mark.parametrize("command", sorted(THE_PLANE_SET))
def test_every_plane_mission_command_is_taken_with_its_ap_mission_name(command):
    spec = MISSION_COMMANDS[command]
    item = (located(1, command) if spec.position == "required"
            else MissionItem(1, command, NOPOS, param1=1.0))
    assert validate_plan([home_item(), item], MISSION, 10) == []
    assert mission_type_name(command) == THE_PLANE_SET[command]


@pytest.mark.parametrize("command, words", [
    (C.MAV_CMD_NAV_SPLINE_WAYPOINT, "ArduPlane does not fly spline waypoints"),
    (C.MAV_CMD_SET_CAMERA_MODE, "MAV_CMD_SET_CAMERA_MODE is not supported"),
    (C.MAV_CMD_CONDITION_CHANGE_ALT, "not supported"),
])
def test_what_arduplane_refuses_is_unsupported(command, words):
    result, reason = validate_item(located(1, command), MISSION)
    assert result == C.MAV_MISSION_UNSUPPORTED and words in reason


@pytest.mark.parametrize("command, param, allowed", [
    (C.MAV_CMD_NAV_WAYPOINT, 4, True), (C.MAV_CMD_NAV_LAND, 4, True), (C.MAV_CMD_NAV_TAKEOFF, 4, True),
    (C.MAV_CMD_NAV_VTOL_TAKEOFF, 4, True), (C.MAV_CMD_NAV_VTOL_LAND, 3, True), (C.MAV_CMD_NAV_VTOL_LAND, 4, True),
    (C.MAV_CMD_NAV_WAYPOINT, 1, False), (C.MAV_CMD_NAV_LOITER_TURNS, 4, False),
    (C.MAV_CMD_DO_SET_SERVO, 3, False), (C.MAV_CMD_IMAGE_START_CAPTURE, 4, False),
])
def test_nan_only_where_ap_mission_allows_it(command, param, allowed):
    base = {"param1": 1.0} if command == C.MAV_CMD_NAV_LOITER_TURNS else {}
    item = located(1, command, **base)
    item = dataclasses.replace(item, **{f"param{param}": math.nan})
    bad = validate_item(item, MISSION)
    assert (bad is None) == allowed, bad
    if not allowed:
        assert bad[0] == getattr(C, f"MAV_MISSION_INVALID_PARAM{param}")
    infinite = validate_item(dataclasses.replace(item, **{f"param{param}": math.inf}), MISSION)
    assert infinite[0] == getattr(C, f"MAV_MISSION_INVALID_PARAM{param}")  # infinity never


def test_do_change_speed_is_taken_whatever_its_speed():
    """ArduPlane checks no range at upload; what it ignores in flight is the vehicle's rule."""
    for speed_type, speed in ((0, 55.0), (0, 0.0), (0, -1.0), (1, 3.0), (2, 18.0)):
        item = MissionItem(1, C.MAV_CMD_DO_CHANGE_SPEED, NOPOS, param1=speed_type, param2=speed, param3=-1)
        assert validate_item(item, MISSION) is None


def test_terrain_and_mission_frames_read_as_ap_mission_reads_them():
    h = DEFAULT_HOME
    terrain = located(1, C.MAV_CMD_NAV_WAYPOINT, alt=80.0, frame=TERRAIN_INT)
    assert terrain.frame == TERRAIN  # the *_INT form is stored as the plain one
    assert terrain.height_above(h) == 80.0  # above the terrain = above home: level ground at home
    absolute = located(1, C.MAV_CMD_NAV_WAYPOINT, alt=h.alt_m + 80.0, frame=NOPOS)
    assert absolute.height_above(h) == pytest.approx(80.0)  # MAV_FRAME_MISSION: absolute, as AP_Mission
    assert absolute.position_ned(h)[2] == pytest.approx(-80.0)
    assert validate_plan([home_item(), terrain, dataclasses.replace(absolute, seq=2)], MISSION, 10) == []


def test_an_altitude_below_the_ground_is_taken_as_arduplane_takes_it():
    """A frame-0 30 m AMSL waypoint with home at 584 m: ArduPlane stores it and would fly down to
    it (mission check refuses it: see test_mission_check)."""
    item = located(1, C.MAV_CMD_NAV_WAYPOINT, alt=30.0, frame=GLOBAL)
    assert validate_item(item, MISSION) is None
    assert item.height_above(DEFAULT_HOME) == pytest.approx(30.0 - DEFAULT_HOME.alt_m)


def test_a_refused_upload_of_a_new_command_leaves_the_stored_mission():
    store = PlanStore()
    good = [home_item(), located(1, C.MAV_CMD_NAV_WAYPOINT)]
    assert store.replace(MISSION, good) == []
    bad = good + [MissionItem(2, C.MAV_CMD_DO_SET_SERVO, NOPOS, param1=5, param2=1500, param3=math.nan)]
    assert store.replace(MISSION, bad)[0].result == C.MAV_MISSION_INVALID_PARAM3
    assert store.get(MISSION) == tuple(good) and store.version(MISSION) == 1


# --- what the vehicle does with them, item by item ----------------------------------------

def still(t=0.0, alt=50.0) -> NavState:
    return NavState(t, (0.0, 0.0, -alt), (18.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 18.0)


def walk(*steps):
    """The runner's first update on `steps` (after home): (what it said, items reached, runner)."""
    items = mission(DEFAULT_HOME, *steps)
    runner = MissionRunner(Params(), items, DEFAULT_HOME)
    _, ev = runner.update(still())
    return [t for _, t in ev.messages], ev.reached, runner, ev


def test_do_items_arduplane_cannot_start_are_skipped_with_its_words():
    said, reached, _, _ = walk((C.MAV_CMD_CONDITION_YAW, 90), (C.MAV_CMD_DO_SET_REVERSE, 1),
                               (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0))
    assert said == ["Mission: 1 CondYaw", "Skipping invalid cmd #115", "Mission: 2 SetReverse",
                    "Skipping invalid cmd #194", "Mission: 3 WP"]
    assert reached == [1, 2]  # their verify completes them (MISSION_ITEM_REACHED)


def test_ap_missions_own_do_items_are_passed_over_silently():
    said, reached, runner, _ = walk((C.MAV_CMD_DO_SET_SERVO, 5, 1500), (C.MAV_CMD_DO_DIGICAM_CONTROL, 0, 0, 0, 0),
                                    (C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 25, 0, 1), (C.MAV_CMD_IMAGE_START_CAPTURE, 0, 2),
                                    (C.MAV_CMD_DO_SET_RESUME_REPEAT_DIST, 40),
                                    (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0))
    assert said == ["Mission: 1 SetServo", "Mission: 2 DigiCamCtrl", "Mission: 3 SetCamTrigDst",
                    "Mission: 4 ImageStartCapture", "Mission: 5 SetRepeatDist", "Resume repeat dist set to 40 m",
                    "Mission: 6 WP"]
    assert reached == []  # AP_Mission verifies these itself: no MISSION_ITEM_REACHED
    assert runner.resume_repeat_dist == 40


def test_nav_items_a_plane_cannot_fly_are_skipped_at_once_and_nav_delay_completes():
    said, reached, runner, _ = walk((C.MAV_CMD_NAV_VTOL_TAKEOFF, 0, 0, 30.0), (C.MAV_CMD_NAV_GUIDED_ENABLE, 1),
                                    (C.MAV_CMD_NAV_DELAY, 5), (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0))
    assert said == ["Mission: 1 VTOLTakeoff", "Mission: 2 GuidedEnable", "Mission: 3 Delay", "Delaying 5 sec",
                    "Mission: 4 WP"]
    assert reached == [3] and runner.current == 4  # armed, ArduPlane's NAV_DELAY completes at once


def test_jump_tag_and_jump_to_tag():
    items = mission(DEFAULT_HOME, (C.MAV_CMD_JUMP_TAG, 7), (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0),
                    (C.MAV_CMD_DO_JUMP_TAG, 7, 1), (C.MAV_CMD_NAV_WAYPOINT, 300, 300, 50.0))
    runner = MissionRunner(Params(), items, DEFAULT_HOME)
    _, ev = runner.update(still())
    assert [t for _, t in ev.messages] == ["Mission: 1 Tag", "Mission: 2 WP"] and runner.last_tag == 7
    runner.task = None  # the waypoint done
    runner.current = 3
    _, ev = runner.update(still(1.0))
    assert [t for _, t in ev.messages] == ["Mission: 3 Jump 1/1", "Mission: 1 Tag", "Mission: 2 WP"]
    runner.task, runner.current = None, 3
    _, ev = runner.update(still(2.0))
    assert [t for _, t in ev.messages] == ["Mission: 4 WP"]  # the jump done: on past it


def test_a_jump_to_a_missing_tag_ends_the_mission():
    said, _, runner, ev = walk((C.MAV_CMD_DO_JUMP_TAG, 9, 1), (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0))
    assert said == [] and runner.finished and ev.finished


def test_do_fence_enable_and_inverted_flight():
    said, reached, _, ev = walk((C.MAV_CMD_DO_FENCE_ENABLE, 0), (C.MAV_CMD_DO_INVERTED_FLIGHT, 0),
                                (C.MAV_CMD_DO_INVERTED_FLIGHT, 1), (C.MAV_CMD_DO_AUTOTUNE_ENABLE, 1),
                                (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0))
    assert ("fence", 0) in ev.actions
    # upright is what this flying wing flies; inverted and autotune it has not: passed over silently
    assert said == ["Mission: 1 FenceEnable", "Mission: 2 InvertedFlight", "Set inverted 0",
                    "Mission: 3 InvertedFlight", "Mission: 4 AutoTuneEnable", "Mission: 5 WP"]
    assert reached == [1, 2, 3, 4]


# --- flown --------------------------------------------------------------------------------

def test_continue_and_change_alt_climbs_on_the_course_flown():
    """After a leg north, NAV_CONTINUE_AND_CHANGE_ALT to 90 m flies on north, climbing, and is done
    within 5 m of it (p1 0)."""
    items = mission(DEFAULT_HOME, TAKEOFF, (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0),
                    (C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT, 0, 0, 90.0), (C.MAV_CMD_NAV_WAYPOINT, 0, 0, 90.0))
    f = fly(items, seed=1, max_s=200, stop_when=lambda ls: 3 in ls.ap.reached)
    log = [s for s in f.lockstep.log if s.current == 3 and s.mode == M.AUTO]
    assert 3 in f.ap.reached and not f.sim.crashed
    assert all(abs(s.pos[1]) < 40.0 for s in log)          # held the leg's course (east within 40 m)
    assert log[-1].pos[0] > log[0].pos[0] + 50.0           # ... flying on north
    assert abs(-log[-1].pos[2] - 90.0) <= 6.0              # done within 5 m of the altitude
    assert "Mission: 3 ContinueAndChangeAlt" in [t for _, t in f.ap.events]


def test_terrain_frame_mission_flies_heights_above_home_and_says_so_once():
    lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, 300.0, 0.0, 0.0)
    items = list(mission(DEFAULT_HOME, TAKEOFF, (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0)))
    items[2] = dataclasses.replace(items[2], frame=TERRAIN_INT, alt_m=70.0)
    f = fly(tuple(items), seed=1, max_s=200, stop_when=lambda ls: 2 in ls.ap.reached)
    said = [t for _, t in f.ap.events]
    assert said.count(TERRAIN_TEXT) == 1 and said.index(TERRAIN_TEXT) < said.index("Throttle armed")
    end = f.lockstep.log[-1]
    assert abs(-end.pos[2] - 70.0) < 8.0 and not f.sim.crashed


def test_do_fence_enable_0_lets_the_mission_leave_the_fence():
    fence = fence_box(DEFAULT_HOME, -300, -300, 500, 300)
    items = mission(DEFAULT_HOME, TAKEOFF, (C.MAV_CMD_DO_FENCE_ENABLE, 0), (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 60.0),
                    (C.MAV_CMD_NAV_WAYPOINT, 900, 0, 60.0))
    f = fly(items, seed=2, max_s=200, fence=fence, stop_when=lambda ls: 4 in ls.ap.reached)
    said = [t for _, t in f.ap.events]
    assert "Max Alt and Polygon fences disabled" in said
    assert 4 in f.ap.reached and not any("breached" in t for t in said)


@pytest.mark.parametrize("command, p3, flown", [
    (C.MAV_CMD_NAV_LOITER_UNLIM, 80.0, 80.0),       # AP_Mission keeps LOITER_UNLIM's radius
    (C.MAV_CMD_NAV_LOITER_UNLIM, 1.0, 60.0),        # 1 m or less: WP_LOITER_RAD (Plane::update_loiter)
    (C.MAV_CMD_NAV_LOITER_TIME, 80.0, 60.0),        # LOITER_TIME keeps none: WP_LOITER_RAD always
    (C.MAV_CMD_NAV_LOITER_TIME, -80.0, -60.0),      # ... but its sign: counter-clockwise
])
def test_loiter_radius_and_direction_as_arduplane_keeps_them(command, p3, flown):
    from autopilot.navigator import loiter_radius
    it = located(2, command, param1=30.0, param3=p3)
    r, d = loiter_radius(it, Params())
    assert r * d == flown


def test_a_loiter_here_at_altitude_0_holds_the_altitude_it_has():
    """Plane::set_next_WP: latitude, longitude and altitude 0 is "here, as high as now" (ArduPlane's
    own ArmFeatures test mission is one LOITER_UNLIM so); it does not dive to 0 m above home."""
    items = mission(DEFAULT_HOME, TAKEOFF, (C.MAV_CMD_NAV_WAYPOINT, 400, 0, 60.0),
                    (C.MAV_CMD_NAV_LOITER_UNLIM, 0.0, 0.0, 0.0, 0, 0, 0, 0))
    items = items[:3] + (dataclasses.replace(items[3], lat_deg=0.0, lon_deg=0.0),)
    f = fly(items, seed=1, max_s=150)
    after = [s for s in f.lockstep.log if s.current == 3 and s.mode == M.AUTO]
    assert after and not f.sim.crashed
    assert min(-s.pos[2] for s in after) > 50.0                    # still up where it was
    assert max(math.hypot(s.pos[0] - 400.0, s.pos[1]) for s in after[-100:]) < 150.0   # circling there


def test_do_gripper_says_ap_missions_words():
    """AP_Mission::start_command_do_gripper: "Gripper Grabbed" / "Gripper Released" (ArduPilot's
    TestGripperMission waits for both), then on to the next item."""
    items = mission(DEFAULT_HOME, TAKEOFF, (C.MAV_CMD_DO_GRIPPER, 1, C.GRIPPER_ACTION_GRAB),
                    (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0), (C.MAV_CMD_DO_GRIPPER, 1, C.GRIPPER_ACTION_RELEASE),
                    (C.MAV_CMD_NAV_WAYPOINT, 300, 300, 50.0))
    f = fly(items, seed=1, max_s=200, stop_when=lambda ls: 5 in ls.ap.reached)
    said = [t for _, t in f.ap.events]
    assert said.index("Gripper Grabbed") < said.index("Gripper Released")
    assert 5 in f.ap.reached and not f.sim.crashed


@pytest.mark.parametrize("value, flown", [(14.0, 14.0), (-1.0, 15.75), (12.0, 12.0), (40.0, 14.0)])
def test_the_approach_airspeed_is_tecs_land_arspd_as_ardupilot_reads_it(value, flown):
    """TECS_LAND_ARSPD (this project called it LAND_AIRSPEED): below 0, halfway between
    AIRSPEED_MIN (13.5) and AIRSPEED_CRUISE (18); below AIRSPEED_MIN as set (AP_TECS lowers its minimum
    to a landing demand); 40 is refused."""
    from autopilot.navigator import land_airspeed
    from autopilot.params import ParamError
    p = Params()
    if value <= 25.0:
        p.set("TECS_LAND_ARSPD", value)
    else:
        with pytest.raises(ParamError):
            p.set("TECS_LAND_ARSPD", value)
    assert land_airspeed(p) == flown


def _orbit(center_n, center_e, radius, k, speed=18.0, alt=50.0):
    """The k-th half-second sample of flight clockwise round a circle."""
    a = speed / radius * 0.5 * k
    pos = (center_n + radius * math.cos(a), center_e + radius * math.sin(a), -alt)
    return NavState(0.5 * k, pos, (-speed * math.sin(a), speed * math.cos(a), 0.0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                    speed)


def _loiter_until_left(items, center_e):
    """Fly the mission's first item, a 60 m loiter at (0, center_e), until it completes."""
    runner = MissionRunner(Params(), items, DEFAULT_HOME)
    for k in range(200):
        st = _orbit(0.0, center_e, 60.0, k)
        _, ev = runner.update(st)
        if 1 in ev.reached:
            return runner, st, ev
    raise AssertionError("the loiter never ended")


def _off(bearing, course):
    return abs(math.remainder(bearing - course, 2 * math.pi))


@pytest.mark.parametrize("xtrack", [0, 1])
def test_a_loiter_is_left_toward_the_next_waypoint_and_its_leg_starts_where_param4_says(xtrack):
    """AP_Mission's loiter_xtrack (param4 > 0): the next leg is flown from where the loiter was
    left; 0 flies it from the loiter's centre. Either way the loiter is left pointing at it."""
    runner, st, ev = _loiter_until_left(mission(DEFAULT_HOME, (C.MAV_CMD_NAV_LOITER_TIME, 0, 0, 50.0, 0, 0, 60, xtrack),
                                                (C.MAV_CMD_NAV_WAYPOINT, 1000, -1000, 50.0)), 0.0)
    assert "Loiter time complete" in [t for _, t in ev.messages]
    assert _off(math.atan2(-1000.0 - st.pos[1], 1000.0 - st.pos[0]), st.course) < math.radians(10.0)
    runner.update(st)  # the waypoint's leg starts
    origin = runner.task.update(st).path.origin
    start = st.pos if xtrack else (0.0, 0.0)
    assert math.hypot(origin[0] - start[0], origin[1] - start[1]) < 1.0


def test_a_loiter_before_an_rtl_is_left_pointing_home():
    _, st, _ = _loiter_until_left(mission(DEFAULT_HOME, (C.MAV_CMD_NAV_LOITER_TIME, 0, 600, 50.0, 0, 0, 60),
                                          (C.MAV_CMD_NAV_RETURN_TO_LAUNCH,)), 600.0)
    assert _off(math.atan2(-st.pos[1], -st.pos[0]), st.course) < math.radians(10.0)
