"""Sensor and motor faults set through ArduPilot SITL's SIM_ parameters in the middle of a mission
flown on the EKF (the default estimator), each ended as ArduPlane ends it. Lockstep, in-process:
the same seed flies the same flight."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as C

from harness.inprocess import fly
from harness.plan import square
from sitl.simulator import DEFAULT_HOME

ITEMS = square(DEFAULT_HOME, side=500, alt=60.0, laps=1, land=True)   # about 200 s, landing at home
FAULT_AT = 60.0   # s of simulated time: on the second leg, at 60 m


class Recorder:
    """Sets SIM_ parameters at their times and samples the flight every half second: the truth,
    the EKF's position error, what the EKF reports."""

    def __init__(self, schedule):
        self.schedule = sorted(schedule)
        self.rows = []
        self._grounded_at = None

    def __call__(self, ls) -> bool:
        t = ls.sim.time_s
        while self.schedule and t >= self.schedule[0][0]:
            _, name, value = self.schedule.pop(0)
            ls.ap.params.set(name, value)
        if ls.ap.armed and ls.ap.state is not None and abs(t * 2.0 - round(t * 2.0)) < 1e-6:
            tr, st, ekf = ls.sim.truth(), ls.ap.state, ls.ap.ekf
            self.rows.append(dict(
                t=t, airspeed=tr.airspeed, agl=-tr.pos_ned[2], on_ground=tr.on_ground,
                pos_err=math.hypot(st.pos[0] - tr.pos_ned[0], st.pos[1] - tr.pos_ned[1]),
                glitching=bool(ekf.status().flags & C.EKF_GPS_GLITCHING), fixes=ls.ap_link.gps_fixes,
                arspd_use=ls.ap.params["ARSPD_USE"]))
        # Down in a field after the fault (a stopped motor): nothing more will happen.
        if t > FAULT_AT and ls.sim.truth().on_ground:
            self._grounded_at = self._grounded_at or t
            return t - self._grounded_at > 25.0   # (a landing disarms 20 s after touchdown)
        self._grounded_at = None
        return False

    def between(self, t0, t1):
        return [r for r in self.rows if t0 <= r["t"] < t1]


def flown(schedule, max_s=400.0):
    rec = Recorder(schedule)
    f = fly(ITEMS, seed=2, wind=(4.0, 250.0, 1.0), max_s=max_s, stop_when=rec)
    assert f.ap.ekf is not None, "the default estimator is the EKF"
    return f, rec


def texts(f):
    return [t for _, t in f.ap.events]


def landed(f):
    return not f.ap.armed and not f.sim.crashed and "Auto disarmed" in texts(f)


@pytest.fixture(scope="module")
def clean():
    return flown([])


def test_the_mission_on_the_ekf_lands_and_the_ekf_speaks_as_ekf3(clean):
    f, rec = clean
    assert landed(f) and set(f.ap.reached) >= {1, 2, 3, 4, 5, 6}
    said = texts(f)
    for words in ("EKF3 IMU0 initialised", "EKF3 IMU0 tilt alignment complete",
                  "EKF3 IMU0 MAG0 initial yaw alignment complete", "EKF3 IMU0 origin set",
                  "EKF3 IMU0 is using GPS", "EKF3 IMU0 MAG0 in-flight yaw alignment complete"):
        assert words in said
    assert said.index("EKF3 IMU0 is using GPS") < said.index("Throttle armed")
    assert max(r["pos_err"] for r in rec.rows) < 3.0


def test_gps_lost_for_30_s_dead_reckons_on_airspeed_and_wind_and_the_mission_goes_on(clean):
    f, rec = flown([(FAULT_AT, "SIM_GPS_DISABLE", 1), (FAULT_AT + 30.0, "SIM_GPS_DISABLE", 0)])
    out = rec.between(FAULT_AT + 1.0, FAULT_AT + 30.0)
    assert out[-1]["fixes"] - out[0]["fixes"] == 0            # no fix arrived in the outage
    drift = max(r["pos_err"] for r in out)
    assert drift < 20.0, drift                                 # EKF3 stays aided by the pitot
    back = rec.between(FAULT_AT + 33.0, math.inf)
    assert max(r["pos_err"] for r in back) < 3.0               # reset to the GPS on its return
    assert "EKF3 IMU0 stopped aiding" not in texts(f)          # (airspeed fusion kept it aiding)
    assert landed(f) and set(f.ap.reached) == set(clean[0].ap.reached)


def test_a_50_m_gps_glitch_is_rejected_and_the_track_does_not_jump():
    glitch = 50.0 / 111_320.0   # degrees of latitude
    f, rec = flown([(FAULT_AT, "SIM_GPS_GLITCH_X", glitch), (FAULT_AT + 5.0, "SIM_GPS_GLITCH_X", 0.0)])
    during = rec.between(FAULT_AT + 1.0, FAULT_AT + 5.0)
    assert any(r["glitching"] for r in during)                 # EKF_STATUS_REPORT says so
    assert max(r["pos_err"] for r in rec.between(FAULT_AT, FAULT_AT + 15.0)) < 5.0
    assert landed(f)


def test_a_failed_pitot_is_found_disabled_and_the_mission_flies_on_the_synthetic_airspeed():
    f, rec = flown([(FAULT_AT, "SIM_ARSPD_FAIL", 1)])
    said = texts(f)
    assert said.index("Airspeed sensor 1 warning") < said.index("Airspeed sensor 1 failure. Disabling")
    off = [r["t"] for r in rec.rows if r["arspd_use"] == 0]
    assert off and off[0] < FAULT_AT + 10.0                    # ArduPilot's probability: ~4.4 s of bad checks
    # Until then the loops believed the pitot's zero: full throttle and TECS's underspeed, a dive
    # (ArduPlane's too, with AHRS_WIND_MAX 0 by default); it levels off and flies on.
    assert min(r["agl"] for r in rec.between(FAULT_AT, FAULT_AT + 20.0)) > 3.0
    later = [r for r in rec.rows if r["t"] > off[0] + 10.0 and r["agl"] > 5.0]
    p = f.ap.params
    assert all(p["AIRSPEED_MIN"] - 2.0 < r["airspeed"] < p["AIRSPEED_MAX"] for r in later)
    assert landed(f)


def test_a_stopped_motor_glides_at_the_minimum_airspeed_to_the_ground_without_stalling():
    f, rec = flown([(FAULT_AT, "SIM_ENGINE_FAIL", 4)])
    glide = [r for r in rec.rows if r["t"] > FAULT_AT + 5.0 and r["agl"] > 2.0]
    assert glide and glide[-1]["agl"] < 10.0                   # it came down ...
    stall = 11.2   # m/s, the trimmed stall (airframe)
    assert min(r["airspeed"] for r in glide) > stall + 0.5     # ... flying: TECS's underspeed
    assert not f.sim.crashed
    assert f.ap.armed                                          # ArduPlane does not disarm in AUTO off a LAND


def test_a_gusty_landing_with_the_ekf_height_a_metre_high_stops_on_its_belly():
    """missions/strong_wind armed at a moment whose landing once nosed over: on the ground the EKF's
    baro height read 0.9 m, the flare pushed the nose down to sink on and the motor ran on. The
    flare's pitch floor (LAND_PITCH_DEG) and the touchdown seen as no more sinking stop it."""
    from gcs_tools import missionfile
    plan = missionfile.load(Path(__file__).parent.parent / "missions/strong_wind.waypoints")
    f = fly(plan.mission, seed=9, wind=(8.0, 250.0, 7.7), max_s=600, arm_after_s=1.0 + 0.37 * 6)
    assert landed(f), texts(f)[-6:]
