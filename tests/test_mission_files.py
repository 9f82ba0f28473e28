"""Mission files: reading, writing and refusing them. Every mission in missions/ is also a
regression test, collected by the project's pytest plugin (harness/pytest_plugin.py, tested in
tests/test_pytest_plugin.py): flown by the two processes in lockstep over UDP with `uav-gcs fly`,
each expectation of its .expect.toml an item. The real files users have are in missions/corpus/
(tests/test_corpus_files.py); the forms no real file in it shows are written out here, after
QGroundControl's, MAVProxy's and pymavlink's readers."""
import json
import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as C

from autopilot.mission import FENCE, RALLY, MissionItem
from gcs_tools.fly import expectations_for
from gcs_tools.missionfile import (MissionFileError, Plan, format_plan_json, format_waypoints, load, parse,
                                   parse_plan_json, parse_text, parse_waypoints)
from harness.plan import fence_box, rally_point, square
from uavmath.geodesy import Home

MISSIONS = sorted(p for p in (Path(__file__).resolve().parent.parent / "missions").iterdir()
                  if p.suffix in (".waypoints", ".plan"))
HOME = Home(-35.363261, 149.165230, 584.0)
ROW0 = "0\t1\t0\t16\t0\t0\t0\t0\t-35.363261\t149.165230\t584.000000\t1"


def test_there_are_at_least_eight_missions_each_with_expectations():
    assert len(MISSIONS) >= 8
    for m in MISSIONS:
        assert expectations_for(m) is not None, m.name


def fields(items: list[MissionItem]) -> list[tuple]:
    """Every field of each item, NaN made comparable."""
    return [tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in vars(it).values()) for it in items]


def test_waypoints_file_round_trip(tmp_path):
    plan = load(MISSIONS[0])
    out = tmp_path / "copy.waypoints"
    out.write_text(format_waypoints(plan.mission))
    assert [(i.command, i.lat_deg, i.alt_m) for i in load(out).mission] == \
           [(i.command, round(i.lat_deg, 8), round(i.alt_m, 8)) for i in plan.mission]


@pytest.mark.parametrize("text, where", [
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t23.1\t113.3\t20\n", "line 2: expected 12 columns"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t23.1\tabc\t20\t1\n",
     r"line 2: column 10 \(longitude\): expected a number"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t23.1\t113.3\t20\t1\n1\t0\t3\t16\t0\t0\t0\t0\t95.0\t113.3\t20\t1\n",
     "INVALID_PARAM5_X"),
    ("hello", "line 1: expected 'QGC WPL 110', a QGroundControl .plan"),
    ("", "empty file"),
    ("QGC WPL 110\n", r"no mission in this file \(nothing\): expected a mission, home first"),
    ("# a comment\nQGC WPL 110\n", "line 1: expected 'QGC WPL 110' as the first line"),
])
def test_malformed_waypoints_refused_naming_the_line(tmp_path, text, where):
    f = tmp_path / "bad.waypoints"
    f.write_text(text)
    with pytest.raises(MissionFileError, match=where):
        load(f)


# --- QGC WPL 110 as ArduPilot, Mission Planner and MAVProxy write it ------------------------------

def test_wpl_spaces_crlf_comments_and_blank_lines():
    text = ("QGC WPL 110\r\n# home\r\n" + ROW0.replace("\t", " ") + "\r\n\r\n"
            "   # indented comment\r\n1 0 3 22 15 0 0 0 0 0 40 1\r\n1\t0\t3\t16\t0\t0\t0\t0\t-35.36\t149.16\t80\t1")
    for t in (text, text.replace("\n1\t0\t3\t16", "\n2\t0\t3\t16")):   # (a repeated 1: numbered in order)
        plan = parse_waypoints(t, "x.txt")
        assert [(it.seq, it.command, it.alt_m) for it in plan.mission] == [(0, 16, 584.0), (1, 22, 40.0), (2, 16, 80.0)]


@pytest.mark.parametrize("row0", [
    "0\t1\t0\t0\t0\t0\t0\t0\t-35.363261\t149.165230\t584\t1",  # Mission Planner: command 0
    "0\t1\t3\t22\t15\t0\t0\t0\t-35.363261\t149.165230\t584\t1",  # a takeoff in row 0, relative frame
])
def test_row_0_is_home_whatever_it_holds(row0):
    (home,) = parse_waypoints(f"QGC WPL 110\n{row0}\n", "x.waypoints").mission
    assert home == MissionItem(0, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL, lat_deg=-35.363261,
                               lon_deg=149.165230, alt_m=584.0)


def test_header_alone_is_an_empty_mission():
    assert parse_waypoints("QGC WPL 110\n", "empty.txt") == Plan()


def test_mavproxy_fence_and_rally_saves_are_fence_and_rally_plans():
    # MAVProxy's `fence save` and `rally save` write QGC WPL 110 from seq 0, with no home row.
    fence = fence_box(HOME, -200, -200, 200, 200)
    assert parse_waypoints(format_waypoints(fence), "fence.txt") == Plan(fence=fence)
    rally = [rally_point(HOME, 100, 0, 60, 0), rally_point(HOME, -100, 50, 80, 1)]
    assert parse_waypoints(format_waypoints(rally), "rally.txt") == Plan(rally=rally)
    mixed = format_waypoints(fence) + format_waypoints([MissionItem(4, 16, 3)]).splitlines()[1] + "\n"
    with pytest.raises(MissionFileError, match=r"fence\.txt: line 6: command MAV_CMD_NAV_WAYPOINT: expected a fence "
                                               r"item \(row 0 is one, so this is a fence file"):
        parse_waypoints(mixed, "fence.txt")


# --- MAVProxy's older fence and rally files -------------------------------------------------------

def test_mavproxy_fence_points():
    text = "# return point, then the polygon closed\n-35.36 149.16\n-35.35 149.15\n-35.35 149.17\n" \
           "-35.37 149.17\n-35.35 149.15\n"
    ret, *vertices = parse_text(text, "fence.txt").fence
    assert (ret.command, ret.lat_deg, ret.lon_deg, ret.mission_type) == (5000, -35.36, 149.16, FENCE)
    assert [(v.command, v.param1, v.lat_deg, v.lon_deg) for v in vertices] == [
        (5001, 3.0, -35.35, 149.15), (5001, 3.0, -35.35, 149.17), (5001, 3.0, -35.37, 149.17)]
    with pytest.raises(MissionFileError, match=r"fence\.txt: 4 points: expected at least 5"):
        parse_text("\n".join(text.splitlines()[:5]), "fence.txt")
    with pytest.raises(MissionFileError, match=r"fence\.txt: line 4: expected 'lat lon', found 3 fields"):
        parse_text(text.replace("-35.35 149.17", "-35.35 149.17 0"), "fence.txt")


def test_mavproxy_rally_points():
    text = "RALLY -35.36 149.16 60 40 0 0\nrally -35.37 149.17 80.5 40 90 1\n"
    assert parse_text(text, "rally.txt") == Plan(rally=[
        MissionItem(0, 5100, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, lat_deg=-35.36, lon_deg=149.16, alt_m=60,
                    mission_type=RALLY),
        MissionItem(1, 5100, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, lat_deg=-35.37, lon_deg=149.17, alt_m=80.5,
                    mission_type=RALLY)])
    with pytest.raises(MissionFileError, match=r"line 2: field 7 \(flags\): expected an integer, got 'x'"):
        parse_text(text.replace("90 1", "90 x"), "rally.txt")


# --- QGroundControl .plan and .mission ------------------------------------------------------------

def plan_json(items: list, **extra) -> str:
    mission = {"version": 2, "firmwareType": 3, "plannedHomePosition": [-35.363261, 149.16523, 584.0], "items": items}
    return json.dumps({"fileType": "Plan", "version": 1, "mission": mission, **extra})


def simple(command: int, frame: int, params: list, **extra) -> dict:
    return {"type": "SimpleItem", "autoContinue": True, "command": command, "frame": frame, "params": params, **extra}


def test_plan_item_in_the_older_form_is_read():
    # The form users reported refused ("expected 7 numbers"): QGroundControl still reads it.
    old = simple(16, 3, [0, 0, 0, None], coordinate=[-35.36, 149.17, 100], doJumpId=1)
    oldest = {"type": "missionItem", "autoContinue": True, "command": 16, "frame": 3, "param1": 5, "param2": 0,
              "param3": 0, "param4": None, "coordinate": [-35.35, 149.18, 110]}
    first, second = parse_plan_json(plan_json([old, oldest]), "x.plan").mission[1:]
    assert (first.lat_deg, first.lon_deg, first.alt_m, first.param1) == (-35.36, 149.17, 100.0, 0.0)
    assert math.isnan(first.param4)
    assert (second.param1, second.alt_m) == (5.0, 110.0) and math.isnan(second.param4)


def test_calculated_above_terrain_asks_the_terrain():
    item = simple(16, 0, [0, 0, 0, None, -35.36, 149.17, None], AltitudeMode=3, Altitude=120,
                  AMSLAltAboveTerrain=None)
    (wp,) = parse_plan_json(plan_json([item]), "x.plan", terrain=lambda lat, lon: 600.0 + lat - lat).mission[1:]
    assert (wp.frame, wp.alt_m) == (C.MAV_FRAME_GLOBAL, 720.0)
    (level,) = parse_plan_json(plan_json([item]), "x.plan").mission[1:]
    assert level.alt_m == 584.0 + 120.0  # the ground level with home
    del item["Altitude"]
    with pytest.raises(MissionFileError, match=r"key mission\.items\[0\]\.Altitude: missing, expected a number"):
        parse_plan_json(plan_json([item]), "x.plan")


def survey(items: list) -> dict:
    return {"type": "ComplexItem", "complexItemType": "survey", "version": 5, "polygon": [],
            "TransectStyleComplexItem": {"version": 1, "Items": items, "VisualTransectPoints": []}}


def test_do_jump_names_a_doJumpId_which_becomes_a_seq():
    # The survey's two items shift the seqs: the loop's first waypoint (doJumpId 4) is seq 4.
    items = [simple(22, 3, [15, 0, 0, None, 0, 0, 40], doJumpId=1),
             survey([simple(16, 3, [0, 0, 0, None, -35.36, 149.16, 60], doJumpId=2),
                     simple(16, 3, [0, 0, 0, None, -35.37, 149.16, 60], doJumpId=3)]),
             simple(16, 3, [0, 0, 0, None, -35.37, 149.17, 60], doJumpId=4),
             simple(16, 3, [0, 0, 0, None, -35.36, 149.17, 60], doJumpId=5),
             simple(177, 2, [4, 2, 0, 0, 0, 0, 0], doJumpId=6)]
    mission = parse_plan_json(plan_json(items), "x.plan").mission
    assert [it.command for it in mission] == [16, 22, 16, 16, 16, 16, 177]
    assert (mission[6].param1, mission[6].param2) == (4.0, 2.0)
    items[-1]["params"][0] = 2  # a survey's own doJumpIds are not targets, as in QGroundControl
    with pytest.raises(MissionFileError, match=r"key mission\.items\[4\]\.params\[0\]: DO_JUMP to doJumpId 2: "
                                               r"expected the doJumpId of a simple item"):
        parse_plan_json(plan_json(items), "x.plan")


@pytest.mark.parametrize("complex_type, message", [
    ("fwLandingPattern", "'fwLandingPattern': a fixed-wing landing pattern is not stored as mission items"),
    ("vtolLandingPattern", "'vtolLandingPattern': a VTOL landing pattern is not stored as mission items"),
    ("Spiral", r"'Spiral': expected \"survey\" or \"CorridorScan\""),
])
def test_complex_items_without_stored_items_are_refused(complex_type, message):
    item = {"type": "ComplexItem", "complexItemType": complex_type, "version": 2}
    with pytest.raises(MissionFileError, match=r"x\.plan: key mission\.items\[0\]\.complexItemType: " + message):
        parse_plan_json(plan_json([item]), "x.plan")


def test_corridor_scan_and_old_survey():
    corridor = {**survey([simple(16, 3, [0, 0, 0, None, -35.36, 149.16, 60])]), "complexItemType": "CorridorScan",
                "version": 2}
    assert len(parse_plan_json(plan_json([corridor]), "x.plan").mission) == 2
    old_survey = {"type": "ComplexItem", "complexItemType": "survey", "version": 3, "grid": {}}
    with pytest.raises(MissionFileError, match=r"key mission\.items\[0\]\.TransectStyleComplexItem: missing: "
                                               r"this survey \(version 3\) stores no mission items"):
        parse_plan_json(plan_json([old_survey]), "x.plan")


def test_geofence_version_2_and_rally_points():
    geofence = {"version": 2, "breachReturn": [-35.36, 149.16, 50],
                "polygons": [
                    {"version": 1, "inclusion": True,
                     "polygon": [[-35.35, 149.15], [-35.35, 149.18], [-35.38, 149.18]]},
                    {"version": 1, "inclusion": False,
                     "polygon": [[-35.36, 149.16], [-35.36, 149.17], [-35.37, 149.17], [-35.37, 149.16]]}],
                "circles": [
                    {"version": 1, "inclusion": False, "circle": {"center": [-35.365, 149.165], "radius": 40}}]}
    rally = {"version": 2, "points": [[-35.361, 149.161, 70]]}
    plan = parse_plan_json(plan_json([], geoFence=geofence, rallyPoints=rally), "x.plan")
    assert [(it.seq, it.command, it.param1, it.lat_deg) for it in plan.fence] == [
        (0, 5000, 0.0, -35.36), (1, 5001, 3.0, -35.35), (2, 5001, 3.0, -35.35), (3, 5001, 3.0, -35.38),
        (4, 5002, 4.0, -35.36), (5, 5002, 4.0, -35.36), (6, 5002, 4.0, -35.37), (7, 5002, 4.0, -35.37),
        (8, 5004, 40.0, -35.365)]
    assert plan.fence[0].alt_m == 50.0
    assert [(r.lat_deg, r.lon_deg, r.alt_m, r.frame) for r in plan.rally] == [(-35.361, 149.161, 70.0, 3)]
    del geofence["polygons"][1]["inclusion"]
    with pytest.raises(MissionFileError, match=r"key geoFence\.polygons\[1\]\.inclusion: missing, "
                                               r"expected true or false"):
        parse_plan_json(plan_json([], geoFence=geofence), "x.plan")


def test_geofence_version_1():
    # QGroundControl 3.2's: one inclusion polygon and a breach return point without altitude.
    geofence = {"version": 1, "breachReturn": [-35.36, 149.16],
                "polygon": [[-35.35, 149.15], [-35.35, 149.18], [-35.38, 149.18]]}
    fence = parse_plan_json(plan_json([], geoFence=geofence), "x.plan").fence
    assert [(it.command, it.lat_deg, it.alt_m) for it in fence] == [
        (5000, -35.36, 0.0), (5001, -35.35, 0.0), (5001, -35.35, 0.0), (5001, -35.38, 0.0)]
    geofence["polygon"] = geofence["polygon"][:2]
    with pytest.raises(MissionFileError, match=r"key geoFence\.polygon: expected at least 3 \[lat, lon\] points, "
                                               r"found 2"):
        parse_plan_json(plan_json([], geoFence=geofence), "x.plan")


def test_mission_file_version_1():
    # QGroundControl 2.x's .mission: home is a mission item, items carry their seq as "id".
    doc = {"MAV_AUTOPILOT": 3, "complexItems": [], "groundStation": "QGroundControl", "version": "1.0",
           "plannedHomePosition": {"id": 0, "type": "missionItem", "coordinate": [47.63, -122.09, 25], "frame": 0,
                                   "command": 16, "autoContinue": True, "param1": 0, "param2": 0, "param3": 0,
                                   "param4": 0},
           "items": [{"autoContinue": True, "command": 16, "coordinate": [47.633, -122.088, 25], "frame": 3, "id": 1,
                      "param1": 0, "param2": 0, "param3": 0, "param4": 0, "type": "missionItem"},
                     {"autoContinue": True, "command": 177, "coordinate": [0, 0, 0], "frame": 2, "id": 2,
                      "param1": 1, "param2": 3, "param3": 0, "param4": 0, "type": "missionItem"}]}
    mission = parse_plan_json(json.dumps(doc), "old.mission").mission
    assert [(it.seq, it.command, it.lat_deg, it.param1) for it in mission] == [
        (0, 16, 47.63, 0.0), (1, 16, 47.633, 0.0), (2, 177, 0.0, 1.0)]
    doc["complexItems"] = [{"type": "survey"}]
    with pytest.raises(MissionFileError, match=r"old\.mission: key complexItems: surveys in this format store no"):
        parse_plan_json(json.dumps(doc), "old.mission")


@pytest.mark.parametrize("doc, message", [
    ("{oops", r"line 1: not valid JSON"),
    ("[1, 2]", r"key \(top level\): expected an object, got an array"),
    ('{"fileType": "GeoFence", "version": 1}', r"key fileType: 'GeoFence': expected \"Plan\""),
    ('{"fileType": "Plan", "version": 2, "mission": {}}', r"key version: 2: expected 1"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": []}}',
     r"key mission\.plannedHomePosition: missing, expected \[lat, lon, alt\]"),
    (plan_json([{"type": "Waypoint"}]), r"key mission\.items\[0\]\.type: 'Waypoint': expected \"SimpleItem\""),
    (plan_json([simple(16, 3.5, [0] * 7)]),
     r"key mission\.items\[0\]\.frame: expected an integer, got the number 3\.5"),
    (plan_json([simple(16, 3, [0] * 7, autoContinue=1)]),
     r"key mission\.items\[0\]\.autoContinue: expected true or false"),
    (plan_json([simple(16, 3, [0] * 6)]), r"key mission\.items\[0\]\.params: expected 7 numbers"),
    (plan_json([], rallyPoints={"version": 2, "points": [[1, 2]]}),
     r"key rallyPoints\.points\[0\]: expected \[lat, lon, alt\], found 2 values"),
])
def test_plan_json_errors_name_the_key(doc, message):
    with pytest.raises(MissionFileError, match=r"^x\.plan: " + message):
        parse_plan_json(doc, "x.plan")


# --- written back, read again the same -----------------------------------------------------------

def a_plan() -> Plan:
    mission = list(square(HOME, laps=3))
    mission[2] = MissionItem(2, 16, 3, 0, 0, 0, math.nan, mission[2].lat_deg, mission[2].lon_deg, 60.0)
    mission.append(MissionItem(len(mission), 16, C.MAV_FRAME_GLOBAL_TERRAIN_ALT, lat_deg=-35.36, lon_deg=149.16,
                               alt_m=90.0, autocontinue=False))
    box = fence_box(HOME, -500, -500, 500, 500)
    fence = [MissionItem(0, 5000, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, lat_deg=-35.3633, lon_deg=149.1652, alt_m=50,
                         mission_type=FENCE)]
    fence += [MissionItem(1 + k, it.command, it.frame, it.param1, lat_deg=it.lat_deg, lon_deg=it.lon_deg,
                          mission_type=FENCE) for k, it in enumerate(box)]
    fence.append(MissionItem(5, 5004, 0, 30.0, lat_deg=-35.3640, lon_deg=149.1660, mission_type=FENCE))
    return Plan(mission, fence, [rally_point(HOME, 300, 0, 80)])


def test_plan_round_trip(tmp_path):
    plan = a_plan()
    out = tmp_path / "copy.plan"
    out.write_text(format_plan_json(plan))
    again = parse(out)
    assert fields(again.mission) == fields(plan.mission)
    assert fields(again.fence) == fields(plan.fence)
    assert fields(again.rally) == fields(plan.rally)
    assert again.mission[-4].command == C.MAV_CMD_DO_JUMP and again.mission[-4].param1 == 2.0


def test_waypoints_round_trip_of_each_plan(tmp_path):
    plan = a_plan()
    for name, items in (("mission", plan.mission), ("fence", plan.fence), ("rally", plan.rally)):
        out = tmp_path / f"{name}.waypoints"
        out.write_text(format_waypoints(items))
        assert fields(getattr(parse(out), name)) == fields(items), name


def test_plan_written_from_a_waypoints_file_reads_the_same(tmp_path):
    plan = parse(MISSIONS[0])
    out = tmp_path / "converted.plan"
    out.write_text(format_plan_json(plan))
    assert fields(parse(out).mission) == fields(plan.mission)
