"""The EKF (autopilot/estimation/ekf, docs/ekf.md) on the simulator's sensors, in-process, no sockets."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as C

from autopilot.estimation import EkfEstimator, TruthEstimator, estimator_for
from autopilot.estimation.ekf.core import Filter
from autopilot.hil import HilLink
from autopilot.params import Params
from autopilot.services.telemetry import send_ekf_status_report
from autopilot.vehicle import Autopilot
from harness.inprocess import fly, summarize
from harness.plan import mission, square
from sitl.sensors import MAG_HARD_IRON_T
from sitl.simulator import DEFAULT_HOME
from uavmath.geodesy import geodetic_to_ned, ned_to_geodetic
from uavmath.rotations import wrap_pi


def errors(ekf: EkfEstimator, truth, home) -> tuple[float, float, float]:
    """Attitude (deg, the largest Euler error), horizontal position (m) and wind (m/s) errors."""
    e = ekf._last
    att = max(abs(wrap_pi(a - b)) for a, b in zip(e.euler, truth.euler))
    n, e_, _ = geodetic_to_ned(home, e.lat_deg, e.lon_deg, e.alt_m)
    wn, we, _ = ekf.wind_ned()
    return (math.degrees(att), math.hypot(n - truth.pos_ned[0], e_ - truth.pos_ned[1]),
            math.hypot(wn - truth.wind_ned[0], we - truth.wind_ned[1]))


SQUARE = square(DEFAULT_HOME, side=400, alt=60.0, laps=5, land=False)


def fly_alongside(ekf: EkfEstimator, seconds: float, feed=None, seed=3):
    """The autopilot flies a square on the truth while the EKF runs on the same decoded readings
    (it aligns at rest before the launch); `feed(t, readings)` may alter what the EKF is given.
    Returns the flight and [(t, attitude deg, position m, wind m/s)] errors."""
    out = []

    def step(ls):
        r = ls.ap_link.last_sensor
        r = feed(r.time_s, r) if feed is not None else r
        if ekf.estimate(None, r) is not None:
            out.append((r.time_s, *errors(ekf, ls.sim.truth(), ls.sim.home)))
        return ls.sim.time_s >= seconds
    flight = fly(SQUARE, seed=seed, wind=(4.0, 250.0, 0.0), max_s=seconds, stop_when=step)
    return flight.lockstep, out


@pytest.mark.slow
def test_the_filter_converges_from_a_wrong_attitude_and_gyro_bias():
    ekf = EkfEstimator(MAG_HARD_IRON_T)
    spoilt = []

    def feed(t, r):
        if ekf.filter is not None and not spoilt and t > 20.0:   # aligned, flying: now spoil it
            f = ekf.filter
            f.q = (math.cos(0.25), 0.1, 0.0, math.sin(0.25) * 0.99)   # about 30 deg of yaw, 11 of roll
            f.bg[:] = (0.02, -0.02, 0.02)                             # 1.1 deg/s per axis
            f.cov[:] = Filter(f.tuning, f.q, f.v, f.p).cov   # as a filter started now
            spoilt.append(t)
        return r
    ls, out = fly_alongside(ekf, 60.0, feed=feed)
    start = next(i for i, o in enumerate(out) if o[0] > spoilt[0])
    assert out[start + 1][1] > 10.0      # spoilt indeed
    late = [o for o in out if o[0] > 50.0]
    assert max(o[1] for o in late) < 2.0       # attitude within 2 deg 30 s later
    assert max(o[2] for o in late) < 3.0       # position within 3 m
    bias_err = np.degrees(np.abs(ekf.filter.bg - np.array(ls.sim.sensors.gyro_bias)))
    assert bias_err.max() < 0.3, bias_err      # deg/s, from 1.1 wrong


def test_a_gps_outage_drifts_boundedly_and_resets_cleanly_at_return():
    ekf = EkfEstimator(MAG_HARD_IRON_T)
    lost = (30.0, 50.0)

    def feed(t, r):
        return r._replace(gps_new=False) if lost[0] <= t < lost[1] else r
    ls, out = fly_alongside(ekf, 56.0, feed=feed)
    before = max(o[2] for o in out if 15.0 < o[0] < lost[0])
    during = max(o[2] for o in out if lost[0] <= o[0] < lost[1])
    after = [o[2] for o in out if o[0] > lost[1] + 1.5]
    assert before < 3.0
    assert during < 60.0, during   # dead reckoning on airspeed and wind for 20 s
    assert ekf.resets == 1         # a GPS back after longer than the retry time: one reset to it
    assert max(after) < 4.0, max(after)
    assert ekf.status().flags & C.EKF_POS_HORIZ_ABS


def test_innovation_gating_rejects_a_50_m_gps_glitch():
    ekf = EkfEstimator(MAG_HARD_IRON_T)
    glitch = (30.0, 35.0)
    flags = []

    def feed(t, r):
        if glitch[0] <= t < glitch[1] and r.gps is not None:
            g = r.gps
            lat, lon, alt = ned_to_geodetic(ekf.origin, *np.add(geodetic_to_ned(ekf.origin, g.lat_deg, g.lon_deg,
                                                                                  g.alt_m), (50.0, 0.0, 0.0)))
            r = r._replace(gps=g.__class__(g.time_s, lat, lon, alt, g.vel_ned, g.eph_m, g.epv_m))
            if r.gps_new and t > glitch[0] + 0.5:
                flags.append(ekf.status())
        return r
    _, out = fly_alongside(ekf, 40.0, feed=feed)
    assert max(o[2] for o in out if o[0] >= glitch[0]) < 3.0   # the 50 m never reached the estimate
    assert all(s.flags & C.EKF_GPS_GLITCHING and s.pos_horiz > 1.0 for s in flags)
    assert ekf.resets == 0 and not ekf.gps_rejected


def test_ahrs_ekf_type_chooses_the_estimator_and_status_report_follows_it():
    p = Params()
    assert p["AHRS_EKF_TYPE"] == 3                         # the EKF, as on a real ArduPlane
    assert isinstance(estimator_for(p), EkfEstimator)
    ap = Autopilot(p)
    link = HilLink(ap)
    assert isinstance(link.estimator, EkfEstimator) and ap.ekf is link.estimator

    class Hub:
        pass

    class Link:
        hub = Hub()
    Link.hub.ap = ap
    msg = send_ekf_status_report(Link)
    assert msg.flags == C.EKF_UNINITIALIZED      # nothing aligned yet
    p.set("AHRS_EKF_TYPE", 10)
    link._choose_estimator()
    assert isinstance(link.estimator, TruthEstimator) and ap.ekf is None
    assert isinstance(estimator_for(p), TruthEstimator)


@pytest.mark.slow
def test_a_short_mission_on_the_ekf_flies_as_on_the_truth():
    items = mission(DEFAULT_HOME, (C.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0), (C.MAV_CMD_NAV_WAYPOINT, 300, 0, 50.0),
                    (C.MAV_CMD_NAV_WAYPOINT, 300, 300, 50.0), (C.MAV_CMD_NAV_WAYPOINT, 0, 300, 50.0))
    done = lambda ls: 4 in ls.ap.reached  # noqa: E731
    truth = summarize(fly(items, seed=1, wind=(5.0, 270.0, 0.0), max_s=200, stop_when=done), items)
    ekf = EkfEstimator(MAG_HARD_IRON_T)
    errs = []

    def watch(ls):
        if ekf._last is not None and not ls.sim.truth().on_ground and ls.sim.time_s > 10.0:
            errs.append(errors(ekf, ls.sim.truth(), ls.sim.home))
        return done(ls)
    f = fly(items, seed=1, wind=(5.0, 270.0, 0.0), max_s=200, stop_when=watch, estimator=ekf)
    on_ekf = summarize(f, items)
    att, pos, wind = (max(e[i] for e in errs) for i in range(3))
    print(f"\ntruth: xtrack rms {truth['xtrack_rms_m']:.2f} m alt rms {truth['alt_err_rms_m']:.2f} m; "
          f"EKF: xtrack rms {on_ekf['xtrack_rms_m']:.2f} m alt rms {on_ekf['alt_err_rms_m']:.2f} m; "
          f"estimation errors max: attitude {att:.2f} deg, position {pos:.2f} m, wind {wind:.2f} m/s")
    assert on_ekf["waypoints_reached"] == truth["waypoints_reached"] == 4 and not f.sim.crashed
    assert on_ekf["xtrack_rms_m"] < truth["xtrack_rms_m"] + 2.0
    assert on_ekf["alt_err_rms_m"] < truth["alt_err_rms_m"] + 2.0
    # 4.05 deg worst since the takeoff climbs as ArduPlane's (pitching for airspeed, up to 20 deg
    # at full throttle): yaw just after the push-over, before the first turn makes it observable
    # against the magnetometer's unlearnt hard iron (it was under 3 at a fixed 15 deg)
    assert att < 5.0 and pos < 3.0 and wind < 1.5
