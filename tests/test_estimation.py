"""The autopilot's estimators, and the HIL frames decoded into the contract's SI types for them."""
import math

import pytest

from autopilot.estimation import Estimate, SensedRatesEstimator, TruthEstimator, pitot_airspeed
from autopilot.hil import HilLink
from autopilot.params import Params
from sitl.hil import SimLink
from sitl.simulator import Simulator
from uavlink.hil_types import HilState, SensorReadings
from uavmath.atmosphere import isa
from uavmath.rotations import euler_to_quat

STATE = HilState(12.5, 23.1, 113.3, 120.0, (15.0, -2.0, 0.5), euler_to_quat(0.1, 0.05, 1.2),
                 (0.01, 0.02, -0.03), 17.5)


def readings(gyro=(0.2, -0.1, 0.05), diff_pressure_pa=200.0, pressure_alt_m=118.0):
    return SensorReadings(12.5, (0.0, 0.0, -9.8), gyro, (2e-5, 0.0, 4e-5), 99900.0, diff_pressure_pa,
                          287.0, pressure_alt_m, None, False)


class Recorder:
    """The part of the Autopilot the link talks to, keeping what it was told."""
    armed = False

    def __init__(self):
        self.states = []
        self.params = Params()   # AHRS_EKF_TYPE: which estimator the link builds

    def set_state_geodetic(self, t, lat, lon, alt_amsl, vel, euler, rates, airspeed):
        self.states.append((t, Estimate(lat, lon, alt_amsl, vel, euler, rates, airspeed)))

    def set_battery(self, t, battery):
        pass

    def say(self, severity, text):
        pass


def test_truth_estimator_passes_the_hil_state_through():
    e = TruthEstimator().estimate(STATE, readings())
    assert (e.lat_deg, e.lon_deg, e.alt_m, e.vel_ned, e.rates, e.airspeed) == (
        23.1, 113.3, 120.0, (15.0, -2.0, 0.5), (0.01, 0.02, -0.03), 17.5)
    assert e.euler == pytest.approx((0.1, 0.05, 1.2), abs=1e-12)


def test_sensed_estimator_flies_on_the_gyro_pitot_and_baro():
    est = SensedRatesEstimator()
    first = est.estimate(STATE, readings())
    assert first.rates == (0.2, -0.1, 0.05)
    assert first.airspeed == pytest.approx(math.sqrt(2.0 * 200.0 / isa(120.0)[2]))
    assert first.alt_m == 120.0  # the baro is zeroed at its first reading
    later = est.estimate(STATE, readings(pressure_alt_m=121.5))
    assert later.alt_m == pytest.approx(123.5)  # ... and then moves with it
    truth = TruthEstimator().estimate(STATE, None)
    assert (later.lat_deg, later.lon_deg, later.vel_ned, later.euler) == (
        truth.lat_deg, truth.lon_deg, truth.vel_ned, truth.euler)
    assert SensedRatesEstimator().estimate(STATE, None) == truth  # no readings yet: the truth
    assert pitot_airspeed(-5.0, 0.0) == 0.0  # a pitot reads no reverse flow


def frame(sim, link, sensors=None):
    truth = sim.truth()
    return truth, link.frames(truth, sensors or sim.sample_sensors(truth))


def test_hil_sensor_and_gps_are_decoded_in_si():
    sim, sim_link, ap = Simulator(seed=3), SimLink(), Recorder()
    sim.start_in_trim(18.0)
    link = HilLink(ap)
    sent = None
    while sent is None or not sent.gps_new:  # until a frame carries a GPS fix
        truth = sim.truth()
        sent = sim.sample_sensors(truth)
        assert link.receive(sim_link.frames(truth, sent))
        sim.advance(0.02)
    got = link.last_sensor
    assert got.time_s == pytest.approx(sent.time_s, abs=1e-9)
    for a, b in ((got.accel, sent.accel), (got.gyro, sent.gyro), (got.mag, sent.mag)):
        assert a == pytest.approx(b, rel=1e-6, abs=1e-12)  # float32 fields
    assert got.abs_pressure_pa == pytest.approx(sent.abs_pressure_pa, rel=1e-6)
    assert got.diff_pressure_pa == pytest.approx(sent.diff_pressure_pa, rel=1e-6)
    assert got.temperature_k == pytest.approx(sent.temperature_k, abs=1e-4)
    assert got.pressure_alt_m == pytest.approx(sent.pressure_alt_m, abs=1e-4)
    assert got.gps_new and link.gps_fixes == 1
    fix, want = got.gps, sent.gps
    assert fix.time_s == pytest.approx(want.time_s, abs=1e-6)
    assert (fix.lat_deg, fix.lon_deg) == pytest.approx((want.lat_deg, want.lon_deg), abs=1e-7)
    assert fix.alt_m == pytest.approx(want.alt_m, abs=1e-3)
    assert fix.vel_ned == pytest.approx(want.vel_ned, abs=0.01)
    assert (fix.eph_m, fix.fix_type, fix.satellites) == (want.eph_m, want.fix_type, want.satellites)


def test_the_link_hands_the_autopilot_its_estimators_state():
    sim = Simulator(seed=3)
    sim.start_in_trim(18.0)
    truth = sim.truth()
    sent = sim.sample_sensors(truth)
    data = SimLink().frames(truth, sent)
    plain, sensed = Recorder(), Recorder()
    assert HilLink(plain, estimator=TruthEstimator()).receive(data) and HilLink(sensed, estimator=SensedRatesEstimator()).receive(data)
    (_, p), (_, s) = plain.states[0], sensed.states[0]
    assert p.rates == pytest.approx(truth.rates, rel=1e-6) and p.airspeed == pytest.approx(truth.airspeed, abs=0.01)
    assert s.rates == pytest.approx(sent.gyro, rel=1e-6) and s.rates != p.rates
    assert s.airspeed == pytest.approx(pitot_airspeed(sent.diff_pressure_pa, truth.alt_m), rel=1e-5)
    assert (s.lat_deg, s.lon_deg, s.euler) == (p.lat_deg, p.lon_deg, p.euler)


def test_a_non_finite_hil_sensor_is_dropped_and_counted():
    sim, sim_link, link = Simulator(seed=3), SimLink(), HilLink(Recorder())
    _, data = frame(sim, sim_link)
    link.receive(data)
    good = link.last_sensor
    sim.advance(0.02)
    bad = sim.sample_sensors(sim.truth())._replace(gyro=(math.nan, 0.0, 0.0))
    _, data = frame(sim, sim_link, bad)
    assert link.receive(data)  # the state itself is fine
    assert link.last_sensor == good and link.bad_frames == 1
