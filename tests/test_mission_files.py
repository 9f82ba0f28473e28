"""Every mission in missions/ is a regression test: flown by the two processes in lockstep over
UDP with `uav-gcs fly`, its report checked against the mission's expectations file."""
from pathlib import Path

import pytest

from gcs_tools.fly import expectations_for, fly_with_expectations
from gcs_tools.missionfile import MissionFileError, format_waypoints, load, parse_plan_json

MISSIONS = sorted(p for p in (Path(__file__).resolve().parent.parent / "missions").iterdir()
                  if p.suffix in (".waypoints", ".plan"))


def test_there_are_at_least_eight_missions_each_with_expectations():
    assert len(MISSIONS) >= 8
    for m in MISSIONS:
        assert expectations_for(m) is not None, m.name


@pytest.mark.parametrize("mission", MISSIONS, ids=[m.stem for m in MISSIONS])
def test_mission_meets_its_expectations(mission):
    report, failures = fly_with_expectations(mission, expectations_for(mission))
    assert not failures, f"{mission.name}: {failures}; end: {report.end_reason}; last texts {report.statustext[-4:]}"


def test_waypoints_file_round_trip(tmp_path):
    plan = load(MISSIONS[0])
    out = tmp_path / "copy.waypoints"
    out.write_text(format_waypoints(plan.mission))
    assert [(i.command, i.lat_deg, i.alt_m) for i in load(out).mission] == \
           [(i.command, round(i.lat_deg, 8), round(i.alt_m, 8)) for i in plan.mission]


@pytest.mark.parametrize("text, where", [
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t23.1\t113.3\t20\n", "line 2: expected 12 columns"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t23.1\t113.3\t20\t1\n2\t0\t3\t16\t0\t0\t0\t0\t23.1\t113.3\t20\t1\n",
     "line 3: index 2, expected 1"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t23.1\tabc\t20\t1\n", "line 2"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t23.1\t113.3\t20\t1\n1\t0\t3\t16\t0\t0\t0\t0\t95.0\t113.3\t20\t1\n",
     "INVALID_PARAM5_X"),
    ("hello", "neither"),
])
def test_malformed_waypoints_refused_naming_the_line(tmp_path, text, where):
    f = tmp_path / "bad.waypoints"
    f.write_text(text)
    with pytest.raises(MissionFileError, match=where):
        load(f)


def test_plan_json_errors_name_the_key():
    with pytest.raises(MissionFileError, match=r"mission.items\[0\]: type 'ComplexItem'"):
        parse_plan_json('{"fileType": "Plan", "mission": {"plannedHomePosition": [1, 2, 3],'
                        ' "items": [{"type": "ComplexItem"}]}}', "x.plan")
    with pytest.raises(MissionFileError, match="line 1: not valid JSON"):
        parse_plan_json("{oops", "x.plan")
