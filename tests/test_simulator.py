"""The simulator executive: ground, launch, crash, servos, battery, sensors and determinism."""
import math
import random
import statistics

import pytest

from sitl.dynamics import I_SURF1
from sitl.simulator import Simulator
from sitl.wind import WindModel
from uavmath.geodesy import geodetic_to_ned


def test_rests_on_the_ground_at_home(af):
    sim = Simulator(af)
    sim.held = False  # the belly contact alone carries it
    t0 = sim.truth()
    sim.advance(30.0)
    t = sim.truth()
    assert t.on_ground and not t.crashed
    assert math.dist(t.pos_ned[:2], t0.pos_ned[:2]) < 0.01
    assert abs(t.lat_deg - sim.home.lat_deg) < 1e-6 and abs(t.alt_m - sim.home.alt_m) < 0.1
    assert t.specific_force[2] == pytest.approx(-9.80665, abs=0.05)  # the ground carries the weight


def test_hand_launch_then_trimmed_controls_fly(af):
    sim = Simulator(af)
    trim_sim = Simulator(af)
    trim_sim.start_in_trim(14.0)
    left, right, thr = (trim_sim.surf1_cmd / af.servo_travel, trim_sim.surf2_cmd / af.servo_travel,
                        trim_sim.throttle)
    sim.set_controls(left, right, 0.8)
    sim.advance(1.0)
    assert sim.hand_launch()
    assert not sim.hand_launch()  # only from rest on the ground
    sim.advance(4.0)
    t = sim.truth()
    assert not t.on_ground and not t.crashed
    assert -t.pos_ned[2] > 2.0 and t.airspeed > 10.0 and t.pos_ned[0] > 30.0


def test_falling_from_height_is_a_crash_with_a_reason(af):
    sim = Simulator(af)
    sim.held = False
    sim.x[2] = -30.0
    sim.x[3] = 0.0
    sim.advance(5.0)
    t = sim.truth()
    assert t.crashed and "sink rate" in t.crash_reason
    frozen = sim.truth().pos_ned
    sim.advance(1.0)
    assert sim.truth().pos_ned == frozen  # not integrated through


def test_gentle_belly_landing_survives(af):
    sim = Simulator(af)
    sim.start_in_trim(12.0, altitude_agl=0.3)
    sim.set_controls(sim.surf1_cmd / af.servo_travel, sim.surf2_cmd / af.servo_travel, 0.0)
    sim.advance(8.0)
    t = sim.truth()
    assert not t.crashed, t.crash_reason
    assert t.on_ground and math.dist(t.vel_ned, (0, 0, 0)) < 0.5


def test_held_until_thrown_even_in_a_gale(af):
    wind = WindModel(random.Random(1), WindModel.steady_from(12.0, 90.0), w20_mps=15.4)
    sim = Simulator(af, wind=wind)
    sim.advance(10.0)
    t = sim.truth()
    assert t.on_ground and not t.crashed and t.pos_ned[:2] == (0.0, 0.0)
    assert sim.sample_sensors().diff_pressure_pa > 0  # the pitot feels the wind meanwhile
    assert sim.hand_launch() and not sim.held
    t = sim.truth()
    # thrown into the wind: the nose points east, where the wind comes from
    assert abs(t.euler[2] - math.pi / 2) < 0.05


def test_a_throw_into_the_wind_is_a_ground_speed_and_the_headwind_adds_airspeed(af):
    """A thrower's arm moves relative to the ground: in a 12 m/s wind the throw leaves the hand
    at the launch speed over the ground and that plus the headwind through the air (it once gave
    the launch speed as airspeed, 1.1 x the stall speed whatever the wind, and a gust at the
    throw stalled it into the ground)."""
    wind = WindModel(random.Random(1), WindModel.steady_from(12.0, 90.0))
    sim = Simulator(af, wind=wind)
    sim.advance(1.0)
    assert sim.hand_launch()
    t = sim.truth()
    assert math.hypot(*t.vel_ned[:2]) == pytest.approx(af.launch_speed * math.cos(af.launch_pitch), rel=1e-6)
    assert t.airspeed == pytest.approx(af.launch_speed + 12.0 * math.cos(af.launch_pitch), rel=0.02)


def test_servo_rate_and_travel_limits(af):
    sim = Simulator(af)
    sim.start_in_trim(18.0)
    sim.set_controls(1.0, 1.0, 0.5)
    start = sim.x[I_SURF1]
    sim.advance(0.02)
    assert sim.x[I_SURF1] - start <= af.servo_rate_limit * 0.02 + 1e-9
    sim.advance(1.0)
    assert sim.x[I_SURF1] == pytest.approx(af.servo_travel, abs=1e-3)
    assert sim.x[I_SURF1] <= af.servo_travel


def test_battery_drains_and_sags(af):
    sim = Simulator(af, battery_charge=0.5)
    sim.start_in_trim(18.0)
    v0 = sim.truth().battery_voltage
    sim.advance(60.0)
    t = sim.truth()
    assert t.battery_used_ah == pytest.approx(0.5 * af.batt_C + t.battery_current * 60 / 3600, rel=0.05)
    assert t.battery_voltage < v0


def test_an_empty_pack_gives_no_thrust(af):
    sim = Simulator(af, battery_charge=0.001)
    sim.set_controls(0, 0, 1.0)
    sim.advance(2.0)
    assert sim.truth().thrust_n == 0.0


def _fly(seed):
    wind = WindModel(random.Random(seed), WindModel.steady_from(5, 90), w20_mps=15.4)
    sim = Simulator(seed=seed, wind=wind)
    sim.start_in_trim(18.0)
    out = []
    for _ in range(100):
        sim.advance(0.02)
        s = sim.sample_sensors()
        out.append((sim.x[:], s.accel, s.gyro, s.abs_pressure_pa, s.gps))
    return out


def test_same_seed_same_flight_bit_for_bit():
    a, b, c = _fly(7), _fly(7), _fly(8)
    assert a == b
    assert a != c


def test_sensors_at_rest(af):
    sim = Simulator(af, seed=3)
    acc, gyro, alt = [], [], []
    for _ in range(500):
        sim.advance(0.01)
        s = sim.sample_sensors()
        acc.append(s.accel[2]); gyro.append(s.gyro[0]); alt.append(s.pressure_alt_m)
    assert statistics.mean(acc) == pytest.approx(-9.80665, abs=4 * af.accel_bias + 0.02)
    assert statistics.stdev(acc) == pytest.approx(af.accel_noise, rel=0.15)
    assert statistics.stdev(gyro) == pytest.approx(af.gyro_noise, rel=0.15)
    assert abs(statistics.mean(gyro) - sim.sensors.gyro_bias[0]) < 0.001
    assert statistics.mean(alt) == pytest.approx(sim.home.alt_m, abs=4.0)  # baro offset is a few m
    # A compass at Guangzhou: field pointing north and down (inclination ~ 30 deg, ~45 uT).
    n, e, d = sim.sensors.field_ned
    assert n > 0 and d > 0 and 20e-6 < math.hypot(n, e, d) < 60e-6
    assert 15 < math.degrees(math.atan2(d, math.hypot(n, e))) < 45


def test_gps_rate_and_latency(af):
    sim = Simulator(af, seed=1)
    sim.start_in_trim(18.0)
    fixes = []
    for _ in range(250):  # 5 s at 50 Hz
        sim.advance(0.02)
        s = sim.sample_sensors()
        if s.gps_new:
            fixes.append((s.time_s, s.gps, sim.truth()))
    assert len(fixes) == pytest.approx(5.0 * af.gps_rate, abs=1)
    for t_arrive, fix, truth in fixes[2:]:
        assert t_arrive - fix.time_s == pytest.approx(af.gps_latency, abs=0.021)
        n, e, _ = geodetic_to_ned(sim.home, fix.lat_deg, fix.lon_deg, fix.alt_m)
        # the fix lags the truth by the latency: 18 m/s * 0.2 s = 3.6 m behind, plus its error
        assert truth.pos_ned[0] - n == pytest.approx(18.0 * af.gps_latency, abs=4 * af.gps_h_sigma + 0.5)


def test_bad_controls_are_refused_and_previous_kept(af):
    sim = Simulator(af)
    sim.set_controls(0.1, 0.2, 0.3)
    with pytest.raises(ValueError, match="throttle"):
        sim.set_controls(0.0, 0.0, math.nan)
    assert sim.throttle == 0.3


def test_physics_rate_floor():
    with pytest.raises(ValueError, match="physics_rate_hz"):
        Simulator(physics_rate_hz=100)


_FLIGHT_SCRIPT = """
import json, random
from sitl import jit
from sitl.simulator import Simulator
from sitl.wind import WindModel
wind = WindModel(random.Random(4), WindModel.steady_from(6.0, 45.0), w20_mps=7.7)
sim = Simulator(wind=wind, seed=4)
sim.start_in_trim(18.0)
sim.set_controls(0.05, -0.02, 0.6)
sim.advance(20.0)
print(json.dumps({"jit": jit.ENABLED, "x": sim.x}))
"""


def test_compiled_and_python_physics_fly_the_same_flight():
    """numba is an accelerator, not a second model: with UAV_SITL_JIT=0 the same functions run as
    Python, and 20 s of turbulent, manoeuvring flight ends in the same state."""
    import json
    import os
    import subprocess
    import sys
    runs = {}
    for flag in ("1", "0"):
        env = {**os.environ, "UAV_SITL_JIT": flag}
        out = subprocess.run([sys.executable, "-c", _FLIGHT_SCRIPT], env=env, capture_output=True,
                             text=True, check=True, timeout=300).stdout
        runs[flag] = json.loads(out.splitlines()[-1])
    assert runs["0"]["jit"] is False
    import importlib.util
    assert runs["1"]["jit"] is (importlib.util.find_spec("numba") is not None)
    fast, slow = runs["1"]["x"], runs["0"]["x"]
    for i, (a, b) in enumerate(zip(fast, slow)):
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), (i, a, b)


def test_steps_advance_and_uneven_chunks_give_the_same_state():
    """The wind updates every 20 ms whatever the caller's step: single steps, one advance and
    uneven chunks (crossing wind steps) fly the same flight."""
    def flown(step_plan):
        wind = WindModel(random.Random(7), WindModel.steady_from(5.0, 200.0), w20_mps=7.7)
        sim = Simulator(wind=wind, seed=7)
        sim.start_in_trim(18.0)
        sim.set_controls(0.1, -0.05, 0.55)
        step_plan(sim)
        return sim.x, sim.steps
    single = flown(lambda s: [s.step() for _ in range(400)])
    whole = flown(lambda s: s.advance(2.0))
    uneven = flown(lambda s: ([s.advance_steps(3) for _ in range(133)], s.advance_steps(1)))
    assert single == whole == uneven


def test_this_wing_has_no_deep_stall_so_no_deep_stall_landing():
    """Why LAND_TYPE 1 (ArduPlane's deep-stall landing, AP_Landing_Deepstall) is not offered: a
    deep stall needs an airframe that trims stalled, nose high, sinking a few m/s. This flying wing,
    elevons full up and the motor off from trimmed flight at 15 m/s, trims at 27 degrees alpha with
    the nose 50-60 degrees down: a steep dive at more than 10 m/s, which the ground check calls an
    impact (its limit is 3 m/s)."""
    s = Simulator()
    s.start_in_trim(15.0, altitude_agl=150.0)
    s.set_controls(-1.0, -1.0, 0.0)       # trailing edges full up
    s.advance(8.0)
    t = s.truth()
    assert math.degrees(t.alpha) > 20.0 and math.degrees(t.euler[1]) < -45.0
    assert t.vel_ned[2] > 10.0 and math.hypot(*t.vel_ned[:2]) < 3.0
