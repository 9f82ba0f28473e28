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

from analysis.mission_check import flight_order, flyability, minimum_turn_radius, vehicle_watch
from autopilot import modes as M
from autopilot.navigator import MISSION_COMPLETE_TEXT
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
    reached: tuple[int, ...]  # the NAV items reached (MISSION_ITEM_REACHED), in order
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
}

EXPECTED: dict[str, Expect] = {
}


def flown_files() -> list[str]:
    return sorted(set(LOADS_TODAY) - NOT_MISSIONS - set(REFUSED_BY_CHECK))


def test_every_loaded_mission_has_an_expectation():
    assert sorted(EXPECTED) == flown_files()
    for name, e in EXPECTED.items():
        assert (e.until is not None) == (e.end == PREFIX), name
        assert e.until is None or e.reached[-1] == e.until, name


def _geometry(name: str):
    plan = missionfile.parse(CORPUS / name)
    params = Params()
    radius = minimum_turn_radius(params, plan.mission, 0.0)
    return flyability(plan.mission, Home(*plan.home), params, radius, 20.0, radius, flight_order(plan.mission))


@pytest.mark.parametrize("name", flown_files())
def test_mission_check_refuses_nothing_arduplane_flies(name):
    """What ArduPlane flies, however tight (a 59 m leg, a 1 m loiter radius), `mission check`
    warns of but does not refuse: the flight that follows judges it (issue #11 item 5)."""
    problems, _ = _geometry(name)
    assert problems == [], problems


@pytest.mark.parametrize("name", sorted(REFUSED_BY_CHECK))
def test_mission_check_refuses_with_the_reason(name):
    item, words = REFUSED_BY_CHECK[name]
    problems, _ = _geometry(name)
    assert any(p["item"] == item and words in p["reason"] for p in problems), problems


class _Stop:
    """stop_when for the flight: mission_check's watch (failsafes, mission complete) plus the
    expected end's own condition."""

    def __init__(self, e: Expect) -> None:
        self.e, self.watch = e, vehicle_watch()
        self.rtl_after_complete = False

    def __call__(self, ls) -> bool:
        complete_before = self.watch.mission_complete
        self.watch(ls)
        ap = ls.ap
        if self.e.until is not None and len(ap.reached) >= len(self.e.reached):
            return True
        if self.watch.failsafes and self.e.end == BATTERY_RTL:
            return True
        if self.watch.mission_complete:
            # stop once the mode has changed with the words (the same 10 Hz step)
            self.rtl_after_complete = complete_before or ap.mode == M.RTL
            return True
        return False


def fly_file(name: str, e: Expect):
    plan = missionfile.parse(CORPUS / name)
    sim = Simulator(home=Home(*plan.home), seed=0, battery_charge=e.charge)
    stop = _Stop(e)
    flight = fly(plan.mission, Params(), sim=sim, max_s=e.max_s, stop_when=stop, fence=plan.fence,
                 rally=plan.rally, record=False)
    return plan, flight, stop


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_corpus_mission_flies_as_arduplane_flies_it(name):
    e = EXPECTED[name]
    plan, flight, stop = fly_file(name, e)
    ap, sim = flight.ap, flight.sim
    said = [t for _, t in ap.events]
    assert not sim.crashed, (sim.crash_reason, said[-8:])
    assert tuple(ap.reached) == e.reached, said[-8:]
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
