"""Mission files: reading, writing and refusing them. Every mission in missions/ is also a
regression test, collected by the project's pytest plugin (harness/pytest_plugin.py, tested in
tests/test_pytest_plugin.py): flown by the two processes in lockstep over UDP with `uav-gcs fly`,
each expectation of its .expect.toml an item."""
from pathlib import Path

import pytest

from gcs_tools.fly import expectations_for
from gcs_tools.missionfile import MissionFileError, format_waypoints, load, parse_plan_json

MISSIONS = sorted(p for p in (Path(__file__).resolve().parent.parent / "missions").iterdir()
                  if p.suffix in (".waypoints", ".plan"))


def test_there_are_at_least_eight_missions_each_with_expectations():
    assert len(MISSIONS) >= 8
    for m in MISSIONS:
        assert expectations_for(m) is not None, m.name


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
