"""The corpus flown (issue #11 item 6): every mission file in missions/corpus/ that the vehicle
loads, flown in-process in lockstep from the file's home as `uav-gcs fly` flies it (a home of 0,0:
the SITL location nearest the mission, gcs_tools.fly.flight_home; a mission with no NAV_TAKEOFF
first taken off in TAKEOFF mode first: harness/takeoff_first.py), against what
ArduPlane does with it, from its source (ArduPlane/commands_logic.cpp, mode_auto.cpp,
libraries/AP_Landing/AP_Landing_Slope.cpp) and from how Tools/autotest/arduplane.py flies it.

Each flight stops at its expected end: disarmed after the landing, RTL entered when the mission is
complete (Plane::exit_mission_callback) or at its NAV_RETURN_TO_LAUNCH item, the battery failsafe
acting on an endless loop, or an endless loiter flown for a while and still held where it began. A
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
from gcs_tools.fly import flight_home
from harness.inprocess import fly
from harness.takeoff_first import needs_takeoff_first, takeoff_note
from sitl.simulator import Simulator

from test_corpus_files import LOADS_TODAY

CORPUS = Path(__file__).resolve().parent.parent / "missions" / "corpus"

LANDS = "lands"                # disarmed after the landing (Plane::disarm_if_autoland_complete)
COMPLETE_RTL = "complete, RTL"  # "Mission complete, changing mode to RTL"
BATTERY_RTL = "battery failsafe, RTL"  # an endless loop ended by the low-battery failsafe (BATT_FS_LOW_ACT 1)
PREFIX = "flown to item"       # too long for CI: flown until `until` is reached
RTL_ITEM = "RTL item, RTL"     # its NAV_RETURN_TO_LAUNCH (`at`) hands over to RTL mode: what follows is not flown
LOITERS = "loiters for ever"   # an endless LOITER_UNLIM (`at`), no failsafe to end it: flown `loiter_s` in it


@dataclass(frozen=True)
class Expect:
    end: str
    reached: tuple[int, ...]  # the NAV items flown and reached (MISSION_ITEM_REACHED), in order
    why: str                  # what ArduPlane does, and where that is written
    until: int | None = None  # PREFIX: stop when this item is reached (the last in `reached`)
    charge: float = 1.0       # the pack's charge at arming (BATTERY_RTL: a shorter wait for the failsafe)
    max_s: float = 600.0      # simulated seconds after which the flight counts as not ending
    at: int | None = None     # RTL_ITEM: the NAV_RETURN_TO_LAUNCH item; LOITERS: the LOITER_UNLIM item
    loiter_s: float = 60.0    # LOITERS: simulated seconds flown in the loiter, which must hold where it began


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

# Loaded (tests/test_corpus_files.py) but not flown, and why.
LOAD_ONLY = {
    # LargeMissions only uploads it (and checks the count). Flown, its item 1, DO_JUMP(22, -1), steps over
    # the NAV_TAKEOFF, so in AUTO on the ground ArduPlane never takes off (Plane::suppress_throttle), and a
    # pass of it is 577 km: nothing a CI flight could show.
    "ardupilot/LargeMissions_Kingaroy-vlarge.txt",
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
        "59 m leg from item 5 to 8 is one Dubins turn onto the next leg here (ArduPlane flies it wide); about 620 s with 70 m turns",
        max_s=900.0),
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
    # the autotest's other plane missions (ArduPlane_Tests/<test>/): what ArduPlane does with each file
    "ardupilot/AdvancedNavigationEAHRS_ap1.txt": Expect(
        LANDS, (1, 2, 3, 4, 5),
        "takeoff to 20 m, three waypoints, NAV_LAND: fly_mission waits for 'Auto disarmed' (the external-AHRS "
        "test's own part, an AdvancedNavigation AHRS, is not this vehicle's)"),
    "ardupilot/AltitudeSlopeMaxHeight_rapid-descent-then-climb.txt": Expect(
        LANDS, tuple(range(1, 12)),
        "climbs to 200 m by LOITER_TO_ALT, dives to 100 m and climbs back, LOITER_TO_ALT down, NAV_LAND: the "
        "autotest waits for the disarm (its ALT_SLOPE_MAXHGT toggling is not a parameter here)"),
    "ardupilot/FenceAltCeilFloor_CMAC-mission.txt": Expect(
        LANDS, (1, 2, 3, 4, 5, 7, 8),
        "takeoff to 100 m, four waypoints 60-140 m, DO_LAND_START, LOITER_TO_ALT down to 100 m, NAV_LAND: landed "
        "and disarmed (the fence-floor part of the test, FENCE_ALT_MIN, is not a parameter here)"),
    "ardupilot/FenceBreachedChangeMode_flaps.txt": Expect(
        LANDS, (1, 2, 3, 4, 5, 2, 3, 4, 5, 2, 3, 4, 5, 2, 3, 4, 5, 8, 9, 10, 11),
        "DO_JUMP(2, x3): the box four times (AP_Mission), then DO_LAND_START, approach and NAV_LAND, disarmed"),
    "ardupilot/FlyEachFrame_basic.txt": Expect(
        LANDS, (1, 2, 3, 4, 5, 2, 3, 4, 5, 8, 9, 10, 11),
        "fly_mission: the box twice (DO_JUMP x1), DO_LAND_START, NAV_LAND; it waits for 'Auto disarmed'"),
    "ardupilot/RelocateMission_plane-CMAC-elbow.txt": Expect(
        LANDS, (1, 2, 3, 4, 6, 7, 8),
        "takeoff (0,0 position) to 20 m, the elbow at 50 m, DO_LAND_START (0,0), down to 15 m and NAV_LAND: "
        "landed (the test's relocation of the mission is not flown here)"),
    "ardupilot/TECS_LAND_ARSPD_mission.txt": Expect(
        LANDS, (1, 2, 3, 4, 5, 7, 8, 9, 10),
        "the box once, DO_LAND_START, approach and NAV_LAND, disarmed (TECS_LAND_ARSPD, the test's subject, "
        "is not a parameter here: the approach is flown at the ordinary landing speed)"),
    "ardupilot/TestGripperMission_plane-gripper-mission.txt": Expect(
        LANDS, (1, 2, 5, 7, 8),
        "two DO_GRIPPER items (grab, release) between waypoints at 10 m, then DO_LAND_START and NAV_LAND at 0,0,0: "
        "'here', where the item begins (Plane::set_next_WP, which also makes its 0 m the current 5 m, so ArduPlane "
        "flares at once and sinks on; here it is aimed at the ground, navigator.KEEP_ZERO_ALT): disarmed. "
        "AP_Mission says 'Gripper Grabbed' and 'Gripper Released' (what the test waits for); no gripper moves"),
    "ardupilot/DeepStall_plane-deepstall-relative-mission.txt": Expect(
        LANDS, (1, 2, 4),
        "the autotest flies it with LAND_TYPE 1, a deep stall, which this vehicle does not have. With LAND_TYPE 0 "
        "(ArduPlane's default) NAV_LAND at 60 m above home is a slope landing (AP_Landing_Slope): down from 100 m, "
        "flared at the land point's 60 m and sunk on to the ground (here disarmed ~1.7 km past the land point)"),
    "ardupilot/TakeoffBadLevelOff_flaps_tkoff_50.txt": Expect(
        PREFIX, (1, 2), until=2,
        why="TAKEOFF to 50 m, then FenceBreachedChangeMode_flaps.txt's box four times and landing (that file, the "
            "same but a 30 m takeoff, is flown to the disarm): flown to the first waypoint after the takeoff"),
    "ardupilot/FullRateClimbout_mission.txt": Expect(
        COMPLETE_RTL, (2, 3),
        "a QuadPlane file at Dalby: VTOL_TAKEOFF skipped on a plain plane, so taken off first; two waypoints, "
        "VTOL_LAND skipped: mission complete, changing mode to RTL"),
    "ardupilot/MAV_CMD_NAV_DELAY_mission.txt": Expect(
        COMPLETE_RTL, (3, 4, 5, 6, 7, 9, 10, 11),
        "a QuadPlane file at Dalby: VTOL items skipped, so taken off first; each NAV_DELAY (60 s) ends at once "
        "(Plane::verify_nav_delay: no delay while armed), the DO_VTOL_TRANSITIONs do nothing on a plain plane; "
        "VTOL_LAND skipped: mission complete, RTL"),
    "ardupilot/Parachute_plane-parachute-mission.txt": Expect(
        COMPLETE_RTL, (1, 2),
        "takeoff to 10 m, a waypoint at 11 m, DO_PARACHUTE (release): no parachute is fitted here (ArduPlane "
        "with CHUTE_ENABLED 0 releases nothing), so mission complete and RTL, not the test's 'BANG' and disarm"),
    "ardupilot/Rewind_On_Resume_mission.txt": Expect(
        COMPLETE_RTL, (1, 4, 5),
        "takeoff to 150 m, DO_CHANGE_SPEED 18 m/s, DO_SET_RESUME_REPEAT_DIST 1 m, two waypoints: mission complete "
        "and RTL (the test's interruption and resume are not flown here)"),
    "ardupilot/AutoLandMode_autoland_mission.txt": Expect(
        COMPLETE_RTL, (1, 2),
        "takeoff to 100 m, LOITER_TIME 20 s 6 km away (terrain frame, level ground here) flown at WP_LOITER_RAD "
        "(verify_loiter_time: its 1 m radius is not kept), then mission complete and RTL (the test switches to "
        "AUTOLAND mode at item 2, a mode this vehicle does not have)"),
    "ardupilot/BootInAUTO_mission.txt": Expect(
        COMPLETE_RTL, (1, 2),
        "its home row is 0,0,0: ArduPilot ignores row 0 and takes home from GPS, the SITL at CMAC; `uav-gcs fly` "
        "starts it at the SITL location nearest the mission (CMAC_PILOTSBOX). TAKEOFF to 50 m, one waypoint "
        "0.4 km away, mission complete and RTL"),
    "ardupilot/ShipLanding_takeoff100.txt": Expect(
        COMPLETE_RTL, (),
        "a QuadPlane file: its only item, VTOL_TAKEOFF to 100 m, is skipped on a plain plane (and it is no reason "
        "to take off first), so the mission is complete at once and RTL is entered on the ground"),
    "ardupilot/MissionItemTypes_rtl.txt": Expect(
        RTL_ITEM, (1, 2, 3), at=4,
        why="NAV_RETURN_TO_LAUNCH (item 4) hands over to RTL mode (Plane::start_command: set_mode(mode_rtl)); the "
            "DO_LAND_START landing after it is never reached and 'Mission complete' is not said"),
    "ardupilot/ArmFeatures_test_arming.txt": Expect(
        LOITERS, (), at=1, loiter_s=60.0,
        why="one LOITER_UNLIM at lat/lon/alt 0: 'here, at the current altitude' (Plane::set_next_WP, "
            "Location::sanitize), so after the take-off first it circles where it began at ~50 m, for ever "
            "(no battery failsafe within CI's time: 60 s of it are flown)"),
    "ardupilot/MissionOpaqueID_text.txt": Expect(
        PREFIX, (1, 2, 3), until=3,
        why="372 waypoints, no takeoff item: taken off first; flown through its first three (all of them, "
            "then mission complete and RTL, is 470 s)"),
    "ardupilot/PlaneFollowApplet_ap1.txt": Expect(
        PREFIX, (1, 2), until=2,
        why="takeoff to 100 m, a 9 km circuit, DO_CHANGE_SPEED 13 m/s (below AIRSPEED_MIN, ignored), NAV_LAND: "
            "flown to its first waypoint (the landing is 560 s)"),
    "ardupilot/GUIDEDToAUTO_mission.txt": Expect(
        PREFIX, (2,), until=2,
        why="a QuadPlane file at Dalby: VTOL items skipped, so taken off first; 47 km of terrain-frame waypoints "
            "and two VTOL landings and takeoffs (skipped): flown to its first waypoint"),
    "ardupilot/EKFlaneswitch_CMAC-circuit.txt": Expect(
        PREFIX, (1, 2), until=2,
        why="DO_JUMP(2, -1): the circuit for ever (ArduPlane loops until a failsafe): flown to its first waypoint"),
    "ardupilot/GlidePolar_CMAC-glidepolar.txt": Expect(
        PREFIX, (1, 2, 3), until=3,
        why="DO_JUMP(2, -1) for ever at 400 m, DO_CHANGE_SPEED 12 and 8 m/s (below AIRSPEED_MIN: ignored) and "
            "15 m/s: flown to item 3"),
    "ardupilot/MAV_CMD_NAV_LOITER_TO_ALT_mission.txt": Expect(
        PREFIX, (2, 3), until=3,
        why="VTOL_TAKEOFF skipped, taken off first; a waypoint, LOITER_TO_ALT 120 m, then LOITER_UNLIM for ever: "
            "flown until the climb is done"),
    "ardupilot/MissionItemTypes_loiter-unlimited.txt": Expect(
        PREFIX, (1, 2), until=2,
        why="takeoff, a waypoint, then LOITER_UNLIM 120 m anticlockwise for ever (the landing after it is "
            "reached only by the test's jump): flown to the waypoint"),
    "ardupilot/TerrainMissionInterrupt_ap-terrain.txt": Expect(
        PREFIX, (1,), until=1,
        why="TerrainMission's legs 90 m above the terrain (level ground here, no terrain data given), then a "
            "landing: flown through its takeoff to 80 m"),
    "ardupilot/GlideSlopeThresh_rapid-descent-then-climb.txt": Expect(
        PREFIX, (1, 2, 3), until=3,
        why="the same mission as AltitudeSlopeMaxHeight_rapid-descent-then-climb.txt (stored CRLF), flown to the "
            "disarm there: flown to its first LOITER_TO_ALT (GLIDE_SLOPE_THR is not a parameter here)"),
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
    return sorted(set(LOADS_TODAY) - NOT_MISSIONS - set(REFUSED_BY_CHECK) - LOAD_ONLY)


def test_every_loaded_mission_has_an_expectation():
    assert sorted(EXPECTED) == flown_files()
    for name, e in EXPECTED.items():
        assert (e.until is not None) == (e.end == PREFIX), name
        assert (e.at is not None) == (e.end in (RTL_ITEM, LOITERS)), name
        assert e.until is None or e.reached[-1] == e.until, name


def _geometry(name: str, clearance_m: float):
    plan = missionfile.parse(CORPUS / name)
    params = Params()
    radius = minimum_turn_radius(params, plan.mission, 0.0)
    home, _ = flight_home(plan)  # where the flight below starts, as `uav-gcs fly` starts it
    return flyability(plan.mission, home, params, radius, clearance_m, radius, flight_order(plan.mission))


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


LOITER_HOLD_M = 5.0  # LOITERS: the most the altitude may wander from where the loiter began


class _Stop:
    """stop_when for the flight: mission_check's watch (failsafes, mission complete, the hand-over
    to RTL) plus the expected end's own condition. The failsafes are read off the vehicle's words
    here (the watch records them only from a recorded flight's log)."""

    def __init__(self, e: Expect, commands: dict[int, int]) -> None:
        self.e, self.watch, self.commands = e, vehicle_watch(), commands
        self.rtl_after_complete = False
        self.failsafes: list[str] = []   # failsafe kinds, in the order said
        self._said = 0
        self.loiter_from = None          # LOITERS: (t, north, east, alt) when the loiter item began
        self.loiter_worst = (0.0, 0.0)   # LOITERS: farthest from where it began (m), worst altitude change (m)

    def __call__(self, ls) -> bool:
        complete_before = self.watch.mission_complete
        self.watch(ls)
        ap = ls.ap
        for _, text in ap.events[self._said:]:
            kind = failsafe_kind(text)
            if kind is not None:
                self.failsafes.append(kind)
        self._said = len(ap.events)
        if self.e.until is not None and len(nav_reached(ap, self.commands)) >= len(self.e.reached):
            return True
        if self.failsafes and self.e.end == BATTERY_RTL:
            return True
        if self.e.end == LOITERS and ap.mode == M.AUTO and ap.runner is not None and ap.runner.current == self.e.at:
            t, (n, e, d) = ls.sim.time_s, ls.sim.truth().pos_ned
            if self.loiter_from is None:
                self.loiter_from = (t, n, e, -d)
            t0, n0, e0, alt0 = self.loiter_from
            far, climb = self.loiter_worst
            self.loiter_worst = (max(far, math.hypot(n - n0, e - e0)), max(climb, abs(-d - alt0)))
            if t - t0 >= self.e.loiter_s:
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
    home, _ = flight_home(plan)  # as `uav-gcs fly` starts it: a home of 0,0 is the nearest SITL location
    sim = Simulator(home=home, seed=0, battery_charge=e.charge)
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
    elif e.end == RTL_ITEM:  # Plane::start_command: NAV_RETURN_TO_LAUNCH is set_mode(mode_rtl); no "Mission complete"
        assert stop.watch.handed_over == e.at and ap.mode == M.RTL and ap.armed, said[-8:]
        assert MISSION_COMPLETE_TEXT not in said, said[-8:]
    elif e.end == BATTERY_RTL:
        assert stop.failsafes[:1] == ["battery low"] and ap.mode == M.RTL and ap.armed, (stop.failsafes, said[-8:])
    elif e.end == LOITERS:  # still circling where the item began, at the height it began at
        assert stop.loiter_from is not None and ap.armed and ap.mode == M.AUTO and not stop.failsafes, said[-8:]
        assert ap.runner.current == e.at and MISSION_COMPLETE_TEXT not in said, said[-8:]
        far, climb = stop.loiter_worst
        radius = ap.params["WP_LOITER_RAD"]
        assert 0.5 * radius < far < 1.5 * radius and climb < LOITER_HOLD_M, stop.loiter_worst
    else:
        assert ap.armed and not stop.failsafes, said[-8:]
    assert flight.sim_s < e.max_s  # it ended as expected, not at the time limit
