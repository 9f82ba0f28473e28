"""Battery and fence failsafes, asserted on the flown track (in-process lockstep, the same MAVLink
HIL frames as the two processes). The ground-station heartbeat failsafe is end to end in
test_e2e_pymavlink.py, the simulator link's in test_sim_link_loss.py."""
import math

from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from autopilot.mission import FENCE, MISSION
from autopilot.params import Params
from harness.lockstep import Lockstep
from harness.plan import fence_box, mission, square
from sitl.simulator import DEFAULT_HOME, Simulator


def fly(items, params, fence=(), max_s=900.0, seed=2):
    sim = Simulator(seed=seed)
    from autopilot.vehicle import Autopilot
    ap = Autopilot(params)
    assert ap.plans.replace(MISSION, items) == []
    if fence:
        assert ap.plans.replace(FENCE, fence) == []
    ls = Lockstep(sim, ap)
    ls.run(1.0)
    assert ap.set_mode(M.AUTO)[0] and ap.arm()[0]
    ls.run(max_s, until=lambda l: not l.ap.armed or l.sim.crashed)
    return ls


def dist(s):
    return math.hypot(s.pos[0], s.pos[1])


def texts(ap):
    return [t for _, t in ap.events]


def test_battery_low_returns_home_then_critical_lands_there():
    p = Params()
    cap = p["BATT_CAPACITY"]
    p.set("BATT_LOW_MAH", cap - 150)   # low after 150 mAh used, critical after 300: minutes, not the pack
    p.set("BATT_CRT_MAH", cap - 300)
    ls = fly(square(DEFAULT_HOME, side=700, laps=20, land=False), p)
    log, ap = ls.log, ls.ap
    assert not ls.sim.crashed, ls.sim.truth().crash_reason
    t = texts(ap)
    # AP_BattMonitor's words ("Battery 1 is low 14.35V used 1750 mAh"); the action shows in the mode
    assert any(x.startswith("Battery 1 is low ") and x.endswith(" mAh") for x in t), t
    assert any(x.startswith("Battery 1 is critical ") for x in t), t
    rtl = [s for s in log if s.mode == M.RTL]
    assert rtl, "never in RTL"
    d0 = dist(rtl[0])
    assert d0 > 300.0  # far out on the square when the battery went low
    # flown home: the distance falls to the loiter circle and stays there until critical
    home_at = next(i for i, s in enumerate(rtl) if dist(s) < p["WP_LOITER_RAD"] + 40.0)
    assert rtl[home_at].t - rtl[0].t < 1.5 * d0 / 14.0  # the way home at no less than 14 m/s groundspeed
    assert max(dist(s) for s in rtl[home_at:]) < p["WP_LOITER_RAD"] + 40.0
    # the first RTL seconds turn towards home: never further than where it began plus a turn
    assert max(dist(s) for s in rtl) < d0 + 2 * p["NAV_TURN_RAD"] + 50.0
    # then critical: lands near home and disarms
    end = ls.sim.truth()
    assert end.on_ground and not ap.armed and math.hypot(*end.pos_ned[:2]) < 150.0
    print(f"low at {d0:.0f} m from home, home after {rtl[home_at].t - rtl[0].t:.0f} s, "
          f"landed {math.hypot(*end.pos_ned[:2]):.0f} m from home")


def fence_square(n0, e0, n1, e1):
    return fence_box(DEFAULT_HOME, n0, e0, n1, e1)


def test_fence_breach_turns_back_inside_and_returns():
    """An inclusion fence 500 m north of home and a mission that leaves it: FENCE_ACTION 1 (RTL)."""
    n0, e0, n1, e1 = -300.0, -300.0, 500.0, 300.0
    inside = lambda s: n0 < s.pos[0] < n1 and e0 < s.pos[1] < e1  # noqa: E731
    c = mav
    items = mission(DEFAULT_HOME, (c.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (c.MAV_CMD_NAV_WAYPOINT, 300, 0, 60.0),
                    (c.MAV_CMD_NAV_WAYPOINT, 1200, 0, 60.0), (c.MAV_CMD_NAV_WAYPOINT, 1200, 400, 60.0))
    p = Params()
    assert p["FENCE_ACTION"] == 1
    ls = fly(items, p, fence_square(n0, e0, n1, e1), max_s=180.0)
    log, ap = ls.log, ls.ap
    assert not ls.sim.crashed
    assert "Polygon fence breached" in texts(ap), texts(ap)  # AC_Fence's words; RTL shows in the mode
    out = [s for s in log if not inside(s)]
    assert out, "never left the fence"
    first_out = out[0].t
    excursion = max(s.pos[0] - n1 for s in out)
    assert excursion < 2 * p["NAV_TURN_RAD"] + 60.0  # turned back, a turn beyond the line
    back = [s for s in log if s.t > first_out and inside(s)]
    assert back, "never came back inside"
    after = [s for s in log if s.t > back[0].t]
    assert all(inside(s) for s in after), "left the fence again"
    assert all(s.mode == M.RTL for s in after)
    assert dist(log[-1]) < p["WP_LOITER_RAD"] + 40.0  # at home, loitering
    assert not any(x.startswith("Reached waypoint #3 ") for x in texts(ap))  # never went on outside
    print(f"breach at t={first_out:.0f} s, {excursion:.0f} m beyond the fence, back inside after "
          f"{back[0].t - first_out:.0f} s, at home at the end")


def test_fence_breach_with_land_action_lands_inside():
    n0, e0, n1, e1 = -300.0, -300.0, 500.0, 300.0
    c = mav
    items = mission(DEFAULT_HOME, (c.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (c.MAV_CMD_NAV_WAYPOINT, 300, 0, 60.0),
                    (c.MAV_CMD_NAV_WAYPOINT, 1200, 0, 60.0))
    p = Params()
    p.set("FENCE_ACTION", 2)
    ls = fly(items, p, fence_square(n0, e0, n1, e1), max_s=400.0)
    assert "Polygon fence breached" in texts(ls.ap)
    assert any(s.mode == M.AUTO for s in ls.log[-50:])  # FENCE_ACTION 2: landing (in AUTO, at home)
    end = ls.sim.truth()
    assert not ls.sim.crashed and end.on_ground and not ls.ap.armed
    assert n0 < end.pos_ned[0] < n1 and e0 < end.pos_ned[1] < e1  # landed inside, at home
    assert math.hypot(*end.pos_ned[:2]) < 150.0
