"""Flight modes as classes: the registry, what each mode's class decides, and the module-level API
the services and tools use. Pure core: nothing is flown."""
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.control.from_params import gains_from, limits_from, retune
from autopilot.control.stability import StabilityController
from autopilot.mission import MISSION, NAV_COMMANDS
from autopilot.modes.base import Mode, NavigatedMode, StickMode
from autopilot.navigator import GotoTask, LoiterTask, NavState, TakeoffTask
from autopilot.params import Params
from autopilot.vehicle import Autopilot, Battery
from harness.plan import mission, square
from sitl.simulator import DEFAULT_HOME

# ArduPlane's custom_mode numbers, from MAVLink's ardupilotmega PLANE_MODE (FBWA is FLY_BY_WIRE_A)
ARDUPLANE = {name: getattr(mavlink, "PLANE_MODE_" + ("FLY_BY_WIRE_A" if name == "FBWA" else name))
             for name in ("MANUAL", "CIRCLE", "STABILIZE", "FBWA", "AUTO", "RTL", "LOITER", "TAKEOFF", "GUIDED")}


def flying(mission=True) -> Autopilot:
    """A vehicle 80 m up, 100 m north of home, flying north at 18 m/s."""
    ap = Autopilot()
    if mission:
        assert ap.plans.replace(MISSION, square(DEFAULT_HOME)) == []
    ap.set_state_geodetic(0.0, DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_m, (0.0, 0.0, 0.0),
                          (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)  # the first fix sets home
    ap.set_state(NavState(0.0, (100.0, 0.0, -80.0), (18.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 18.0))
    ap.set_battery(0.0, Battery(voltage=16.8, remaining=1.0))
    return ap


def test_every_mode_is_registered_with_its_arduplane_number_and_name():
    assert M.NAMES == {n: name for name, n in ARDUPLANE.items()}
    assert M.BY_NAME == ARDUPLANE
    for name, n in ARDUPLANE.items():
        assert getattr(M, name) == n
        mode = M.MODES[n]
        assert (mode.number, mode.name) == (n, name)
        assert isinstance(mode, Mode)
    assert list(M.NAMES) == sorted(M.NAMES)  # listed in number order, as errors name them


def test_the_class_decides_whether_a_mode_needs_a_position():
    assert M.NEEDS_POSITION == {n for n, m in M.MODES.items() if m.needs_position}
    assert M.NEEDS_POSITION == {M.CIRCLE, M.AUTO, M.RTL, M.LOITER, M.TAKEOFF, M.GUIDED}
    assert all(isinstance(M.MODES[n], NavigatedMode) for n in M.NEEDS_POSITION)
    assert all(isinstance(M.MODES[n], StickMode) for n in (M.STABILIZE, M.FBWA))
    ap = Autopilot()  # no state, no home
    for n, mode in M.MODES.items():
        said = len(ap.events)
        ok, why = ap.set_mode(n)
        assert ok == (not mode.needs_position), (mode.name, why)
        if not ok:
            assert why == f"{mode.name} needs a position estimate"
            # ArduPlane's words for a refused change; the reason is the caller's to pass on
            assert ap.events[said:] == [(mavlink.MAV_SEVERITY_WARNING, "Flight mode change failed")]
        else:
            assert ap.events[said:] == []


@pytest.mark.parametrize("number", sorted(M.MODES))
def test_entering_each_mode_from_the_registry(number):
    ap = flying()
    assert ap.arm()[0]
    ok, why = ap.set_mode(number)
    assert ok and why == M.mode_name(number)
    assert ap.mode == number and ap.flight_mode is M.MODES[number]
    # ArduPlane says nothing on a successful mode change: the HEARTBEAT shows it
    assert not any(text.startswith("Mode") for _, text in ap.events), ap.events
    expected_task = {M.RTL: GotoTask, M.LOITER: LoiterTask, M.CIRCLE: LoiterTask, M.TAKEOFF: TakeoffTask}
    if number in expected_task:
        assert isinstance(ap.task, expected_task[number])
    else:
        assert ap.task is None  # AUTO flies ap.runner; GUIDED waits for a point
    if number == M.AUTO:
        assert ap.runner is not None and ap.runner.items is ap.plans.get(MISSION)
    for k in range(10):
        act = ap.step(0.02 * (k + 1))
        assert all(math.isfinite(x) for x in act[:3])


def test_auto_without_a_mission_is_taken_and_turns_to_rtl_as_arduplane():
    # ArduPlane's ModeAuto: entered whatever the mission; its first update finds no running
    # mission and returns home, saying so.
    ap = flying(mission=False)
    assert ap.set_mode(M.AUTO)[0] and ap.mode == M.AUTO
    ap.step(0.02)
    assert ap.mode == M.RTL
    assert [t for _, t in ap.events].count("Aircraft in auto without a running mission") == 1


def test_rtl_flies_to_the_rtl_altitude_above_home():
    ap = flying()
    assert ap.set_mode(M.RTL)[0]
    assert ap.task.point == (0.0, 0.0, -ap.params["RTL_ALTITUDE"])


def test_guided_goto_switches_to_guided_flying_to_the_point():
    ap = flying()
    assert ap.guided_goto(DEFAULT_HOME.lat_deg + 0.01, DEFAULT_HOME.lon_deg, 100.0) == (True, "guided")
    assert ap.mode == M.GUIDED and isinstance(ap.task, GotoTask)
    assert ap.task.point[2] == pytest.approx(-100.0, abs=1e-6)
    assert ap.guided_goto(DEFAULT_HOME.lat_deg + 1.0, DEFAULT_HOME.lon_deg, 100.0) == (
        False, "guided point more than 50 km from home")
    assert ap.guided_goto(math.nan, 0.0, 0.0)[0] is False


def test_manual_passes_the_sticks_to_the_elevons_and_fbwa_asks_for_the_limits():
    ap = flying()
    assert ap.set_mode(M.MANUAL)[0] and ap.arm()[0]
    ap.set_stick(0.0, 0.0, -1.0, 0.5)  # full nose-down stick: both trailing edges fully down
    act = ap.step(0.02)
    assert (act.servo1, act.servo2, act.throttle) == (1.0, 1.0, 0.5)
    assert ap.set_mode(M.FBWA)[0]
    ap.set_stick(0.0, 1.0, 1.0, 0.5)  # full right roll and nose-up stick
    ap.step(0.04)
    assert ap.telemetry.nav_roll == pytest.approx(ap.params.si("ROLL_LIMIT_DEG"))
    assert ap.telemetry.nav_pitch == pytest.approx(ap.params.si("PTCH_LIM_MAX_DEG"))


def test_a_new_mode_is_one_class_in_the_registry(monkeypatch):
    class HoldSurfaces(Mode):
        number, name = 99, "HOLD"

        def fly(self, ap, st, out, guidance, dt):
            return 0.0, 0.1, 0.3, False  # elevator, aileron, throttle, launch
    monkeypatch.setitem(M.MODES, 99, HoldSurfaces())
    ap = flying()
    assert ap.set_mode(99) == (True, "HOLD") and ap.arm()[0]
    act = ap.step(0.02)
    travel = ap.params.si("SERVO_TRAVEL")
    assert (act.servo1, act.servo2, act.throttle) == pytest.approx((0.1 / travel, -0.1 / travel, 0.3))


def test_parse_mode_takes_names_in_any_case_and_numbers():
    assert M.parse_mode(" fbwa ") == M.FBWA
    assert M.parse_mode("Auto") == M.AUTO
    assert M.parse_mode("11") == M.RTL
    assert M.mode_name(3) == "MODE(3)"
    with pytest.raises(ValueError, match="modes: MANUAL, CIRCLE, STABILIZE, FBWA, AUTO"):
        M.parse_mode("CRUISE")
    with pytest.raises(ValueError):
        M.parse_mode("3")


def test_nav_commands_are_defined_once():
    from autopilot import navigator
    assert navigator.NAV_COMMANDS is NAV_COMMANDS
    assert mavlink.MAV_CMD_NAV_LAND in NAV_COMMANDS and mavlink.MAV_CMD_DO_JUMP not in NAV_COMMANDS


def test_retune_gives_a_running_controller_the_limits_a_new_one_would_have():
    p = Params()
    running = StabilityController(gains_from(p), limits_from(p))
    p.set("ROLL_LIMIT_DEG", 30)
    p.set("THR_MAX", 80)
    retune(running, p)
    fresh = StabilityController(gains_from(p), limits_from(p))
    assert running.limits == fresh.limits and running.gains == fresh.gains
    for name, pid in running.loops().items():
        other = fresh.loops()[name]
        assert (pid.out_min, pid.out_max) == (other.out_min, other.out_max), name


@pytest.mark.parametrize("autoland", [0, 1, 2])
def test_rtl_autoland_lands_by_the_missions_landing_sequence_as_arduplane(autoland):
    """ModeRTL::navigate: the mission's NAV_RETURN_TO_LAUNCH hands over to RTL; RTL_AUTOLAND 0
    loiters at home, 1 goes to the DO_LAND_START sequence once at the RTL point within 10 m of its
    altitude, 2 at once ("Landing sequence start"), and the landing after it disarms the vehicle."""
    from harness.inprocess import fly
    c = mavlink
    items = mission(DEFAULT_HOME, (c.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (c.MAV_CMD_NAV_WAYPOINT, 700, 0, 80.0),
                    (c.MAV_CMD_NAV_RETURN_TO_LAUNCH,), (c.MAV_CMD_DO_LAND_START,),
                    (c.MAV_CMD_NAV_WAYPOINT, -400, 0, 40.0), (c.MAV_CMD_NAV_LAND, 0, 0, 0.0))
    p = Params()
    p.set("RTL_AUTOLAND", autoland)
    f = fly(items, params=p, seed=1, max_s=400)
    said = [t for _, t in f.ap.events]
    if autoland == 0:
        assert "Landing sequence start" not in said and f.ap.armed and f.ap.mode == M.RTL
        return
    assert "Landing sequence start" in said and not f.ap.armed and not f.sim.crashed
    assert "Auto disarmed" in " ".join(said)
    landing = next(s for s in f.lockstep.log if s.mode == M.AUTO and s.current >= 4)   # the sequence begun
    away = math.hypot(landing.pos[0], landing.pos[1])
    if autoland == 1:
        assert away < 200.0          # it came home first
    else:
        assert away > 500.0          # it turned to the landing straight away, 700 m out
