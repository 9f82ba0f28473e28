"""AUTO on the ground with no NAV_TAKEOFF first does what ArduPlane does: armed, throttle held at
zero, nothing said (this wing is hand-launched, so nothing launches it); TAKEOFF mode climbs to
TKOFF_ALT and loiters ahead, as ArduPlane's mode_takeoff; `uav-gcs fly` takes such a mission off
first in TAKEOFF mode, as ArduPilot's autotest does, and says so."""
import math
import re

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.mission import MISSION
from autopilot.navigator import TKOFF_DIST_M
from gcs_tools import missionfile
from gcs_tools.fly import fly, needs_takeoff_first
from harness.inprocess import lockstep
from harness.plan import mission
from sitl.simulator import DEFAULT_HOME

C = mavlink
NO_TAKEOFF = ((C.MAV_CMD_NAV_WAYPOINT, 300, 0, 60.0), (C.MAV_CMD_NAV_WAYPOINT, 300, 300, 60.0),
              (C.MAV_CMD_NAV_WAYPOINT, -200, 300, 30.0), (C.MAV_CMD_NAV_WAYPOINT, -200, 0, 30.0),
              (C.MAV_CMD_NAV_LAND, 0, 0, 0.0))


def test_auto_with_a_waypoint_first_sits_armed_at_zero_throttle():
    ls = lockstep(seed=1)
    ap = ls.ap
    assert ap.plans.replace(MISSION, mission(DEFAULT_HOME, *NO_TAKEOFF)) == []
    ls.run(1.0)
    assert ap.set_mode(M.AUTO)[0] and ap.arm()[0]
    throttles = []
    for _ in range(20 * 50):
        ls.step()
        throttles.append(ls.sim.truth().throttle)
    t = ls.sim.truth()
    assert ap.armed and ap.mode == M.AUTO and t.on_ground and math.hypot(*t.pos_ned[:2]) < 1.0
    assert max(throttles) == 0.0 and not ls.sim.crashed
    said = [x for _, x in ap.events if not x.startswith("EKF3 ")]   # (the EKF's alignment, before the arm)
    assert said == ["Throttle armed", "Mission: 1 WP"]  # and nothing else


def test_takeoff_mode_climbs_to_tkoff_alt_and_loiters_ahead():
    ls = lockstep(seed=1)
    ap = ls.ap
    ls.run(1.0)
    assert ap.set_mode(M.TAKEOFF)[0] and ap.arm()[0]
    ls.run(90.0)
    alt = ap.params["TKOFF_ALT"]
    said = [x for _, x in ap.events]
    assert any(re.fullmatch(rf"Takeoff to {alt:.0f}m for {TKOFF_DIST_M:.1f}m heading \d+\.\d deg", x)
               for x in said), said
    last = ls.log[-25 * 50:]  # the last 25 s: loitering at TKOFF_ALT, not climbing on
    assert all(abs(-s.pos[2] - alt) < 6.0 for s in last)
    radius = ap.params["WP_LOITER_RAD"]
    assert max(math.hypot(*s.pos[:2]) for s in last) < TKOFF_DIST_M + radius + 60.0


def test_a_takeoff_first_is_found_past_do_items_and_an_empty_mission_needs_none():
    assert not needs_takeoff_first(mission(DEFAULT_HOME, (C.MAV_CMD_DO_CHANGE_SPEED, 0, 16),
                                           (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40)))
    assert needs_takeoff_first(mission(DEFAULT_HOME, *NO_TAKEOFF))
    assert not needs_takeoff_first(mission(DEFAULT_HOME))  # home alone: nothing to take off for


def test_fly_takes_off_first_in_takeoff_mode_then_flies_the_mission(tmp_path):
    path = tmp_path / "no_takeoff.waypoints"
    path.write_text(missionfile.format_waypoints(list(mission(DEFAULT_HOME, *NO_TAKEOFF))))
    lines = []
    report = fly(path, seed=3, max_sim_s=600, progress=lines.append)
    note = f"no NAV_TAKEOFF first: took off in TAKEOFF mode to TKOFF_ALT 50 m, then AUTO"
    assert report.notes == [note] and note in lines
    assert report.completed and report.landed, (report.end_reason, report.statustext[-5:])
    assert report.waypoints_reached == report.waypoints_total == 5
    # fly's estimation report: the EKF against SIMSTATE's truth, its WIND against the calm air given
    est = report.estimation
    assert 0.0 < est["attitude_err_rms_deg"] < 3.0 and 0.0 < est["position_err_max_m"] < 15.0
    assert 0.0 < est["wind_err_rms_mps"] < 1.5
