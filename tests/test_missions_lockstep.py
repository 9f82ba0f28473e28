"""Whole missions flown in lockstep through the MAVLink HIL frames, asserted on the track."""
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from autopilot.params import Params
from harness.inprocess import fly
from harness.plan import mission, square
from sitl.simulator import DEFAULT_HOME

C = mav


def survey(home):
    """Takeoff, three survey legs, a repeat of the legs, two loiter turns, approach and landing."""
    return mission(home,
                   (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0),
                   (C.MAV_CMD_NAV_WAYPOINT, 250, -100, 50.0),
                   (C.MAV_CMD_NAV_WAYPOINT, 250, 100, 50.0),
                   (C.MAV_CMD_NAV_WAYPOINT, 150, 100, 50.0),
                   (C.MAV_CMD_NAV_WAYPOINT, 150, -100, 50.0),
                   (C.MAV_CMD_DO_JUMP, 2, 1),
                   (C.MAV_CMD_NAV_LOITER_TURNS, 0, 200, 50.0, 2, 0, 60),
                   (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 30.0),
                   (C.MAV_CMD_NAV_LAND, 0, 0, 0.0))


def reached(ap):
    """The items completed, in order (MISSION_ITEM_REACHED; the landing's at touchdown)."""
    return list(ap.reached)


@pytest.fixture(scope="module")
def calm_flight():
    return fly(survey(DEFAULT_HOME), seed=1, max_s=900)


def test_survey_mission_flies_to_touchdown_and_disarms(calm_flight):
    f = calm_flight
    t = f.sim.truth()
    assert not t.crashed, t.crash_reason
    assert t.on_ground and not f.ap.armed
    # every NAV item, the repeated legs twice, in order
    assert reached(f.ap) == [1, 2, 3, 4, 5, 2, 3, 4, 5, 7, 8, 9]
    # touchdown near the land point (the belly slide continues along the approach)
    assert math.hypot(*t.pos_ned[:2]) < 60.0
    # ArduPlane's landing words; a mission ending in a landing never completes (no RTL)
    texts = [x for _, x in f.ap.events]
    ends = [texts.index("Mission: 9 Land"), next(i for i, x in enumerate(texts) if x.startswith("Landing approach start at")),
            next(i for i, x in enumerate(texts) if x.startswith("Flare ")), texts.index("Auto disarmed"),
            texts.index("Throttle disarmed")]
    assert ends == sorted(ends), texts[-8:]
    assert texts[-1].startswith("Distance from LAND point=")
    assert not any(x.startswith("Mission complete") for x in texts) and f.ap.mode == M.AUTO


def test_survey_tracks_its_legs_and_altitude(calm_flight):
    log = calm_flight.lockstep.log
    on_leg = [s for s in log if s.current in (3, 5) and s.mode == M.AUTO]
    # leg 2->3 and 4->5 run east-west at n = 250 and n = 150
    for s in on_leg[len(on_leg) // 4:]:
        assert abs(-s.pos[2] - 50.0) < 5.0
    xt = [abs(s.xtrack) for s in on_leg]
    assert sorted(xt)[len(xt) // 2] < 3.0  # median cross-track error on the legs


def test_loiter_turns_circle_the_point_at_the_radius(calm_flight):
    log = calm_flight.lockstep.log
    loiter = [s for s in log if s.current == 7]
    tail = loiter[len(loiter) // 2:]
    radii = [math.hypot(s.pos[0] - 0, s.pos[1] - 200) for s in tail]
    assert abs(sum(radii) / len(radii) - 60.0) < 5.0
    assert loiter[-1].t - loiter[0].t > 2 * 2 * math.pi * 60 / 18.0 * 0.9  # at least two turns' time


def test_the_loiter_is_left_pointing_at_the_next_waypoint(calm_flight):
    """ArduPlane's verify_loiter_heading: the two turns done, the orbit goes on until the course
    points at waypoint 8 (300, 0); the leg to it is then flown from the loiter's centre."""
    log = calm_flight.lockstep.log
    last = max(i for i, s in enumerate(log) if s.current == 7)
    a, b = log[last - 10], log[last]
    course = math.atan2(b.pos[1] - a.pos[1], b.pos[0] - a.pos[0])
    bearing = math.atan2(0.0 - b.pos[1], 300.0 - b.pos[0])
    assert abs(math.remainder(bearing - course, 2 * math.pi)) < math.radians(15.0)
    on_leg = [abs(s.xtrack) for s in log[last + 1:] if s.current == 8]
    assert max(on_leg[:10]) > 40.0 and max(on_leg[len(on_leg) // 2:]) < 5.0  # the offset from the centre's line, closed


def test_mission_in_wind_and_turbulence_completes():
    f = fly(square(DEFAULT_HOME), seed=3, wind=(6.0, 240.0, 7.7), max_s=900)
    t = f.sim.truth()
    assert not t.crashed, t.crash_reason
    assert t.on_ground and not f.ap.armed
    assert reached(f.ap) == [1, 2, 3, 4, 5, 6, 7]


def test_paper_path_manager_also_flies_the_mission():
    p = Params()
    p.set("NAV_PATH_MGR", 0)
    f = fly(square(DEFAULT_HOME), p, seed=2, max_s=900)
    assert not f.sim.crashed and reached(f.ap) == [1, 2, 3, 4, 5, 6, 7]


def test_low_battery_brings_it_home_and_lands():
    # start with 30 % left: the low threshold (20 %) trips mid-mission, critical (10 %) lands it
    p = Params()
    p.set("BATT_ARM_VOLT", 14.8)  # a part-used pack: 15.0 V would be refused at the default 15.2 V
    f = fly(square(DEFAULT_HOME, laps=20, land=False), p, seed=4, battery_charge=0.3, max_s=1800)
    texts = [t for _, t in f.ap.events]
    assert any(t.startswith("Battery 1 is low ") for t in texts), texts
    assert any(t.startswith("Battery 1 is critical ") for t in texts), texts
    low_at = next(i for i, s in enumerate(f.lockstep.log) if s.mode == M.RTL)  # low: RTL home
    assert f.lockstep.log[low_at].armed
    t = f.sim.truth()
    assert not t.crashed and t.on_ground and not f.ap.armed
    assert math.hypot(*t.pos_ned[:2]) < 150.0  # landed at home


def test_arming_refuses_a_part_used_pack():
    with pytest.raises(RuntimeError, match="Arm: Battery 1 below minimum arming voltage"):
        fly(square(DEFAULT_HOME), seed=4, battery_charge=0.3, max_s=10)


def test_same_seed_same_flight():
    a = fly(square(DEFAULT_HOME, land=False), seed=5, wind=(4.0, 90.0, 7.7), max_s=60)
    b = fly(square(DEFAULT_HOME, land=False), seed=5, wind=(4.0, 90.0, 7.7), max_s=60)
    assert [s.pos for s in a.lockstep.log] == [s.pos for s in b.lockstep.log]


PASS_RMS_MAX_M = 8.0  # issue #12's target for passes between one turn radius and a diameter apart


def test_narrow_lawnmower_turns_beyond_the_pass_ends_and_flies_the_passes_on_their_lines():
    """Passes 60 m apart (issue #12: spacing between one turn radius and a diameter): each pass is
    flown to its end, the 60 m connector as one Dubins turn beyond it onto the next pass, aligned."""
    from autopilot.guidance.manager import DubinsManager, FilletManager
    from autopilot.navigator import SWITCH_LEAD_S, WaypointTask
    pass_ = WaypointTask(Params(), (100.0, 0.0, -50.0), (500.0, 0.0, -50.0), (500.0, 60.0, -50.0), None)
    assert isinstance(pass_.manager, FilletManager) and pass_.exit_course == pytest.approx(0.0)
    connector = WaypointTask(Params(), (500.0, 0.0, -50.0), (500.0, 60.0, -50.0), (100.0, 60.0, -50.0), None,
                             in_course=pass_.exit_course)
    # one Dubins turn onto the next pass's line a turn radius before it, then straight to it
    assert isinstance(connector.turn_on, DubinsManager) and isinstance(connector.manager, FilletManager)
    assert connector.exit_course is None   # arrives aligned: the pass needs no turn of its own
    steps = [(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0)]
    for k in range(4):
        a, b = (100, 500) if k % 2 == 0 else (500, 100)
        steps += [(C.MAV_CMD_NAV_WAYPOINT, a, -90 + 60 * k, 50.0), (C.MAV_CMD_NAV_WAYPOINT, b, -90 + 60 * k, 50.0)]
    steps += [(C.MAV_CMD_NAV_WAYPOINT, -250, 0, 30.0), (C.MAV_CMD_NAV_LAND, 0, 0, 0.0)]
    f = fly(mission(DEFAULT_HOME, *steps), seed=2, max_s=900)
    assert not f.sim.crashed and not f.ap.armed and f.sim.truth().on_ground
    assert reached(f.ap) == list(range(1, 12))
    for k in range(1, 4):  # the passes after a turn: items 5, 7, 9 (their ends)
        east = -90 + 60 * k
        middle = [s for s in f.lockstep.log if s.current == 3 + 2 * k and 140.0 < s.pos[0] < 460.0]
        rms = math.sqrt(sum((s.pos[1] - east) ** 2 for s in middle) / len(middle))
        assert rms < PASS_RMS_MAX_M, (k, rms)
        turn = [s for s in f.lockstep.log if s.current == 2 + 2 * k]  # the connector before it
        # the turn is flown outside the survey, not across it (begun SWITCH_LEAD_S before the end)
        beyond = 500.0 if k % 2 else 100.0
        inside = max((beyond - s.pos[0]) * (1 if k % 2 else -1) for s in turn)
        assert inside < SWITCH_LEAD_S * 20.0, (k, inside)


def test_fbwa_stick_banks_and_manual_moves_the_surfaces():
    """MANUAL_CONTROL-style stick input: FBWA holds the commanded bank, MANUAL drives the elevons."""
    from harness.inprocess import airborne
    ls = airborne(M.FBWA, altitude_agl=100.0)
    sim, ap = ls.sim, ls.ap
    ap.set_stick(0.0, 0.5, 0.0, 0.55)  # half right roll stick, level pitch, 55 % throttle
    ls.run(6.0)
    roll = math.degrees(sim.truth().euler[0])
    assert abs(roll - 0.5 * 45.0) < 4.0  # half of ROLL_LIMIT_DEG
    assert ap.set_mode(M.MANUAL)[0]
    ap.set_stick(0.0, 0.0, -1.0, 0.5)  # full nose-down pitch stick
    ls.run(0.5)
    assert sim.truth().elevator > 0.3  # trailing edges down


def test_navigation_at_10_hz_and_a_mode_change_acts_at_the_next_step():
    """ArduPlane's schedule: the mission and path following at 10 Hz, the stabilising loops at
    every 50 Hz exchange; a command re-plans at once rather than up to 0.1 s later."""
    f = fly(square(DEFAULT_HOME, laps=5, land=False), seed=1, max_s=60)
    ls, ap = f.lockstep, f.ap
    calls = {"nav": 0, "attitude": 0}

    def counting(obj, name, key):
        original = getattr(obj, name)

        def counted(*a, **k):
            calls[key] += 1
            return original(*a, **k)
        setattr(obj, name, counted)
    counting(ap.runner, "update", "nav")
    counting(ap.control, "attitude", "attitude")   # the attitude loops: roll, roll rate, pitch, pitch rate
    ls.run(5.0)
    assert calls == {"nav": 50, "attitude": 250}
    assert ap.mode == M.AUTO
    ok, _ = ap.set_mode(M.RTL)
    assert ok
    counting(ap.task, "update", "rtl")  # the RTL task, made by the mode change
    calls["rtl"] = 0
    ls.step()
    assert calls["rtl"] == 1


def test_a_first_waypoint_behind_the_end_of_the_takeoff_is_climbed_to_not_dived_at():
    """Reported by a user: the first waypoint 100 m past home, a takeoff to 30 m. The takeoff ends
    beyond the waypoint, and on that leg the altitude target, interpolated from the takeoff's end to
    the waypoint's altitude, was extrapolated behind the leg's start as the aircraft turned back:
    NAV_CONTROLLER_OUTPUT's altitude error ran from -317 m to -957 m, the throttle went to 0 and it
    flew into the ground. ArduPlane constrains the proportion flown along a leg to 0..1
    (set_target_altitude_proportion) and the target between the leg's two altitudes."""
    for wp_alt in (60.0, 100.0):
        items = mission(DEFAULT_HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 30.0), (C.MAV_CMD_NAV_WAYPOINT, 100, 0, wp_alt),
                        (C.MAV_CMD_NAV_WAYPOINT, 400, 300, wp_alt), (C.MAV_CMD_NAV_WAYPOINT, 0, 0, wp_alt))
        f = fly(items, seed=1, max_s=200, stop_when=lambda ls: 4 in ls.ap.reached)
        assert not f.sim.crashed, (wp_alt, f.sim.crash_reason)
        first_leg = [s for s in f.lockstep.log if s.current == 2 and s.mode == M.AUTO]
        # the takeoff did end beyond the waypoint (the user's was 100 m out; the climb pitching for
        # airspeed, as ArduPlane's, is steeper than the fixed 15 deg it was then)
        assert first_leg[0].pos[0] > 70.0
        assert min(s.alt_target for s in first_leg) >= 25.0  # never below the takeoff's end
        assert max(s.alt_target for s in first_leg) <= wp_alt + 1e-6
        airborne = [s for s in f.lockstep.log if s.t > first_leg[0].t]
        assert min(-s.pos[2] for s in airborne) > 20.0
        assert f.ap.reached == [1, 2, 3, 4]
