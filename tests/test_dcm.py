"""The second estimator, DCM (autopilot/estimation/dcm.py), as ArduPlane sends it in AHRS2: pure
on made-up readings, and beside the EKF on the flown track against the simulator's truth."""
from __future__ import annotations

import math

import pytest

from autopilot.estimation.dcm import DcmAhrs
from autopilot.params import Params
from harness.inprocess import fly
from harness.plan import square
from sitl.simulator import DEFAULT_HOME
from uavlink.hil_types import GpsFix, SensorReadings
from uavmath.constants import STANDARD_GRAVITY
from uavmath.geodesy import geodetic_to_ned
from uavmath.magfield import dipole_field_ned

LAT, LON, ALT = DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_m


def at_rest(t: float, heading_deg: float, fix_every: int = 10) -> SensorReadings:
    """Level and still, the compass reading the field for `heading_deg`, a fix every 0.2 s."""
    n, e, d = dipole_field_ned(LAT, LON)
    c, s = math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))
    mag = (c * n + s * e, -s * n + c * e, d)
    step = round(t / 0.02)
    fix = GpsFix(round(step / fix_every) * fix_every * 0.02, LAT, LON, ALT, (0.0, 0.0, 0.0), 1.0, 1.5)
    return SensorReadings(t, (0.0, 0.0, -STANDARD_GRAVITY), (0.0, 0.0, 0.0), mag, 101325.0, 0.0, 288.15,
                          0.0, fix, step % fix_every == 0)


def yaw_deg(d: DcmAhrs) -> float:
    return math.degrees(d.euler[2])


def test_the_first_reading_gives_the_attitude_and_the_compass_heading():
    d = DcmAhrs()
    d.update(at_rest(0.0, 40.0), Params(), armed=False)
    assert abs(d.euler[0]) < 1e-9 and abs(d.euler[1]) < 1e-9
    assert yaw_deg(d) == pytest.approx(40.0, abs=0.01)
    assert not d.location()[3]   # no position before its first correction on a fix
    for k in range(1, 50):
        d.update(at_rest(k * 0.02, 40.0), Params(), armed=False)
    assert yaw_deg(d) == pytest.approx(40.0, abs=0.1)
    lat, lon, alt, has = d.location()
    assert has and (lat, lon) == pytest.approx((LAT, LON)) and alt == pytest.approx(ALT)


def seconds_to_follow(yaw_p: float) -> float:
    """The compass turns 20 deg that the gyro did not see: how long DCM takes to within 5 deg."""
    p = Params()
    p.set("AHRS_YAW_P", yaw_p)
    d = DcmAhrs()
    d.update(at_rest(0.0, 0.0), p, armed=True)
    for k in range(1, 3000):
        d.update(at_rest(k * 0.02, 20.0), p, armed=True)
        if abs(yaw_deg(d) - 20.0) < 5.0:
            return k * 0.02
    return math.inf


def test_ahrs_yaw_p_sets_how_fast_the_compass_corrects_the_heading():
    slow, default, fast = seconds_to_follow(0.1), seconds_to_follow(0.2), seconds_to_follow(0.4)
    assert fast < default < slow < 60.0
    assert slow / fast == pytest.approx(4.0, rel=0.35)   # the proportional gain's ratio


def test_fast_gains_while_disarmed_find_the_heading_sooner():
    p = Params()
    d = DcmAhrs()
    d.update(at_rest(0.0, 0.0), p, armed=False)
    for k in range(1, 100):   # 2 s
        d.update(at_rest(k * 0.02, 20.0), p, armed=False)
    assert abs(yaw_deg(d) - 20.0) < 5.0   # within 2 s, x8 while disarmed ...
    assert seconds_to_follow(0.2) > 2.0   # ... where armed it takes longer


# --- beside the EKF, flown ---------------------------------------------------------------------

ITEMS = square(DEFAULT_HOME, side=500, alt=60.0, laps=1, land=True)


class Recorder:
    """Sets parameters at their times; every half second in flight, DCM's error against the truth."""

    def __init__(self, schedule=()):
        self.schedule = sorted(schedule)
        self.rows = []

    def __call__(self, ls) -> bool:
        t = ls.sim.time_s
        while self.schedule and t >= self.schedule[0][0]:
            _, name, value = self.schedule.pop(0)
            ls.ap.params.set(name, value)
        d = ls.ap.dcm
        if ls.ap.armed and abs(t * 2.0 - round(t * 2.0)) < 1e-6:
            tr = ls.sim.truth()
            lat, lon, alt, has = d.location()
            n, e, _ = geodetic_to_ned(ls.sim.home, lat, lon, alt) if has else (math.nan,) * 3
            err = [math.degrees(abs(math.remainder(a - b, 2 * math.pi))) for a, b in zip(d.euler, tr.euler)]
            self.rows.append(dict(t=t, roll=err[0], pitch=err[1], yaw=err[2], has=has, on_ground=tr.on_ground,
                                  pos=math.hypot(n - tr.pos_ned[0], e - tr.pos_ned[1]), alt=abs(alt - tr.alt_m)))
        return False

    def between(self, t0, t1):
        return [r for r in self.rows if t0 <= r["t"] < t1 and not r["on_ground"]]


def flown(schedule=(), params=None, max_s=400.0):
    rec = Recorder(schedule)
    f = fly(ITEMS, params=params, seed=2, wind=(4.0, 250.0, 1.0), max_s=max_s, stop_when=rec)
    return f, rec


def rms(rows, key):
    return math.sqrt(sum(r[key] ** 2 for r in rows) / len(rows))


@pytest.mark.slow
def test_ahrs2_follows_the_truth_through_a_mission_on_the_ekf():
    f, rec = flown()
    assert f.ap.ekf is not None and "Auto disarmed" in [t for _, t in f.ap.events]
    after_launch = rec.between(20.0, math.inf)
    assert len(after_launch) > 200
    for key, rms_max, max_max in (("roll", 2.0, 6.0), ("pitch", 2.0, 6.0), ("yaw", 2.5, 8.0)):
        assert rms(after_launch, key) < rms_max, key
        assert max(r[key] for r in after_launch) < max_max, key
    assert max(r["pos"] for r in after_launch) < 5.0
    assert max(r["alt"] for r in after_launch) < 3.0
    # the throw: wings level on the compass's heading, then the launch's pitch corrected in flight
    assert max(r["pitch"] for r in rec.between(0.0, 20.0)) < 15.0


@pytest.mark.slow
def test_without_gps_ahrs2_dead_reckons_and_keeps_its_attitude_on_the_airspeed():
    f, rec = flown([(60.0, "SIM_GPS_DISABLE", 1), (90.0, "SIM_GPS_DISABLE", 0)])
    outage = rec.between(62.0, 90.0)
    assert rms(outage, "roll") < 3.0 and rms(outage, "pitch") < 3.0
    assert all(r["has"] for r in outage)
    drift = max(r["pos"] for r in outage)
    assert 3.0 < drift < 80.0   # dead reckoning from airspeed and DCM's wind: it drifts, but not away
    assert max(r["pos"] for r in rec.between(100.0, 140.0)) < 5.0   # the fix is taken again


@pytest.mark.slow
def test_ahrs_gps_use_0_gives_no_position_and_flies_its_attitude_on_the_airspeed():
    p = Params()
    p.set("AHRS_GPS_USE", 0)
    f, rec = flown(params=p, max_s=120.0)
    flying = rec.between(20.0, math.inf)
    assert flying and not any(r["has"] for r in flying)   # AHRS2 then says lat 0, lon 0, as ArduPilot
    assert rms(flying, "roll") < 3.0 and rms(flying, "pitch") < 3.0


def pitch_error_after_the_throw(rp_p: float) -> float:
    """The throw (10 deg nose up) is reset wings level: DCM's mean pitch error over the 10 s after."""
    p = Params()
    p.set("AHRS_RP_P", rp_p)
    _, rec = flown(params=p, max_s=40.0)
    flying = rec.between(0.0, math.inf)
    t0 = flying[0]["t"]
    after = [r["pitch"] for r in flying if t0 <= r["t"] < t0 + 10.0]
    return sum(after) / len(after)


@pytest.mark.slow
def test_ahrs_rp_p_sets_how_fast_the_accelerometers_correct_the_tilt():
    slow, fast = pitch_error_after_the_throw(0.1), pitch_error_after_the_throw(0.4)
    assert fast < 0.7 * slow   # measured: 3.7 and 6.9 deg
