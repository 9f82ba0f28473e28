"""`uav-gcs mission check`: what cannot be flown is refused with its item; the rest is predicted."""
import dataclasses
import json
import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.mission import MissionItem
from autopilot.params import Params
from gcs_tools import missionfile
from harness.inprocess import fly
from analysis.mission_check import (check, flight_order, flyability, minimum_turn_radius, summarize_flight,
                                    vehicle_watch)
from harness.plan import fence_box, mission
from sitl.simulator import DEFAULT_HOME, Simulator
from sitl.wind import WindModel
from uavmath.geodesy import Home

C = mav
TAKEOFF = (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0)
LANDING = ((C.MAV_CMD_NAV_WAYPOINT, -200, 0, 30.0), (C.MAV_CMD_NAV_LAND, 0, 0, 0.0))


def write(tmp_path, *steps, name="m.waypoints"):
    path = tmp_path / name
    path.write_text(missionfile.format_waypoints(list(mission(DEFAULT_HOME, *steps))))
    return path


def problems_at(result, item):
    return [p["reason"] for p in result["problems"] if p["item"] == item]


@pytest.mark.parametrize("steps, item, words", [
    ((TAKEOFF, (16, 300, 0, -10.0), *LANDING), 2, "on or below it, and ArduPlane would fly down to it"),
    ((TAKEOFF, (21, 0, 0, 0.0)), 2, "no waypoint before it"),
    ((TAKEOFF, (16, 300, 0, 50.0), (C.MAV_CMD_DO_JUMP, 99, 1), *LANDING), 3, "not in this plan"),
    # the touchdown 20 m under home: the glide slope runs into the ground
    ((TAKEOFF, (16, 300, 0, 50.0), (C.MAV_CMD_NAV_LAND, 0, 0, -20.0)), 3, "below the ground"),
])
def test_unflyable_missions_are_refused_with_the_item(tmp_path, steps, item, words):
    r = check(write(tmp_path, *steps))
    assert not r["feasible"]
    assert any(words in reason for reason in problems_at(r, item)), r["problems"]
    assert r["predicted_duration_s"] is None  # refused before anything flies


@pytest.mark.parametrize("steps, item, words", [
    # 40 m leg between two right angles: the fillets need 2 x 33 m
    ((TAKEOFF, (16, 300, 0, 50.0), (16, 300, 40, 50.0), (16, 0, 40, 50.0), *LANDING), 3, "leg from item 2"),
    ((TAKEOFF, (16, 300, 0, 50.0), (C.MAV_CMD_NAV_LOITER_TURNS, 300, 0, 50.0, 2, 0, 15), *LANDING), 3,
     "loiter radius 15 m"),
    ((TAKEOFF, (16, 300, 0, 50.0), (16, 10, 0, 30.0), (21, 0, 0, 0.0)), 4, "approached from due south"),
])
def test_tight_legs_and_loiters_are_warnings_as_arduplane_flies_them(steps, item, words):
    """ArduPlane flies them (wide: its L1 controller at the bank limit): the flight judges them."""
    items = mission(DEFAULT_HOME, *steps)
    params = Params()
    radius = minimum_turn_radius(params, items, 0.0)
    problems, warnings = flyability(items, DEFAULT_HOME, params, radius, 20.0, radius)
    assert problems == []
    assert any(w["item"] == item and words in w["reason"] for w in warnings), warnings


def test_strong_wind_widens_the_minimum_turn_beyond_the_fillet_radius(tmp_path):
    path = write(tmp_path, TAKEOFF, (16, 400, 0, 50.0), (16, 400, 400, 50.0), *LANDING)
    calm = check(path)
    assert calm["feasible"], calm["problems"]
    windy = check(path, wind=(14.0, 270.0, 0.0))
    assert windy["limits"]["min_turn_radius_m"] == pytest.approx((18.0 + 14.0) ** 2 / (9.80665 * 1.0), rel=1e-3)
    # flown wide downwind, not refused: missions/strong_wind completes in 8 m/s with a 69 m radius
    assert any("NAV_TURN_RAD 70 m is tighter" in w["reason"] for w in windy["warnings"])
    assert not any("NAV_TURN_RAD" in p["reason"] for p in windy["problems"])
    assert windy["predicted_duration_s"] > calm["predicted_duration_s"]


def test_prediction_matches_a_flight_in_other_weather_of_the_same_wind():
    """Predicted with seed 0 and no turbulence; flown with another seed in light turbulence."""
    path = "missions/square.waypoints"
    r = check(path, wind=(4.0, 250.0, 0.0))
    assert r["feasible"], r["problems"]
    plan = missionfile.load(path)
    wind = WindModel(random.Random("9/wind"), WindModel.steady_from(4.0, 250.0), w20_mps=3.0)
    watch = vehicle_watch()
    flown = summarize_flight(fly(plan.mission, sim=Simulator(home=Home(*plan.home), seed=9, wind=wind),
                                 stop_when=watch), plan.mission, watch)
    assert flown["completed"] and flown["landed"]
    assert r["predicted_duration_s"] == pytest.approx(flown["duration_s"], rel=0.05)
    assert r["predicted_battery_left_pct"] == pytest.approx(flown["battery_left_pct"], abs=1.0)
    assert r["battery_failsafe"] is None and r["flight"]["landed"]


def test_battery_failsafe_is_located_and_makes_the_mission_infeasible(tmp_path):
    # a square flown 30 times: the low-battery failsafe (here at 45 % left, action: land) ends it
    path = write(tmp_path, TAKEOFF, (16, 300, 0, 60.0), (16, 300, 300, 60.0), (16, 0, 300, 60.0),
                 (16, 0, 0, 60.0), (C.MAV_CMD_DO_JUMP, 2, 30), *LANDING)
    p = Params({"BATT_LOW_MAH": 1000, "BATT_FS_LOW_ACT": 2})
    r = check(path, battery_pct=55.0, params=p)
    b = r["battery_failsafe"]
    assert not r["feasible"] and b["kind"] == "battery low" and b["item"] in (2, 3, 4, 5)
    assert b["battery_pct"] == pytest.approx(100.0 * (1 - 1191 / 2191), abs=1.0)
    assert any("battery low failsafe flying item" in reason for reason in problems_at(r, b["item"]))
    assert r["flight"]["landed"] and r["predicted_battery_left_pct"] < b["battery_pct"]


def test_low_charge_refused_at_arming():
    r = check("missions/square.waypoints", battery_pct=30.0)
    assert not r["feasible"] and "Arm: Battery 1 below minimum arming voltage" in r["problems"][0]["reason"]


def test_cli_json_offline(uav_gcs):
    p = uav_gcs("mission", "check", "missions/fenced_plan.plan", "--wind", "3,200", "--battery", "90", "--json")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["feasible"] is True and r["problems"] == []
    assert 80.0 < r["predicted_battery_left_pct"] < 90.0 and 60.0 < r["predicted_duration_s"] < 300.0


def test_cli_infeasible_exits_1_with_the_items(tmp_path, uav_gcs):
    path = write(tmp_path, TAKEOFF, (16, 300, 0, 0.0), *LANDING)
    p = uav_gcs("mission", "check", str(path), "--json")
    r = json.loads(p.stdout)
    assert p.returncode == 1 and r["feasible"] is False and r["problems"][0]["item"] == 2
    text = uav_gcs("mission", "check", str(path))
    assert text.returncode == 1 and "NOT FEASIBLE" in text.stdout and "(item 2)" in text.stdout


@pytest.mark.parametrize("args, message", [
    (("/nonexistent/x.waypoints",), "/nonexistent/x.waypoints"),
    (("missions/square.waypoints", "--wind", "fast"), "--wind"),
    (("missions/square.waypoints", "--battery", "150"), "--battery"),
])
def test_cli_bad_input_exits_2(args, message, uav_gcs):
    p = uav_gcs("mission", "check", *args)
    assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr


def test_cli_malformed_file_names_the_line(tmp_path, uav_gcs):
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t23.1\t113.3\t20\t1\n1\t0\t3\t16\t0\t0\t0\t0\tx\t113.3\t20\t1\n")
    p = uav_gcs("mission", "check", str(bad))
    assert p.returncode == 2 and "line 3" in p.stderr


# --- the check agrees with the vehicle -------------------------------------------------------

def write_plan(tmp_path, steps, fence=(), home=DEFAULT_HOME, name="m.plan", fence_off_at=None):
    """A .plan with a fence; `fence_off_at`: a DO_FENCE_ENABLE 0 inserted as that seq."""
    items = list(mission(home, *steps))
    if fence_off_at is not None:
        items.insert(fence_off_at, MissionItem(fence_off_at, C.MAV_CMD_DO_FENCE_ENABLE, C.MAV_FRAME_MISSION))
        items = [dataclasses.replace(it, seq=k) for k, it in enumerate(items)]
    path = tmp_path / name
    path.write_text(missionfile.format_plan_json(missionfile.Plan(items, list(fence), [])))
    return path


HIGH = (TAKEOFF, (16, 300, 0, 150.0), *LANDING)
BIG_FENCE = fence_box(DEFAULT_HOME, -1500, -1500, 1500, 1500)


def test_fence_alt_max_only_where_the_fence_is_on(tmp_path):
    assert not any("FENCE_ALT_MAX" in p["reason"] for p in check(write(tmp_path, *HIGH))["problems"])  # no fence
    fenced = check(write_plan(tmp_path, HIGH, BIG_FENCE))
    assert not fenced["feasible"] and any("above the limit 120" in r for r in problems_at(fenced, 2))
    r = check(write_plan(tmp_path, HIGH, BIG_FENCE, name="off.plan", fence_off_at=2))
    assert not any("FENCE_ALT_MAX" in p["reason"] for p in r["problems"]), r["problems"]
    report_only = check(write_plan(tmp_path, HIGH, BIG_FENCE), params=Params({"FENCE_ACTION": 0}))
    assert any("FENCE_ACTION 0 only reports" in w["reason"] for w in report_only["warnings"])
    assert not any("FENCE_ALT_MAX" in p["reason"] for p in report_only["problems"])


def test_a_speed_arduplane_ignores_is_a_warning(tmp_path):
    r = check(write(tmp_path, TAKEOFF, (16, 300, 0, 50.0), (C.MAV_CMD_DO_CHANGE_SPEED, 0, 9), *LANDING))
    assert r["feasible"], r["problems"]
    assert any("9 m/s is outside AIRSPEED_MIN..MAX" in w["reason"] and "ignored" in w["reason"]
               for w in r["warnings"] if w["item"] == 3)
    assert r["limits"]["min_turn_radius_m"] == check(write(tmp_path, TAKEOFF, (16, 300, 0, 50.0), *LANDING,
                                                           name="n.waypoints"))["limits"]["min_turn_radius_m"]


def test_a_0_m_leg_is_no_leg(tmp_path):
    """A waypoint where the one before it is: reached at once, as ArduPlane reaches it."""
    r = check(write(tmp_path, TAKEOFF, (16, 300, 0, 50.0), (16, 300, 0, 50.0), (16, 300, 300, 50.0), *LANDING))
    assert r["feasible"], r["problems"]


def test_an_altitude_below_the_ground_is_refused(tmp_path):
    """Frame 0, 30 m AMSL with home at 584 m (CMAC): taken at upload, flown down into the ground."""
    cmac = Home(-35.363262, 149.165237, 584.09)
    steps = (TAKEOFF, (16, 300, 0, 50.0), (16, 300, 300, 50.0), *LANDING)
    items = list(mission(cmac, *steps))
    items[3] = dataclasses.replace(items[3], frame=C.MAV_FRAME_GLOBAL, alt_m=30.0)
    path = tmp_path / "low.waypoints"
    path.write_text(missionfile.format_waypoints(items))
    r = check(path)
    assert not r["feasible"] and any("on or below it" in x for x in problems_at(r, 3)), r["problems"]


def test_flight_order_counts_repeats_and_follows_tags():
    items = mission(DEFAULT_HOME, TAKEOFF, (16, 300, 0, 50.0), (16, 300, 300, 50.0), (C.MAV_CMD_DO_JUMP, 2, 2),
                    (16, 0, 300, 50.0))
    assert [it.seq for it in flight_order(items).order] == [1, 2, 3, 2, 3, 2, 3, 5]
    route = flight_order(mission(DEFAULT_HOME, TAKEOFF, (16, 300, 0, 50.0), (C.MAV_CMD_DO_JUMP, 2, -1)))
    assert [it.seq for it in route.order] == [1, 2, 2] and route.endless.seq == 3


def test_an_endless_mission_flies_until_the_battery_failsafe_a_finding(tmp_path):
    path = write(tmp_path, TAKEOFF, (16, 300, 0, 60.0), (16, 300, 300, 60.0), (16, 0, 300, 60.0),
                 (16, 0, 0, 60.0), (C.MAV_CMD_DO_JUMP, 2, -1), *LANDING)
    p = Params({"BATT_LOW_MAH": 1000, "BATT_FS_LOW_ACT": 2})
    r = check(path, battery_pct=55.0, params=p)
    assert r["feasible"], r["problems"]
    assert any("endless" in w["reason"] and "battery failsafe" in w["reason"] for w in r["warnings"] if w["item"] == 6)
    b = r["battery_failsafe"]
    assert b["kind"] == "battery low" and b["item"] in (2, 3, 4, 5) and r["flight"]["landed"]
    assert any("the endless mission's end" in w["reason"] for w in r["warnings"])


def test_low_but_above_the_ground_is_a_warning_and_the_ground_is_the_terrains_when_given(tmp_path):
    """ArduPlane flies a waypoint 10 m up: lower than the clearance is a warning. With the terrain
    (--terrain: SRTM tiles) the ground is the terrain's under each item: 30 m above home over a
    hill 40 m high is below the ground there, refused; 60 m is flown, and flown over the hill."""
    from test_terrain import HILL_N_M, hill, write_tile
    from uavmath.terrain import SrtmTerrain
    low = check(write(tmp_path, TAKEOFF, (16, 300, 0, 10.0), *LANDING))
    assert low["feasible"] and any("lower than the terrain clearance 20 m" in w["reason"] for w in low["warnings"])
    write_tile(tmp_path, "N23E113.hgt", hill())
    tiles = SrtmTerrain(tmp_path)
    over = (TAKEOFF, (16, HILL_N_M, 0, 30.0), (16, 1400.0, 0, 60.0), (16, 200.0, 0, 40.0), (C.MAV_CMD_NAV_LAND, -300, 0, 0.0))
    assert not problems_at(check(write(tmp_path, *over), max_s=1.0), 2)          # level ground: not refused
    refused = check(write(tmp_path, *over), terrain=tiles)
    assert any("on or below it" in p and "SRTM tile" in p for p in problems_at(refused, 2)), refused["problems"]
    higher = (TAKEOFF, (16, HILL_N_M, 0, 70.0), *over[2:])
    ok = check(write(tmp_path, *higher), terrain=tiles)
    assert not ok["problems"] and ok["feasible"], ok["problems"]
