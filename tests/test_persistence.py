"""Parameter and plan files: round trips, refusal of corrupt files, atomicity under SIGKILL."""
import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import FENCE, MISSION, RALLY, MissionItem, PlanStore
from autopilot.params import TABLE, Params
from autopilot.persistence import (StoreError, atomic_write, format_param_file, load_params,
                                   load_plans, parse_param_file, parse_param_lines, save_params,
                                   save_plans)

ROOT = Path(__file__).resolve().parents[1]


def changed_params():
    p = Params()
    p.set("WP_RADIUS", 35.5)
    p.set("NAV_K_PATH", 0.0123456789)
    p.set("FS_LONG_ACTN", 2)
    p.set("PTCH_LIM_MIN_DEG", -12.25)
    p.set("SYSID_THISMAV", 7)
    return p


# --- parameters ----------------------------------------------------------------------------

def test_params_round_trip_only_non_defaults(tmp_path):
    path = tmp_path / "params.parm"
    p = changed_params()
    save_params(path, p)
    text = path.read_text()
    assert text.startswith("#")
    data = [ln.split() for ln in text.splitlines() if ln and not ln.startswith("#")]
    changed = {"WP_RADIUS", "NAV_K_PATH", "FS_LONG_ACTN", "PTCH_LIM_MIN_DEG", "SYSID_THISMAV"}
    assert [d[0] for d in data] == [d.name for d in TABLE if d.name in changed]  # TABLE order
    assert dict(data)["FS_LONG_ACTN"] == "2"  # integers written as integers
    loaded, warnings = load_params(path)
    assert warnings == []
    assert loaded.as_dict() == p.as_dict()  # exact, 0.0123456789 included
    save_params(path, loaded)
    assert path.read_text() == text  # stable


def test_defaults_save_an_empty_file_that_loads(tmp_path):
    path = tmp_path / "params.parm"
    save_params(path, Params())
    assert all(ln.startswith("#") for ln in path.read_text().splitlines())
    assert load_params(path)[0].as_dict() == Params().as_dict()


def test_missing_file_means_defaults(tmp_path):
    p, warnings = load_params(tmp_path / "nope.parm")
    assert p.as_dict() == Params().as_dict() and warnings == []


@pytest.mark.parametrize("bad_line, why", [
    ("this is garbage", "expected"),
    ("WP_RADIUS", "expected"),
    ("WP_RADIUS twenty", "not a number"),
    ("WP_RADIUS 1_0", "not a number"),
    ("NO_SUCH_PARAM 1", "unknown parameter"),
    ("wp_radius 30", "unknown parameter"),
    ("WP_RADIUS 9999", "outside"),
    ("WP_RADIUS nan", "finite"),
    ("WP_RADIUS -inf", "finite"),
    ("WP_RADIUS 1e999", "finite"),
    ("FS_LONG_ACTN 1.5", "integer"),
    ("1\t1\tWP_RADIUS\t30\t9", "columns"),  # QGC row in a MAVProxy file
    ("A_NAME_LONGER_THAN_16 1", "parameter name"),
])
def test_corrupt_param_file_refused_naming_file_and_line(tmp_path, bad_line, why):
    path = tmp_path / "vehicle.parm"
    path.write_text("# header\nWP_RADIUS 30\n\nALT_P 0.1\n" + bad_line + "\nARSPD_P 0.2\n")
    with pytest.raises(StoreError) as e:
        load_params(path)
    msg = str(e.value)
    assert f"{path}:5:" in msg and why in msg, msg


def test_unreadable_param_file_refused(tmp_path):
    path = tmp_path / "binary.parm"
    path.write_bytes(b"WP_RADIUS 30\n\xff\xfe\x00garbage")
    with pytest.raises(StoreError, match="binary.parm"):
        load_params(path)
    with pytest.raises(StoreError, match="adir"):
        (tmp_path / "adir").mkdir()
        load_params(tmp_path / "adir")


def test_duplicate_name_warns_later_wins(tmp_path):
    path = tmp_path / "dup.parm"
    path.write_text("WP_RADIUS 30\nWP_RADIUS 40\n")
    p, warnings = load_params(path)
    assert p["WP_RADIUS"] == 40
    [w] = warnings
    assert "dup.parm:2" in w and "line 1" in w and "WP_RADIUS" in w


QGC_FILE = """\
# Onboard parameters for Vehicle 1
#
# Stack: ArduPilot
# Vehicle: Fixed Wing
# Version: 4.5.1
# Git Revision: 0123abcd
#
# Vehicle-Id Component-Id Name Value Type
1\t1\tFS_LONG_ACTN\t2\t6
1\t1\tWP_RADIUS\t35.500000000000000000\t9
1\t1\tNAV_K_PATH\t0.012345678918063641\t9
"""


def test_qgc_format_parses_and_loads(tmp_path):
    values = parse_param_file(QGC_FILE, "qgc.params")
    assert values == {"FS_LONG_ACTN": 2.0, "WP_RADIUS": 35.5, "NAV_K_PATH": 0.012345678918063641}
    path = tmp_path / "qgc.params"
    path.write_text(QGC_FILE)
    p, warnings = load_params(path)
    assert p["FS_LONG_ACTN"] == 2 and p["WP_RADIUS"] == 35.5 and warnings == []
    assert [pl.lineno for pl in parse_param_lines(QGC_FILE, "x")] == [9, 10, 11]


def test_qgc_bad_row_refused():
    with pytest.raises(StoreError, match=r"q:2: system id"):
        parse_param_file("# x\nx\t1\tWP_RADIUS\t30\t9\n", "q")
    with pytest.raises(StoreError, match=r"q:1: parameter type"):
        parse_param_file("1\t1\tWP_RADIUS\t30\t99\n", "q")


def test_windows_editor_file_loads(tmp_path):
    path = tmp_path / "edited.parm"
    path.write_bytes("\ufeffWP_RADIUS 30\r\nALT_P 0.05\r\n".encode("utf-8"))
    p, _ = load_params(path)
    assert p["WP_RADIUS"] == 30 and p["ALT_P"] == 0.05


def test_mavproxy_and_mission_planner_formats_parse():
    text = ("# MAVProxy param save\n"
            "WP_RADIUS        35.500000\n"
            "FS_LONG_ACTN,2\n"
            "  ALT_P\t0.05   # inline comment\n"
            "NAV_K_PATH, 1e-2\n")
    assert parse_param_file(text, "m") == {"WP_RADIUS": 35.5, "FS_LONG_ACTN": 2.0, "ALT_P": 0.05,
                                           "NAV_K_PATH": 0.01}


@pytest.mark.parametrize("style", ["mavproxy", "qgc"])
def test_format_round_trips(style):
    values = {"WP_RADIUS": 35.5, "FS_LONG_ACTN": 2.0, "NAV_K_PATH": 0.0123456789,
              "SOME_OTHER_PARAM": -3.25e-7}  # unknown names are written after the known ones
    text = format_param_file(values, style, sysid=3, compid=1)
    assert parse_param_file(text, "t") == values
    names = [pl.name for pl in parse_param_lines(text, "t")]
    assert names == ["NAV_K_PATH", "WP_RADIUS", "FS_LONG_ACTN", "SOME_OTHER_PARAM"]
    if style == "qgc":
        assert text.startswith("# Onboard parameters for Vehicle 3")
        rows = [ln.split("\t") for ln in text.splitlines() if not ln.startswith("#")]
        assert {r[2]: r[4] for r in rows}["FS_LONG_ACTN"] == str(mavlink.MAV_PARAM_TYPE_INT8)  # AP_Int8
        assert {r[2]: r[4] for r in rows}["WP_RADIUS"] == str(mavlink.MAV_PARAM_TYPE_REAL32)
        assert all(r[0] == "3" and r[1] == "1" for r in rows)


def test_format_refuses_what_would_not_read_back():
    with pytest.raises(StoreError, match="finite"):
        format_param_file({"WP_RADIUS": math.nan})
    with pytest.raises(StoreError, match="name"):
        format_param_file({"BAD NAME": 1.0})
    with pytest.raises(ValueError):
        format_param_file({}, style="xml")


def test_every_parameter_at_its_limits_round_trips(tmp_path):
    path = tmp_path / "limits.parm"
    for pick in ("min", "max"):
        p = Params()
        for d in TABLE:
            p.set(d.name, getattr(d, pick))
        save_params(path, p)
        assert load_params(path)[0].as_dict() == p.as_dict()


# --- atomic writes -------------------------------------------------------------------------

CHILD = r"""
import sys
sys.path.insert(0, sys.argv[3])
from autopilot.persistence import atomic_write
path, size = sys.argv[1], int(sys.argv[2])
def content(i):
    return f"{i}\n" + chr(65 + i % 26) * size + f"\n{i} END\n"
i = int(open(path).readline())
print("ready", flush=True)
while True:
    i += 1
    atomic_write(path, content(i))
"""


def _content(i, size):
    return f"{i}\n" + chr(65 + i % 26) * size + f"\n{i} END\n"


def test_sigkill_mid_write_leaves_old_or_new_never_partial(tmp_path):
    size = 2_000_000
    path = tmp_path / "big.txt"
    path.write_text(_content(0, size))
    rng = random.Random(1234)
    deadline = time.monotonic() + 60.0  # a generous bound: on a loaded machine each child starts slowly
    kills = left_tmp = 0
    last = 0
    # at least 5 kills, and on until one has landed mid-write (a temporary file left behind) and
    # some write has completed (every third child lives long enough to finish one, however slow)
    while time.monotonic() < deadline and not (kills >= 5 and left_tmp >= 1 and last > 0):
        child = subprocess.Popen([sys.executable, "-c", CHILD, str(path), str(size), str(ROOT)],
                                 stdout=subprocess.PIPE, text=True)
        try:
            assert child.stdout.readline().strip() == "ready"
            time.sleep(rng.uniform(0.0, 0.04) if kills % 3 else 0.5)
            os.kill(child.pid, signal.SIGKILL)
        finally:
            child.kill()
            child.wait()
            child.stdout.close()
        kills += 1
        text = path.read_text()
        i = int(text.split("\n", 1)[0])
        assert text == _content(i, size), f"partial file after kill {kills}"
        assert i >= last
        last = i
        stale = list(tmp_path.glob(".big.txt.*.tmp"))
        left_tmp += bool(stale)
        for s in stale:
            s.unlink()
    assert kills >= 3
    assert last > 0  # some writes completed
    assert left_tmp >= 1  # and at least one kill landed in the middle of a write


def test_atomic_write_keeps_mode_and_leaves_no_tmp(tmp_path):
    path = tmp_path / "f.txt"
    atomic_write(path, "one\n")
    os.chmod(path, 0o600)
    atomic_write(path, "two ü\n")
    assert path.read_text(encoding="utf-8") == "two ü\n"
    assert (os.stat(path).st_mode & 0o777) == 0o600
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


# --- plans ---------------------------------------------------------------------------------

GLOBAL = mavlink.MAV_FRAME_GLOBAL
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT


def some_plans():
    store = PlanStore()
    lat, lon = 47.397742, 8.545594
    mission = [
        MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, GLOBAL, lat_deg=lat, lon_deg=lon, alt_m=488.0),
        MissionItem(1, mavlink.MAV_CMD_NAV_TAKEOFF, REL, param1=12.0, param4=math.nan, alt_m=50.0,
                    lat_deg=lat, lon_deg=lon),
        MissionItem(2, mavlink.MAV_CMD_NAV_WAYPOINT, REL, alt_m=80.0, lat_deg=lat + 0.003, lon_deg=lon),
        MissionItem(3, mavlink.MAV_CMD_NAV_LAND, REL, alt_m=0.0, lat_deg=lat - 0.002, lon_deg=lon),
    ]
    assert store.replace(MISSION, mission) == []
    rally = [MissionItem(0, mavlink.MAV_CMD_NAV_RALLY_POINT, REL, alt_m=60.0, lat_deg=lat + 0.001,
                         lon_deg=lon + 0.001, mission_type=RALLY)]
    assert store.replace(RALLY, rally) == []
    store.clear(FENCE)
    return store


def test_plans_round_trip(tmp_path):
    path = tmp_path / "plans.json"
    store = some_plans()
    save_plans(path, store)
    loaded = load_plans(path)
    assert loaded.to_json() == store.to_json()
    for kind in (MISSION, FENCE, RALLY):
        assert loaded.version(kind) == store.version(kind)
    assert len(loaded.get(MISSION)) == 4 and math.isnan(loaded.get(MISSION)[1].param4)


def test_missing_plans_file_is_an_empty_store(tmp_path):
    store = load_plans(tmp_path / "none.json")
    assert all(store.get(k) == () for k in (MISSION, FENCE, RALLY))


@pytest.mark.parametrize("mangle", [
    lambda t: t[: len(t) // 2],  # truncated
    lambda t: "garbage",
    lambda t: t.replace('"seq": 2', '"seq": "two"'),
    lambda t: t.replace('"alt_m": 80.0', '"alt_m": NaN'),
    lambda t: t.replace('"command": 21', '"command": 99999'),  # LAND -> unknown command
    lambda t: "",
])
def test_corrupt_plans_file_refused_naming_the_file(tmp_path, mangle):
    path = tmp_path / "plans.json"
    save_plans(path, some_plans())
    text = path.read_text()
    bad = mangle(text)
    assert bad != text
    path.write_text(bad)
    with pytest.raises(StoreError) as e:
        load_plans(path)
    assert str(path) in str(e.value)


def test_plans_file_not_utf8_refused(tmp_path):
    path = tmp_path / "plans.json"
    path.write_bytes(b"\x80\x81{}")
    with pytest.raises(StoreError, match="plans.json"):
        load_plans(path)


def test_a_saved_file_with_arduplane_4_4_airspeed_names_is_read_under_the_4_5_names(tmp_path):
    # ArduPlane 4.5 renamed ARSPD_FBW_MIN/MAX to AIRSPEED_MIN/MAX and converts what it had stored;
    # a state file from before the rename keeps its values the same way.
    f = tmp_path / "params.parm"
    f.write_text("ARSPD_FBW_MIN 13\nARSPD_FBW_MAX 24\n")
    params, warnings = load_params(f)
    assert (params["AIRSPEED_MIN"], params["AIRSPEED_MAX"]) == (13.0, 24.0)
    assert any("ARSPD_FBW_MIN is AIRSPEED_MIN since ArduPlane 4.5" in w for w in warnings)


def test_a_saved_land_airspeed_is_read_as_tecs_land_arspd(tmp_path):
    """This vehicle's LAND_AIRSPEED is ArduPlane's TECS_LAND_ARSPD now; a state file from before keeps its value."""
    f = tmp_path / "params.parm"
    f.write_text("LAND_AIRSPEED 15\n")
    params, warnings = load_params(f)
    assert params["TECS_LAND_ARSPD"] == 15.0
    assert any("LAND_AIRSPEED is TECS_LAND_ARSPD since this vehicle took ArduPlane's name" in w for w in warnings)
