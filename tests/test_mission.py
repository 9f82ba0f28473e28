"""Mission, fence and rally plans: what an upload is refused for, and with which MAVLink answer."""
import dataclasses
import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import (FENCE, MISSION, RALLY, MissionItem, PlanStore, validate_item,
                               validate_plan)
from uavmath.geodesy import Home, ned_to_geodetic

HOME = Home(47.397742, 8.545594, 488.0)
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
GLOBAL = mavlink.MAV_FRAME_GLOBAL
NOPOS = mavlink.MAV_FRAME_MISSION
BAD1, BAD2, BAD3, BAD4 = (mavlink.MAV_MISSION_INVALID_PARAM1, mavlink.MAV_MISSION_INVALID_PARAM2,
                          mavlink.MAV_MISSION_INVALID_PARAM3, mavlink.MAV_MISSION_INVALID_PARAM4)
SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED


def at(n, e):
    lat, lon, _ = ned_to_geodetic(HOME, n, e, 0.0)
    return {"lat_deg": lat, "lon_deg": lon}


def good_mission():
    """Home, takeoff, two waypoints, jump back once, land."""
    return [
        MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, GLOBAL, alt_m=HOME.alt_m, **at(0, 0)),
        MissionItem(1, mavlink.MAV_CMD_NAV_TAKEOFF, REL, param1=12.0, param4=math.nan, alt_m=50.0,
                    **at(0, 0)),
        MissionItem(2, mavlink.MAV_CMD_NAV_WAYPOINT, REL, param4=math.nan, alt_m=80.0, **at(300, 0)),
        MissionItem(3, mavlink.MAV_CMD_NAV_WAYPOINT, REL, alt_m=80.0, **at(300, 300)),
        MissionItem(4, mavlink.MAV_CMD_DO_JUMP, NOPOS, param1=2, param2=1),
        MissionItem(5, mavlink.MAV_CMD_NAV_LAND, REL, alt_m=0.0, **at(-200, 0)),
    ]


def square(n0, e0, half, command=mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, first_seq=0, count=4):
    corners = [(n0 - half, e0 - half), (n0 + half, e0 - half), (n0 + half, e0 + half), (n0 - half, e0 + half)]
    return [MissionItem(first_seq + k, command, GLOBAL, param1=count, mission_type=FENCE, **at(n, e))
            for k, (n, e) in enumerate(corners)]


def renumber(items):
    return [dataclasses.replace(it, seq=k) for k, it in enumerate(items)]


def test_a_valid_mission_is_accepted_and_stored():
    store = PlanStore()
    plan = good_mission()
    assert validate_plan(plan, MISSION, 100) == []
    assert store.replace(MISSION, plan) == []
    assert store.get(MISSION) == tuple(plan)
    assert store.version(MISSION) == 1


def edit(index, **changes):
    plan = good_mission()
    plan[index] = dataclasses.replace(plan[index], **changes)
    return plan


@pytest.mark.parametrize("plan, seq, result, words", [
    (edit(2, lat_deg=91.0), 2, mavlink.MAV_MISSION_INVALID_PARAM5_X, "latitude"),
    (edit(3, lon_deg=-180.5), 3, mavlink.MAV_MISSION_INVALID_PARAM6_Y, "longitude"),
    (edit(3, alt_m=math.nan), 3, mavlink.MAV_MISSION_INVALID_PARAM7, "altitude"),
    (edit(2, alt_m=20000.0), 2, mavlink.MAV_MISSION_INVALID_PARAM7, "altitude"),
    (edit(2, param1=math.inf), 2, mavlink.MAV_MISSION_INVALID_PARAM1, "hold time"),
    (edit(2, param1=math.nan), 2, mavlink.MAV_MISSION_INVALID_PARAM1, "hold time"),
    (edit(3, command=mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT), 3, mavlink.MAV_MISSION_UNSUPPORTED, "spline"),
    (edit(3, command=mavlink.MAV_CMD_SET_CAMERA_MODE), 3, mavlink.MAV_MISSION_UNSUPPORTED, "SET_CAMERA_MODE"),
    (edit(3, frame=mavlink.MAV_FRAME_BODY_NED), 3, mavlink.MAV_MISSION_UNSUPPORTED_FRAME, "BODY_NED"),
    (edit(3, frame=mavlink.MAV_FRAME_LOCAL_NED), 3, mavlink.MAV_MISSION_UNSUPPORTED_FRAME, "LOCAL_NED"),
    (edit(0, command=mavlink.MAV_CMD_NAV_TAKEOFF), 0, mavlink.MAV_MISSION_UNSUPPORTED, "home"),
    (edit(4, param1=17), 4, mavlink.MAV_MISSION_INVALID_PARAM1, "not in this plan"),
    (edit(4, param1=4), 4, mavlink.MAV_MISSION_INVALID_PARAM1, "itself"),
    (edit(4, param1=2.5), 4, mavlink.MAV_MISSION_INVALID_PARAM1, "integer"),
    (edit(4, param2=-2), 4, mavlink.MAV_MISSION_INVALID_PARAM2, "repeat"),
    (edit(3, seq=7), 3, mavlink.MAV_MISSION_INVALID_SEQUENCE, "has seq 7"),
    (edit(3, command=mavlink.MAV_CMD_NAV_LOITER_TURNS, param1=0.0), 3, BAD1, "turns"),
    (edit(3, command=mavlink.MAV_CMD_NAV_LOITER_TIME, param1=-5.0), 3, BAD1, "time"),
    (edit(3, command=mavlink.MAV_CMD_NAV_LOITER_UNLIM, param3=math.nan), 3, BAD3, "radius"),
    # ArduPlane takes any DO_CHANGE_SPEED but NaN and infinity (what it then ignores is flown so)
    (edit(4, command=SPEED, param1=0, param2=math.nan), 4, BAD2, "speed"),
    (edit(4, command=SPEED, param1=math.inf, param2=18.0), 4, BAD1, "speed type"),
    # AP_Mission's sanity check: NaN in param1..4 only where it gives NaN a meaning
    (edit(4, param3=math.nan), 4, BAD3, "NaN"),
    (edit(3, command=mavlink.MAV_CMD_NAV_LOITER_TURNS, param1=1, param4=math.nan), 3, BAD4, "xtrack"),
    (edit(4, command=mavlink.MAV_CMD_CONDITION_DELAY, param1=-1.0), 4, BAD1, "delay"),
    (edit(4, mission_type=RALLY), 4, mavlink.MAV_MISSION_ERROR, "mission_type"),
])
def test_each_invalid_item_gets_the_matching_result_naming_its_seq(plan, seq, result, words):
    problems = validate_plan(plan, MISSION, 100)
    assert [(p.seq, p.result) for p in problems] == [(seq, result)], problems
    assert f"seq {seq}" in problems[0].reason and words in problems[0].reason


def test_validate_item_alone_answers_the_item_level_checks():
    assert validate_item(good_mission()[2], MISSION) is None
    result, reason = validate_item(edit(2, lat_deg=-90.01)[2], MISSION)
    assert result == mavlink.MAV_MISSION_INVALID_PARAM5_X and "seq 2" in reason


def test_nan_is_accepted_where_mavlink_defines_it_as_default_and_position_ignored_where_unused():
    plan = good_mission()
    # Yaw NaN = "use the system yaw mode"; DO_JUMP carries no position, so its x/y/z are not read.
    plan[3] = dataclasses.replace(plan[3], param4=math.nan)
    plan[4] = dataclasses.replace(plan[4], frame=REL, lat_deg=math.nan, lon_deg=999.0, alt_m=math.nan)
    assert validate_plan(plan, MISSION, 100) == []


def test_all_supported_mission_commands_are_accepted():
    plan = good_mission()[:4] + [
        MissionItem(4, mavlink.MAV_CMD_DO_CHANGE_SPEED, NOPOS, param1=0, param2=20.0, param3=-1),
        MissionItem(5, mavlink.MAV_CMD_NAV_LOITER_TURNS, REL, param1=2, param3=-60.0, alt_m=80, **at(0, 300)),
        MissionItem(6, mavlink.MAV_CMD_NAV_LOITER_TIME, REL, param1=30, alt_m=80, **at(0, 300)),
        MissionItem(7, mavlink.MAV_CMD_NAV_LOITER_TO_ALT, REL, param1=1, param2=70.0, alt_m=40, **at(0, 300)),
        MissionItem(8, mavlink.MAV_CMD_CONDITION_DISTANCE, NOPOS, param1=50),
        MissionItem(9, mavlink.MAV_CMD_CONDITION_DELAY, NOPOS, param1=5),
        MissionItem(10, mavlink.MAV_CMD_DO_SET_HOME, NOPOS, param1=1),
        MissionItem(11, mavlink.MAV_CMD_NAV_LOITER_UNLIM, REL, alt_m=80, **at(0, 300)),
        MissionItem(12, mavlink.MAV_CMD_DO_LAND_START, NOPOS),
        MissionItem(13, mavlink.MAV_CMD_NAV_LAND, REL, **at(-200, 0)),
        MissionItem(14, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, NOPOS),
    ]
    assert validate_plan(plan, MISSION, 100) == []


def test_set_home_at_a_position_needs_a_location_frame():
    item = MissionItem(1, mavlink.MAV_CMD_DO_SET_HOME, mavlink.MAV_FRAME_LOCAL_NED, param1=0)
    assert validate_item(item, MISSION)[0] == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    # MAV_FRAME_MISSION is a location frame for AP_Mission: an absolute altitude
    assert validate_item(dataclasses.replace(item, frame=NOPOS, alt_m=600.0), MISSION) is None


def test_a_forever_jump_over_no_navigation_is_refused():
    plan = good_mission()
    plan.insert(4, MissionItem(4, mavlink.MAV_CMD_CONDITION_DELAY, NOPOS, param1=1))
    plan[5] = dataclasses.replace(plan[5], param1=4, param2=-1)  # jump back to the delay, forever
    plan = renumber(plan)
    [p] = validate_plan(plan, MISSION, 100)
    assert (p.seq, p.result) == (5, mavlink.MAV_MISSION_INVALID_PARAM1) and "no NAV" in p.reason
    plan[5] = dataclasses.replace(plan[5], param1=2)  # over a waypoint: a legitimate racetrack
    assert validate_plan(plan, MISSION, 100) == []


def test_too_many_items_is_no_space():
    [p] = validate_plan(good_mission(), MISSION, 5)
    assert p.result == mavlink.MAV_MISSION_NO_SPACE and p.seq is None and "room for 5" in p.reason
    store = PlanStore({MISSION: 5})
    assert store.replace(MISSION, good_mission())[0].result == mavlink.MAV_MISSION_NO_SPACE
    assert store.get(MISSION) == ()


def test_a_refused_upload_leaves_the_stored_plan_and_its_version_exactly_as_they_were():
    store = PlanStore()
    assert store.replace(MISSION, good_mission()) == []
    before, version = store.get(MISSION), store.version(MISSION)
    bad = good_mission() + [MissionItem(6, mavlink.MAV_CMD_NAV_WAYPOINT, REL, lat_deg=91.0, alt_m=50)]
    problems = store.replace(MISSION, bad)
    assert problems and problems[0].seq == 6
    assert store.get(MISSION) is before and store.version(MISSION) == version
    # the other kinds are untouched too
    assert store.get(FENCE) == () and store.version(FENCE) == 0


def test_versions_count_every_accepted_change_per_kind_and_clear_empties():
    store = PlanStore()
    store.replace(MISSION, good_mission())
    store.replace(MISSION, good_mission()[:3])
    assert store.version(MISSION) == 2 and store.get(MISSION) == tuple(good_mission()[:3])
    store.replace(FENCE, square(0, 0, 100))
    store.clear(MISSION)
    assert store.get(MISSION) == () and store.version(MISSION) == 3  # home is not kept
    store.clear(mavlink.MAV_MISSION_TYPE_ALL)
    assert store.get(FENCE) == () and store.version(FENCE) == 2 and store.version(RALLY) == 1
    assert store.replace(mavlink.MAV_MISSION_TYPE_ALL, [])[0].result == mavlink.MAV_MISSION_UNSUPPORTED


def test_int_frames_are_stored_canonically():
    a = MissionItem(1, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, alt_m=50)
    b = MissionItem(1, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL_INT, alt_m=50)
    assert a.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT and b.frame == mavlink.MAV_FRAME_GLOBAL
    assert a == MissionItem(1, mavlink.MAV_CMD_NAV_WAYPOINT, REL, alt_m=50)


def test_items_refuse_values_of_the_wrong_type():
    with pytest.raises(TypeError, match="lat_deg"):
        MissionItem(1, mavlink.MAV_CMD_NAV_WAYPOINT, REL, lat_deg="47.3")
    with pytest.raises(TypeError, match="seq"):
        MissionItem(1.0, mavlink.MAV_CMD_NAV_WAYPOINT, REL)


def test_relative_and_absolute_altitudes_give_the_same_ned_height():
    rel = MissionItem(1, mavlink.MAV_CMD_NAV_WAYPOINT, REL, alt_m=50.0, **at(100, -40))
    amsl = dataclasses.replace(rel, frame=GLOBAL, alt_m=HOME.alt_m + 50.0)
    for n, e, d in (rel.position_ned(HOME), amsl.position_ned(HOME)):
        assert math.isclose(n, 100, abs_tol=1e-6) and math.isclose(e, -40, abs_tol=1e-6)
        assert math.isclose(d, -50.0, abs_tol=1e-9)


# --- the MAVLink edge, through real pymavlink packing and parsing ---------------------------

def wire(msg):
    """Pack with one MAVLink endpoint, parse with another: what a GCS would receive."""
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    receiver = mavlink.MAVLink(None)
    out = receiver.parse_buffer(msg.pack(sender))
    assert len(out) == 1
    return out[0]


def test_mission_item_int_round_trip_through_the_wire():
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    for item in good_mission():
        msg = wire(item.to_mission_item_int(255, 190, mav))
        assert msg.get_type() == "MISSION_ITEM_INT"
        back = MissionItem.from_mavlink(msg)
        assert abs(back.lat_deg - item.lat_deg) <= 1e-7 and abs(back.lon_deg - item.lon_deg) <= 1e-7
        assert (back.seq, back.command, back.frame, back.autocontinue, back.mission_type) == \
               (item.seq, item.command, item.frame, item.autocontinue, item.mission_type)
        for k in (1, 2, 3, 4, 7):  # float32 on the wire
            a, b = item.param(k), back.param(k)
            assert (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6)
        assert validate_item(back, MISSION) is None


@settings(max_examples=60, deadline=None)
@given(st.floats(-90, 90), st.floats(-180, 180))
def test_lat_lon_survive_the_1e7_integers(lat, lon):
    item = MissionItem(3, mavlink.MAV_CMD_NAV_RALLY_POINT, REL, lat_deg=lat, lon_deg=lon, alt_m=60,
                       mission_type=RALLY)
    back = MissionItem.from_mavlink(wire(item.to_mission_item_int(1, 1, mavlink.MAVLink(None))))
    assert abs(back.lat_deg - lat) <= 1e-7 and abs(back.lon_deg - lon) <= 1e-7
    assert back.mission_type == RALLY


def test_from_mavlink_reads_int_frames_and_the_float_mission_item():
    mav = mavlink.MAVLink(None)
    msg = wire(mav.mission_item_int_encode(1, 1, 2, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                           mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                                           473977420, 85455940, 80.0))
    item = MissionItem.from_mavlink(msg)
    assert item.frame == REL and item.lat_deg == pytest.approx(47.397742, abs=1e-9)
    msg = wire(mav.mission_item_encode(1, 1, 2, REL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1,
                                       0, 0, 0, 0, 47.397742, 8.545594, 80.0))
    item = MissionItem.from_mavlink(msg)
    assert item.lat_deg == pytest.approx(47.397742, abs=1e-5)  # float32 degrees: ~0.5 m
    with pytest.raises(TypeError, match="HEARTBEAT"):
        MissionItem.from_mavlink(mav.heartbeat_encode(1, 3, 0, 0, 0))


def test_an_item_with_an_out_of_range_position_cannot_be_sent():
    item = MissionItem(1, mavlink.MAV_CMD_NAV_WAYPOINT, REL, lon_deg=400.0)
    with pytest.raises(ValueError, match="seq 1.*lon_deg"):
        item.to_mission_item_int(1, 1, mavlink.MAVLink(None))


# --- fence and rally plans ---------------------------------------------------------------

def test_a_valid_fence_and_rally_plan_are_accepted():
    fence = square(0, 0, 100) + square(400, 0, 50, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, 4) + [
        MissionItem(8, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, GLOBAL, param1=20, mission_type=FENCE,
                    **at(30, 30)),
        MissionItem(9, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, GLOBAL, param1=900, mission_type=FENCE,
                    **at(0, 0)),
        MissionItem(10, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, REL, alt_m=60, mission_type=FENCE,
                    **at(0, 0)),
    ]
    assert validate_plan(fence, FENCE, 100) == []
    rally = [MissionItem(0, mavlink.MAV_CMD_NAV_RALLY_POINT, REL, alt_m=60, mission_type=RALLY, **at(500, 0))]
    assert validate_plan(rally, RALLY, 10) == []


EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION


def fence_with(items):
    return [dataclasses.replace(it, seq=k, mission_type=FENCE) for k, it in enumerate(items)]


@pytest.mark.parametrize("plan, seq, result, words", [
    # a polygon needs at least 3 vertices
    (fence_with(square(0, 0, 100, count=2)[:2]), 0, mavlink.MAV_MISSION_INVALID_PARAM1, "vertex count"),
    # 4 declared, 3 sent
    (fence_with(square(0, 0, 100)[:3]), 0, mavlink.MAV_MISSION_INVALID_PARAM1, "only 3 follow"),
    # counts disagree inside one polygon
    (fence_with(square(0, 0, 100)[:2] + [dataclasses.replace(square(0, 0, 100)[2], param1=5)]
                + square(0, 0, 100)[3:]), 2, mavlink.MAV_MISSION_INVALID_PARAM1, "says 4"),
    # 4 declared but the third item belongs to a different polygon type
    (fence_with(square(0, 0, 100)[:2] + square(0, 0, 100, EXCLUSION)),
     0, mavlink.MAV_MISSION_INVALID_PARAM1, "only 2 follow"),
    # a bow tie: vertices in the wrong order
    (fence_with([square(0, 0, 100)[k] for k in (0, 2, 1, 3)]), 0, mavlink.MAV_MISSION_INVALID,
     "intersects itself"),
    # three vertices on one line
    (fence_with([MissionItem(k, EXCLUSION, GLOBAL, param1=3, **at(n, 0))
                 for k, n in enumerate((0, 50, 100))]), 0, mavlink.MAV_MISSION_INVALID, "zero area"),
    (fence_with([MissionItem(0, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, GLOBAL, param1=0.0, **at(0, 0))]),
     0, mavlink.MAV_MISSION_INVALID_PARAM1, "radius"),
    (fence_with([MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, GLOBAL, **at(0, 0))]),
     0, mavlink.MAV_MISSION_UNSUPPORTED, "MAV_CMD_NAV_WAYPOINT"),
    (fence_with([MissionItem(0, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, GLOBAL, alt_m=500, **at(0, 0))] * 2),
     1, mavlink.MAV_MISSION_INVALID, "second fence return point"),
])
def test_bad_fence_plans_get_the_matching_result(plan, seq, result, words):
    problems = validate_plan(plan, FENCE, 100)
    assert problems and (problems[0].seq, problems[0].result) == (seq, result), problems
    assert f"seq {seq}" in problems[0].reason and words in problems[0].reason


def test_rally_plans_hold_only_rally_points():
    plan = [MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, REL, alt_m=60, mission_type=RALLY, **at(0, 0))]
    [p] = validate_plan(plan, RALLY, 10)
    assert p.result == mavlink.MAV_MISSION_UNSUPPORTED and p.seq == 0


# --- persistence -------------------------------------------------------------------------

def filled_store():
    store = PlanStore()
    store.replace(MISSION, good_mission())
    store.replace(MISSION, good_mission())
    store.replace(FENCE, square(0, 0, 100))
    store.replace(RALLY, [MissionItem(0, mavlink.MAV_CMD_NAV_RALLY_POINT, REL, alt_m=60, mission_type=RALLY,
                                      **at(500, 0))])
    return store


def same_items(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for f in dataclasses.fields(x):
            u, v = getattr(x, f.name), getattr(y, f.name)
            assert u == v or (math.isnan(u) and math.isnan(v)), (x.seq, f.name)


def test_json_round_trip_keeps_plans_versions_and_nan_defaults():
    store = filled_store()
    text = store.to_json()
    json.loads(text)  # strict JSON: NaN is written as null
    assert "NaN" not in text
    back = PlanStore.from_json(text, "plans.json")
    for kind in (MISSION, FENCE, RALLY):
        same_items(back.get(kind), store.get(kind))
        assert back.version(kind) == store.version(kind)
    assert math.isnan(back.get(MISSION)[1].param4)


@pytest.mark.parametrize("mangle, words", [
    (lambda t: t[: len(t) // 2], "not valid JSON"),
    (lambda t: "[]", "not a plan store"),
    (lambda t: t.replace('"alt_m"', '"alt"', 1), "unknown ['alt']"),
    (lambda t: t.replace('"lat_deg": 47.', '"lat_deg": 97.', 1), "INVALID_PARAM5_X"),
    (lambda t: t.replace('"seq": 1,', '"seq": "1",', 1), "seq has the wrong type"),
    (lambda t: t.replace("null", "NaN", 1), "NaN is not JSON"),
    (lambda t: t.replace('"version": 2', '"version": -2', 1), "version must be"),
])
def test_corrupt_or_hand_edited_json_is_refused_naming_the_source(mangle, words):
    text = mangle(filled_store().to_json())
    with pytest.raises(ValueError) as e:
        PlanStore.from_json(text, "/var/lib/uav/plans.json")
    assert "/var/lib/uav/plans.json" in str(e.value) and words in str(e.value)


def test_a_stored_plan_too_big_for_the_new_capacity_is_refused():
    text = filled_store().to_json()
    with pytest.raises(ValueError, match="plans.json: mission plan refused: MAV_MISSION_NO_SPACE"):
        PlanStore.from_json(text, "plans.json", max_items={MISSION: 3})
