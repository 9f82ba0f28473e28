"""The analysis commands as a user runs them: `uav-sitl trim|modes|bench`."""
import json
import subprocess
import sys

import pytest


def run(*args):
    return subprocess.run([sys.executable, "-m", "sitl", *args], capture_output=True, text=True, timeout=120)


def test_trim_json_has_the_documented_fields():
    p = run("trim", "--airspeed", "18", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for key in ("alpha_deg", "elevator_deg", "aileron_deg", "throttle", "thrust_N", "motor_rad_s",
                "current_A", "power_W", "endurance_min"):
        assert isinstance(d[key], float), key
    assert 0 < d["throttle"] < 1 and d["elevator_deg"] < 0


def test_trim_turn_and_climb_and_table():
    p = run("trim", "--airspeed", "18", "--climb-deg", "3", "--turn-radius", "-80")
    assert p.returncode == 0 and "alpha" in p.stdout and "endurance" in p.stdout


def test_modes_json_is_complete():
    p = run("modes", "--airspeed", "18", "--json")
    assert p.returncode == 0, p.stderr
    m = json.loads(p.stdout)["modes"]
    assert set(m) == {"short_period", "phugoid", "roll", "dutch_roll", "spiral"}
    for mode in m.values():
        assert {"real", "imag"} <= set(mode["eigenvalue"])
        assert "natural_frequency_rad_s" in mode and "damping" in mode
    assert "time_constant_s" in m["spiral"] and "time_constant_s" in m["roll"]


def test_bench_prints_rate_and_realtime_factor():
    p = run("bench", "--seconds", "1", "--repeats", "1", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["steps_per_s"] > 0 and d["realtime_factor"] == pytest.approx(d["steps_per_s"] / d["physics_rate_hz"])


@pytest.mark.parametrize("args, message", [
    (("trim", "--airspeed", "nan"), "airspeed"),
    (("trim", "--airspeed", "18", "--turn-radius", "2"), "turn radius"),
    (("--airframe", "/nonexistent.toml", "trim", "--airspeed", "18"), "/nonexistent.toml"),
])
def test_bad_arguments_get_a_clear_error(args, message):
    p = run(*args)
    assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr


def test_infeasible_trim_exits_nonzero_with_reason():
    p = run("trim", "--airspeed", "8")
    assert p.returncode == 1 and "NO:" in p.stdout


def test_bench_times_the_codec_on_the_traffic_a_mission_really_exchanges():
    """`uav-gcs bench` splits an exchange's time: the MAVLink codec's part (uavlink.wire, and
    pymavlink's alone beside it) is measured on the recorded frames of the bench mission, three
    messages an exchange (HIL_STATE_QUATERNION, HIL_SENSOR, HIL_ACTUATOR_CONTROLS) plus
    BATTERY_STATUS at 5 Hz and HIL_GPS at its rate."""
    from analysis.bench import mavlink_cost
    r = mavlink_cost(seconds=4.0, passes=1)
    assert 3.1 < r["messages_per_exchange"] < 3.4, r
    assert r["decode"] > 0 and r["pack"] > 0 and r["total"] == r["decode"] + r["pack"]
    assert r["pymavlink_total"] == r["pymavlink_decode"] + r["pymavlink_pack"] > 0
