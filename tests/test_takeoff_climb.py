"""The takeoff climb as ArduPlane flies it: pitch for airspeed above the takeoff's minimum pitch
(TECS in its takeoff stage), the roll-first reduction of stall prevention, and the minimum pitch
read from the NAV_TAKEOFF item as ArduPlane's do_takeoff reads it. Found by CI: the square in an
8 m/s gusty wind crashed at the launch in one flight of three, depending on when the ground
station's arm command landed in the gusts."""
import math

import pytest

from autopilot.control.from_params import limits_from
from autopilot.control.stability import PAPER_GAINS, StabilityController
from autopilot.mission import MissionItem
from autopilot.navigator import TAKEOFF_PITCH_MIN_DEFAULT, takeoff_pitch_min
from autopilot.params import Params
from gcs_tools import missionfile
from harness import inprocess


def _controller(params: Params) -> StabilityController:
    return StabilityController(PAPER_GAINS, limits_from(params))

def test_takeoff_pitch_rises_with_airspeed_from_the_minimum_to_the_pitch_limit():
    p = Params()
    c = _controller(p)
    lo, cruise = p["AIRSPEED_MIN"], p["AIRSPEED_CRUISE"]
    floor = math.radians(4.0)
    assert c.takeoff_pitch(lo - 3.0, cruise, floor, 0.0) == pytest.approx(floor)  # slow: nose down to the floor
    assert c.takeoff_pitch(lo, cruise, floor, 0.0) == pytest.approx(floor)
    assert c.takeoff_pitch(cruise, cruise, floor, 0.0) == pytest.approx(p.si("PTCH_LIM_MAX_DEG"))
    mid = c.takeoff_pitch(0.5 * (lo + cruise), cruise, floor, 0.0)
    assert floor < mid < p.si("PTCH_LIM_MAX_DEG")
    # a floor above the pitch limit is still held (ArduPlane: the item's pitch is the minimum)
    assert c.takeoff_pitch(cruise, cruise, math.radians(25.0), 0.0) == pytest.approx(math.radians(25.0))

def test_a_roll_error_takes_pitch_away_by_cos_squared_as_stall_prevention_does():
    c = _controller(Params())
    level = c.takeoff_pitch(18.0, 18.0, 0.07, 0.0)
    assert c.takeoff_pitch(18.0, 18.0, 0.07, math.radians(30.0)) == pytest.approx(level * 0.75)
    assert c.takeoff_pitch(18.0, 18.0, 0.07, math.radians(-60.0)) == pytest.approx(level * 0.25)
    assert c.takeoff_pitch(18.0, 18.0, 0.07, math.radians(120.0)) == pytest.approx(0.0, abs=1e-12)

@pytest.mark.parametrize("param1, deg", [(0.0, 4.0), (-5.0, 4.0), (12.0, 12.0)])
def test_nav_takeoff_param1_is_the_minimum_pitch_and_4_deg_when_unset(param1, deg):
    item = MissionItem(seq=1, command=22, frame=3, param1=param1)
    assert takeoff_pitch_min(item) == pytest.approx(math.radians(deg))
    assert TAKEOFF_PITCH_MIN_DEFAULT == pytest.approx(math.radians(4.0))

def _launch(seed: int, delay: float, wind=(8.0, 250.0, 7.7)):
    plan = missionfile.load("missions/strong_wind.waypoints")
    t0 = []  # the arm lands at a different moment of the gusts each time

    def up(ls):
        t0[:] = t0 or [ls.sim.time_s]
        return -ls.sim.truth().pos_ned[2] > 30.0
    f = inprocess.fly(plan.mission, seed=seed, wind=wind, max_s=15.0, record=False, stop_when=up,
                      arm_after_s=delay)
    return f.sim, f.sim.time_s - t0[0]


def test_hand_launches_at_any_moment_of_a_gusty_8_mps_wind_climb_away():
    """Eight seeds, three launch moments each: before the fix a third of these crashed."""
    for seed in range(9, 17):
        for delay in (1.5, 2.2, 4.3):
            sim, took = _launch(seed, delay)
            assert not sim.crashed, f"seed {seed}, armed at {delay} s: {sim.crash_reason}"
            assert -sim.truth().pos_ned[2] > 30.0 and took < 12.0, f"seed {seed}, {delay} s: {took:.1f} s"
