"""MAV_CMD_DO_GO_AROUND as ArduPlane's trigger_land_abort: accepted only while AUTO flies a
NAV_LAND ("Landing aborted, climbing to 40m"), a full-throttle climb on the approach's course to
param1 or the last takeoff's altitude, then the landing sequence restarted as
AP_Landing::restart_landing_sequence does it, and the landing flown again to touchdown."""
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from harness.inprocess import fly
from harness.plan import mission
from sitl.simulator import DEFAULT_HOME

C = mavlink


def _said(ap):
    return [t for _, t in ap.events]


def _fly_with_go_around(*steps, climb_to=0.0):
    items = mission(DEFAULT_HOME, *steps)
    land_seq = next(i for i, it in enumerate(items) if it.command == C.MAV_CMD_NAV_LAND)
    state = {"refused_early": None, "accepted": None, "low": None}

    def watch(ls):
        ap = ls.ap
        if state["refused_early"] is None and ap.mission_current == 2 and ls.sim.truth().pos_ned[2] < -30:
            state["refused_early"] = ap.go_around(climb_to)  # on a waypoint leg: refused
        if state["accepted"] is None and ap.mission_current == land_seq and -ls.sim.truth().pos_ned[2] < 15.0:
            state["low"] = -ls.sim.truth().pos_ned[2]
            state["accepted"] = ap.go_around(climb_to)
        return not ap.armed
    f = fly(items, seed=2, max_s=900, stop_when=watch)
    return f, state


def test_a_go_around_on_the_approach_climbs_restarts_at_the_waypoint_before_and_lands():
    f, state = _fly_with_go_around((C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_NAV_WAYPOINT, 500, 0, 40.0),
                                   (C.MAV_CMD_NAV_LAND, 0, 0, 0.0))
    said = _said(f.ap)
    assert state["refused_early"] == (False, "not landing")
    assert state["accepted"] == (True, "go around"), said[-6:]
    assert "Landing aborted, climbing to 40m" in said
    assert "Restarted landing sequence at waypoint 2" in said
    i = said.index("Restarted landing sequence at waypoint 2")
    assert said.index("Landing aborted, climbing to 40m") < i
    assert not f.sim.crashed and not f.ap.armed, said[-6:]
    heights = [-s.pos[2] for s in f.lockstep.log if s.current == 3]
    assert max(heights) > 37.0  # it did climb back from below 15 m before landing again
    assert any(t.startswith("Flare") for t in said[i:])  # the second approach was flown to the flare


def test_a_go_around_goes_to_its_altitude_and_a_do_land_start_restarts_there():
    f, state = _fly_with_go_around((C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_DO_LAND_START, 0, 0, 0.0),
                                   (C.MAV_CMD_NAV_WAYPOINT, 500, 0, 40.0), (C.MAV_CMD_NAV_LAND, 0, 0, 0.0),
                                   climb_to=55.0)
    said = _said(f.ap)
    assert "Landing aborted, climbing to 55m" in said
    assert "Restarted landing via DO_LAND_START: 2" in said
    assert not f.sim.crashed and not f.ap.armed, said[-6:]


def test_go_around_is_refused_outside_auto():
    items = mission(DEFAULT_HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_NAV_LAND, 300, 0, 0.0))
    f = fly(items, seed=2, max_s=60, stop_when=lambda ls: -ls.sim.truth().pos_ned[2] > 20.0)
    assert f.ap.set_mode(M.FBWA)[0]
    assert f.ap.go_around(0.0) == (False, "not in AUTO")


def test_arduplanes_own_go_around_autotest_mission():
    """ArduPilot's autotest MAV_CMD_DO_GO_AROUND (its mission.txt, in missions/corpus): AUTO from
    the ground, at item 6 (the NAV_LAND) the command with param1 = 150; then it waits for item 5,
    an altitude within 135..165 m and the disarm. The mission's DO_LAND_START (item 4) is where
    the landing restarts, as AP_Landing::restart_landing_sequence picks it."""
    from pathlib import Path

    from autopilot.params import Params
    from gcs_tools import missionfile
    from sitl.simulator import Simulator
    from uavmath.geodesy import Home

    plan = missionfile.parse(Path(__file__).parent.parent / "missions/corpus/ardupilot/MAV_CMD_DO_GO_AROUND_mission.txt")
    sim = Simulator(home=Home(*plan.home), seed=0)
    seen = {"sent": None, "back_at_5": False, "top": 0.0}

    def watch(ls):
        ap, h = ls.ap, -ls.sim.truth().pos_ned[2]
        if seen["sent"] is None and ap.mission_current == 6:
            seen["sent"] = ap.go_around(150.0)
        elif seen["sent"] and ap.mission_current == 5:
            seen["back_at_5"] = True
        if seen["sent"]:
            seen["top"] = max(seen["top"], h)
        return not ap.armed
    f = fly(plan.mission, Params(), sim=sim, max_s=1500, stop_when=watch)
    said = _said(f.ap)
    assert seen["sent"] == (True, "go around")
    i = said.index("Landing aborted, climbing to 150m")
    assert said[i - 2:i] == ["Mission: 6 Land", "Unable to start find a landing abort sequence"]
    assert "Restarted landing via DO_LAND_START: 4" in said[i:]
    assert seen["back_at_5"] and 135.0 <= seen["top"] <= 165.0, seen
    assert not f.sim.crashed and not f.ap.armed, said[-6:]


def test_do_land_start_command_takes_the_nearest_landing_sequence_in_auto():
    """MAV_CMD_DO_LAND_START as ArduPlane's: from LOITER, AUTO at the nearest DO_LAND_START
    ("Landing sequence start"); with none in the mission, "Unable to start landing sequence"."""
    items = mission(DEFAULT_HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_NAV_WAYPOINT, 600, 0, 40.0),
                    (C.MAV_CMD_DO_LAND_START, 600, 600, 0.0), (C.MAV_CMD_NAV_WAYPOINT, 600, 600, 40.0),
                    (C.MAV_CMD_NAV_LAND, 0, 600, 0.0),
                    (C.MAV_CMD_DO_LAND_START, 0, -600, 0.0), (C.MAV_CMD_NAV_WAYPOINT, 0, -600, 40.0),
                    (C.MAV_CMD_NAV_LAND, 0, 0, 0.0))
    f = fly(items, seed=2, max_s=120, stop_when=lambda ls: -ls.sim.truth().pos_ned[2] > 30.0)
    ap = f.ap
    assert ap.set_mode(M.LOITER)[0]
    assert ap.start_landing_sequence() == (True, "landing sequence")
    assert ap.mode == M.AUTO and ap.mission_current == 6  # near home: the one 600 m west, not 850 m
    assert "Landing sequence start" in _said(ap)
    bare = mission(DEFAULT_HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_NAV_WAYPOINT, 600, 0, 40.0))
    f = fly(bare, seed=2, max_s=120, stop_when=lambda ls: -ls.sim.truth().pos_ned[2] > 30.0)
    assert f.ap.start_landing_sequence() == (False, "no DO_LAND_START")
    assert "Unable to start landing sequence" in _said(f.ap)


def test_a_planned_abort_is_flown_from_the_nearest_do_go_around_item():
    """AP_Mission::jump_to_abort_landing_sequence: a DO_GO_AROUND item marks where an aborted
    landing goes on: the command jumps there ("Landing abort sequence start"), the item itself is
    skipped as ArduPlane skips it, and the mission after it is flown (here a climb away and a
    second landing)."""
    f, state = _fly_with_go_around((C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_NAV_WAYPOINT, 500, 0, 40.0),
                                   (C.MAV_CMD_NAV_LAND, 0, 0, 0.0),
                                   (C.MAV_CMD_DO_GO_AROUND, -300, 0, 60.0), (C.MAV_CMD_NAV_WAYPOINT, -300, 0, 60.0),
                                   (C.MAV_CMD_NAV_WAYPOINT, -300, 400, 60.0), (C.MAV_CMD_NAV_LAND, 0, 400, 0.0))
    said = _said(f.ap)
    assert state["accepted"] == (True, "abort sequence"), said[-6:]
    i = said.index("Landing abort sequence start")
    assert "Skipping invalid cmd #191" in said[i:] and "Mission: 5 WP" in said[i:]
    assert 7 in f.ap.reached and not f.sim.crashed and not f.ap.armed, said[-6:]
