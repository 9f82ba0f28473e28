"""The corpus flown (issue #11 item 6): every mission file in missions/corpus/ that the vehicle
loads, flown in-process in lockstep from the file's home as `uav-gcs fly` flies it (a mission with
no NAV_TAKEOFF first taken off in TAKEOFF mode first: harness/takeoff_first.py), against what
ArduPlane does with it, from its source (ArduPlane/commands_logic.cpp, mode_auto.cpp,
libraries/AP_Landing/AP_Landing_Slope.cpp) and from how Tools/autotest/arduplane.py flies it.

Each flight stops at its expected end: disarmed after the landing, RTL entered when the mission is
complete (Plane::exit_mission_callback), or the battery failsafe acting on an endless loop. A
mission too long for CI is flown to a stated item (`until`): the NAV items reached on the way are
checked, the rest is not flown. The table is the claim; missions/corpus/SOURCES.md repeats it in
words. What no flight can show (a refusal) is tested without flying."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from analysis.mission_check import TERRAIN_CLEARANCE_M, flight_order, flyability, minimum_turn_radius, vehicle_watch
from autopilot import modes as M
from autopilot.mission import NAV_COMMANDS
from autopilot.navigator import MISSION_COMPLETE_TEXT, SKIPPED_NAV
from autopilot.params import Params
from autopilot.vehicle import LANDED_TEXT, failsafe_kind
from gcs_tools import missionfile
from harness.inprocess import fly
from harness.takeoff_first import needs_takeoff_first, takeoff_note
from sitl.simulator import Simulator
from uavmath.geodesy import Home

from test_corpus_files import LOADS_TODAY

CORPUS = Path(__file__).resolve().parent.parent / "missions" / "corpus"

LANDS = "lands"                # disarmed after the landing (Plane::disarm_if_autoland_complete)
COMPLETE_RTL = "complete, RTL"  # "Mission complete, changing mode to RTL"
BATTERY_RTL = "battery failsafe, RTL"  # an endless loop ended by the low-battery failsafe (BATT_FS_LOW_ACT 1)
PREFIX = "flown to item"       # too long for CI: flown until `until` is reached


@dataclass(frozen=True)
class Expect:
    end: str
    reached: tuple[int, ...]  # the NAV items flown and reached (MISSION_ITEM_REACHED), in order
    why: str                  # what ArduPlane does, and where that is written
    until: int | None = None  # PREFIX: stop when this item is reached (the last in `reached`)
    charge: float = 1.0       # the pack's charge at arming (BATTERY_RTL: a shorter wait for the failsafe)
    max_s: float = 600.0      # simulated seconds after which the flight counts as not ending


# What the vehicle loads but there is nothing to fly: a fence, rally points, home alone.
NOT_MISSIONS = {"ardupilot/ThrottleFailsafeFence_CMAC-fence.txt", "mavproxy/cmac-foamy-rally.txt",
                "mavproxy/springvalley-foamy-fence.txt", "ardupilot/MissionOpaqueID_justhome.txt"}

# Flown by `mission check` only: it refuses them with a reason, and flying them shows nothing more.
REFUSED_BY_CHECK = {
    # ArduPlane's autotest flies it with LAND_TYPE 1 (deep stall) and then a relative-altitude copy
    # (fly_deepstall_absolute is commented out). With LAND_TYPE 0, ArduPlane's default, NAV_LAND in
    # frame 0 at 0 m is a slope landing to 0 m AMSL, 584 m under home: the glide slope runs into the
    # ground and the flare (height above the land point, AP_Landing_Slope) never comes.
    "ardupilot/DeepStall_plane-deepstall-mission.txt": (4, "touchdown altitude -584 m above home is below the ground"),
    # frame 0 at 15 m AMSL, home at 15 m: its waypoints lie on the ground. ArduPlane flies down to
    # them (there is no terrain avoidance in AUTO) and so into the ground; so does this vehicle.
    "mavsdk/mission_planner_sample.txt": (1, "altitude 0 m above home, 0 m above the ground (the ground taken level with home): on or below it"),
}

EXPECTED: dict[str, Expect] = {
    # --- ArduPlane's autotest missions (Tools/autotest/arduplane.py and ArduPlane_Tests/) ---
    "ardupilot/Circuit_ap-circuit.txt": Expect(
        LANDS, (1, 2, 3, 4, 5, 6, 7),
        "the autotest's fly_mission: takeoff, circuit, NAV_LAND; it waits for 'Auto disarmed'"),
    "ardupilot/DO_CHANGE_SPEED_mission.txt": Expect(
        COMPLETE_RTL, (1, 3, 5, 7, 8),
        "the autotest takes off first, then AUTO; no landing: mission complete, changing mode to RTL "
        "(Plane::exit_mission_callback)"),
    "ardupilot/FenceAltCeilFloor_flaps.txt": Expect(
        LANDS, (1, 2, 3, 4, 5, 2, 3, 4, 5, 2, 3, 4, 5, 2, 3, 4, 5, 8, 9, 10, 11),
        "DO_JUMP(2, x3) jumps back three times, so the box is flown four times (AP_Mission), then DO_LAND_START and NAV_LAND; the "
        "59 m leg from item 5 to 8 is flown wide, as ArduPlane flies it"),
    "ardupilot/Landing-Drift_ap-circuit.txt": Expect(
        PREFIX, (1,), until=1,
        why="takeoff, then LOITER_TIME 600 s at a 1 m radius (flown at the minimum turn radius, as L1 does): "
            "the 10 min loiter and the landing after it are too long for CI"),
    "ardupilot/MAV_CMD_DO_GO_AROUND_mission.txt": Expect(
        LANDS, (1, 2, 3, 5, 6),
        "the autotest's mission without its DO_GO_AROUND command: NAV_LAND at 50 m above home, flared at "
        "that height (AP_Landing_Slope: height above the land point) and sunk on to the ground"),
    "ardupilot/MainFlight_ap1.txt": Expect(
        LANDS, (1, 2, 3, 5, 6, 7),
        "the autotest takes off first (fly_mission after takeoff()), then the circuit and NAV_LAND; "
        "DO_CHANGE_SPEED 13 m/s is below this wing's AIRSPEED_MIN (13.5, 1.2 x its stall), so ignored "
        "as ArduPlane ignores it (it was taken at AIRSPEED_MIN 12 and stalled the wing in the turn)"),
    "ardupilot/MissionOpaqueID_jumpcount.txt": Expect(
        PREFIX, (1, 2, 3, 4, 5, 2), until=2,
        why="DO_JUMP(2, x2): AP_Mission jumps back to item 2; flown until the first jump is taken (the "
            "repeats, then item 7 and RTL, are not flown in CI)"),
    "ardupilot/Mission_CMAC-soar.txt": Expect(
        PREFIX, (1, 2), until=2,
        why="DO_JUMP(2, -1) repeats for ever at 400 m (ArduPlane loops until a failsafe): flown to the top "
            "of the climb"),
    "ardupilot/TakeoffAuto4_catapult.txt": Expect(
        PREFIX, (1, 2, 3, 4, 5, 2), until=2,
        why="DO_JUMP(2, x1), DO_LAND_START, NAV_LAND: flown until the jump is taken"),
    "ardupilot/TerrainAvoidAppletPitching_TopOfTheWorldShort.waypoints": Expect(
        PREFIX, (1, 2), until=2,
        why="terrain-frame survey at 50 m over level ground (no terrain data given): flown to its first "
            "waypoint"),
    "ardupilot/TerrainMission_ap-terrain.txt": Expect(
        PREFIX, (1,), until=1,
        why="terrain-frame legs of 5 km: flown through its takeoff to 80 m"),
    # --- QGroundControl, Mission Planner, MAVSDK, PX4, MAVProxy samples ---
    "qgc/MissionPlanner.waypoints": Expect(
        COMPLETE_RTL, (1, 2, 3, 4, 5),
        "no takeoff item: took off first; five waypoints, then mission complete and RTL"),
    "qgc/simple_square.plan": Expect(
        COMPLETE_RTL, (1, 2, 3, 4, 5), "takeoff to 20 m, a square, then mission complete and RTL"),
    "px4/FW_mission_1.plan": Expect(
        LANDS, (1, 2, 4, 5), "takeoff, waypoint, DO_LAND_START, LOITER_TO_ALT, NAV_LAND"),
    "mavproxy/cmac-foamy-mission-cw.txt": Expect(
        PREFIX, (1, 2, 3, 4, 5, 2), until=2,
        why="DO_JUMP(2, -1) for ever: ArduPlane loops until a failsafe (the battery's, here BATT_FS_LOW_ACT 1: "
            "RTL); flown until the jump is taken (the failsafe, 7 loops on from half a pack, is not flown in CI)"),
    "mavproxy/plane-mission-geometry.txt": Expect(
        PREFIX, (1, 2), until=2, why="a 30 km tour up to 1150 m AMSL: flown to its first waypoint"),
    "qgc/ArduPilotSITL-ArduPlane.plan": Expect(
        PREFIX, (1, 2), until=2, why="3 km legs and loiters: flown to its first waypoint"),
    "qgc/OldFileFormat.mission": Expect(
        LANDS, (1, 2, 3, 4, 5, 6),
        "loiters and waypoints 5-20 m up, NAV_LAND at 3 m above home: flared at that height once lined up "
        "(AP_Landing_Slope's approach stage), then on down to the ground"),
    "qgc/SectionTest.plan": Expect(
        COMPLETE_RTL, (1, 2, 3, 5), "waypoints and a DO_MOUNT_CONTROL, then mission complete and RTL"),
    "qgc/TerrainTest-ArduPlane.plan": Expect(
        PREFIX, (1, 2), until=2, why="3 km legs and loiters: flown to its first waypoint"),
    # --- QuadPlane missions on a plain plane: VTOL items skipped ("Mission: N VTOLTakeoff") ---
    "quadplane/FlyEachFrame_basic-quadplane.txt": Expect(
        COMPLETE_RTL, (2, 3, 4, 5, 2, 3, 4, 5, 8, 9, 10),
        "VTOL_TAKEOFF skipped, so a take-off first; the box twice (DO_JUMP x1), VTOL_LAND skipped: mission "
        "complete and RTL"),
    "quadplane/ICEngineMission_mission.txt": Expect(
        COMPLETE_RTL, (2, 3, 4), "VTOL items skipped: take-off first, three waypoints, mission complete, RTL"),
    "quadplane/KalaupapaCanyonRun_mission.txt": Expect(
        PREFIX, (2,), until=2, why="a canyon run up to 1450 m AMSL: flown to its first loiter"),
    "quadplane/Mission_Dalby-OBC2016.txt": Expect(
        PREFIX, (2,), until=2, why="the 50 km OBC 2016 course: flown to its first waypoint"),
}


def flown_files() -> list[str]:
    return sorted(set(LOADS_TODAY) - NOT_MISSIONS - set(REFUSED_BY_CHECK))


def test_every_loaded_mission_has_an_expectation():
    assert sorted(EXPECTED) == flown_files()
    for name, e in EXPECTED.items():
        assert (e.until is not None) == (e.end == PREFIX), name
        assert e.until is None or e.reached[-1] == e.until, name


def _geometry(name: str, clearance_m: float):
    plan = missionfile.parse(CORPUS / name)
    params = Params()
    radius = minimum_turn_radius(params, plan.mission, 0.0)
    return flyability(plan.mission, Home(*plan.home), params, radius, clearance_m, radius, flight_order(plan.mission))


@pytest.mark.parametrize("name", flown_files())
def test_mission_check_refuses_nothing_arduplane_flies(name):
    """What ArduPlane flies, however tight (a 59 m leg, a 1 m loiter radius), `mission check`
    warns of but does not refuse: the flight that follows judges it (issue #11 item 5)."""
    # clearance 0: the 20 m terrain clearance is mission check's margin for its user, not ArduPlane's
    problems, _ = _geometry(name, 0.0)
    assert problems == [], problems


@pytest.mark.parametrize("name", sorted(REFUSED_BY_CHECK))
def test_mission_check_refuses_with_the_reason(name):
    item, words = REFUSED_BY_CHECK[name]
    problems, _ = _geometry(name, TERRAIN_CLEARANCE_M)
    assert any(p["item"] == item and words in p["reason"] for p in problems), problems


class _Stop:
    """stop_when for the flight: mission_check's watch (failsafes, mission complete) plus the
    expected end's own condition."""

    def __init__(self, e: Expect, commands: dict[int, int]) -> None:
        self.e, self.watch, self.commands = e, vehicle_watch(), commands
        self.rtl_after_complete = False

    def __call__(self, ls) -> bool:
        complete_before = self.watch.mission_complete
        self.watch(ls)
        ap = ls.ap
        if self.e.until is not None and len(nav_reached(ap, self.commands)) >= len(self.e.reached):
            return True
        if self.watch.failsafes and self.e.end == BATTERY_RTL:
            return True
        if self.watch.mission_complete:
            # stop once the mode has changed with the words (the same 10 Hz step)
            self.rtl_after_complete = complete_before or ap.mode == M.RTL
            return True
        return False


def nav_reached(ap, commands: dict[int, int]) -> tuple[int, ...]:
    return tuple(seq for seq in ap.reached if commands.get(seq) in NAV_COMMANDS - SKIPPED_NAV)


def fly_file(name: str, e: Expect):
    plan = missionfile.parse(CORPUS / name)
    sim = Simulator(home=Home(*plan.home), seed=0, battery_charge=e.charge)
    stop = _Stop(e, {it.seq: it.command for it in plan.mission})
    flight = fly(plan.mission, Params(), sim=sim, max_s=e.max_s, stop_when=stop, fence=plan.fence,
                 rally=plan.rally, record=False)
    return plan, flight, stop


# Where this vehicle does not yet do what ArduPlane does: the flight is expected to fail, strictly
# (a fix makes it pass, and then it must leave this table).
DIFFERS = {
}


def _cases():
    return [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=DIFFERS[n])) if n in DIFFERS else n
            for n in sorted(EXPECTED)]


@pytest.mark.slow
@pytest.mark.parametrize("name", _cases())
def test_corpus_mission_flies_as_arduplane_flies_it(name):
    e = EXPECTED[name]
    plan, flight, stop = fly_file(name, e)
    ap, sim = flight.ap, flight.sim
    said = [t for _, t in ap.events]
    assert not sim.crashed, (sim.crash_reason, said[-8:])
    assert nav_reached(ap, stop.commands) == e.reached, said[-8:]
    took_off = needs_takeoff_first(plan.mission)
    assert flight.notes == ((takeoff_note(ap.params["TKOFF_ALT"]),) if took_off else ())
    if e.end == LANDS:
        assert not ap.armed and any(t.startswith(LANDED_TEXT) for t in said), said[-8:]
    elif e.end == COMPLETE_RTL:
        assert MISSION_COMPLETE_TEXT in said and ap.mode == M.RTL and ap.armed, said[-8:]
    elif e.end == BATTERY_RTL:
        kinds = [f["kind"] for f in stop.watch.failsafes]
        assert kinds[:1] == ["battery low"] and ap.mode == M.RTL and ap.armed, (kinds, said[-8:])
    else:
        assert ap.armed and not stop.watch.failsafes, said[-8:]
    assert flight.sim_s < e.max_s  # it ended as expected, not at the time limit
