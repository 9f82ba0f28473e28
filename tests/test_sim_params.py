"""SIM_ parameters: set on the vehicle, relayed over the HIL link, acting in the simulated world."""
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from autopilot.params import BY_NAME, ParamError
from harness.inprocess import airborne
from sitl.faults import resting_voltage
from sitl.hil import SimLink
from sitl.simulator import Simulator
from sitl.state import I_CHARGE
from uavlink.sim_params import SIM_PARAMS


def loiter(seconds=0.2):
    ls = airborne(M.LOITER)
    ls.run(seconds)
    return ls


def sim_texts(ls):
    return [t for _, t in ls.ap.events if t.startswith("SIM: ")]


def test_every_sim_param_is_a_vehicle_parameter_with_its_type():
    for p in SIM_PARAMS:
        row = BY_NAME[p.name]
        assert (row.default, row.min, row.max, row.type.name) == (p.default, p.min, p.max, p.type)


def test_defaults_describe_the_default_simulator():
    sim = Simulator()
    for p in SIM_PARAMS:
        if p.name != "SIM_WIND_DIR":  # no wind: its direction is ArduPilot's default
            assert sim.sim_params.values[p.name] == pytest.approx(p.default), p.name


def test_wind_speed_set_in_flight_changes_the_wind_and_the_drift():
    calm, windy = airborne(M.FBWA), airborne(M.FBWA)  # wings level, no navigation: the air carries it
    windy.ap.params.set("SIM_WIND_SPD", 8.0)
    windy.ap.params.set("SIM_WIND_DIR", 270.0)  # from the west: blows east
    calm.run(20.0)
    windy.run(20.0)
    wn, we, _ = windy.sim.truth().wind_ned
    assert (wn, we) == pytest.approx((0.0, 8.0), abs=1e-9)
    assert calm.sim.truth().wind_ned[:2] == (0.0, 0.0)
    assert "SIM: SIM_WIND_SPD=8" in sim_texts(windy) and "SIM: SIM_WIND_DIR=270" in sim_texts(windy)
    # the track drifts downwind, by tens of metres in the 20 s (FBWA's heading hold turns part of it away)
    drift = windy.sim.truth().pos_ned[1] - calm.sim.truth().pos_ned[1]
    assert drift > 0.4 * 8.0 * 20.0


def test_same_settings_same_flight():
    runs = []
    for _ in range(2):
        ls = loiter()
        ls.ap.params.set("SIM_WIND_SPD", 5.0)
        ls.ap.params.set("SIM_WIND_TURB", 6.0)
        ls.run(10.0)
        runs.append(ls.sim.x)
    assert runs[0] == runs[1]


def test_gps_disable_stops_the_fix():
    ls = loiter(2.0)
    assert ls.ap_link.last_gps is not None and ls.ap_link.last_gps.fix_type == 3
    fixes = ls.ap_link.gps_fixes
    ls.ap.params.set("SIM_GPS_DISABLE", 1)
    ls.run(5.0)
    assert ls.ap_link.gps_fixes <= fixes + 2  # those already in flight (the latency) arrive
    assert ls.ap_link.last_gps is None        # no GPS after AP_GPS's 4 s
    assert not ls.sim.crashed                 # flown on the truth (AHRS_EKF_TYPE 10 semantics)
    ls.ap.params.set("SIM_GPS_DISABLE", 0)
    ls.run(1.0)
    assert ls.ap_link.last_gps is not None and ls.ap_link.gps_fixes > fixes + 2


def test_gps_glitch_and_satellites_show_in_the_fix():
    ls = loiter(1.0)
    before = ls.ap_link.last_gps
    ls.ap.params.set("SIM_GPS_GLITCH_X", 0.001)  # ~111 m north
    ls.ap.params.set("SIM_GPS_NUMSATS", 6)
    ls.run(1.0)
    g = ls.ap_link.last_gps
    assert g.satellites == 6
    truth = ls.sim.truth()
    assert g.lat_deg - truth.lat_deg == pytest.approx(0.001, abs=1e-4)
    assert before.satellites == 12


def test_engine_failure_stops_the_thrust_and_the_aircraft_descends():
    ls = loiter(2.0)
    h0 = -ls.sim.truth().pos_ned[2]
    ls.ap.params.set("SIM_ENGINE_FAIL", 4)  # output channel 3, the motor; SIM_ENGINE_MUL 0
    ls.run(20.0)
    t = ls.sim.truth()
    assert t.throttle > 0.5          # the autopilot asks for thrust ...
    assert t.thrust_n < 0.05         # ... and the stopped motor gives none
    assert -t.pos_ned[2] < h0 - 20.0
    assert "SIM: SIM_ENGINE_FAIL=4" in sim_texts(ls)


def test_airspeed_failure_and_baro_drift_show_in_the_readings():
    ls = loiter(1.0)
    ls.ap.params.set("SIM_ARSPD_FAIL", 1)
    ls.ap.params.set("SIM_BARO_DRIFT", 2.0)
    ls.run(1.0)
    s = ls.ap_link.last_sensor
    assert abs(s.diff_pressure_pa) < 20.0  # bias and noise only: ~200 Pa at 18 m/s
    # the baro reads 2 m/s x the simulator's time higher than the truth
    err = s.pressure_alt_m - (ls.sim.truth().alt_m)
    assert err == pytest.approx(2.0 * ls.sim.time_s, abs=8.0)


def test_refused_value_keeps_the_old_one_and_the_simulator_is_not_told():
    ls = loiter()
    sent = []
    real = ls.ap_link.actuator_frame
    ls.ap_link.actuator_frame = lambda act: sent.append(real(act)) or sent[-1]
    with pytest.raises(ParamError):
        ls.ap.params.set("SIM_WIND_SPD", 500.0)
    ls.run(1.0)
    assert ls.ap.params["SIM_WIND_SPD"] == 0.0
    assert not ls.ap_link.sim_pending and b"SIM_WIND_SPD" not in b"".join(sent)
    assert ls.sim.sim_params.values["SIM_WIND_SPD"] == 0.0


def test_the_simulator_refuses_what_is_out_of_its_range():
    sim = Simulator()
    assert sim.set_sim_param("SIM_WIND_SPD", math.nan) == 0.0
    assert sim.set_sim_param("SIM_ENGINE_MUL", 3.0) == 0.0
    assert math.isnan(sim.set_sim_param("SIM_NO_SUCH", 1.0))


def test_a_restarted_simulator_gets_the_current_values():
    ls = loiter()
    ls.ap.params.set("SIM_WIND_SPD", 6.0)
    ls.run(1.0)
    # a new simulator (its time starts again) after the link was lost
    sim = Simulator(seed=3)
    sim.start_in_trim(18.0, altitude_agl=150.0)
    ls.sim, ls.sim_link = sim, SimLink()
    ls.ap_link.new_timeline()
    ls.run(1.0)
    assert sim.sim_params.values["SIM_WIND_SPD"] == 6.0
    assert math.hypot(*sim.truth().wind_ned[:2]) == pytest.approx(6.0)
    assert sim_texts(ls).count("SIM: SIM_WIND_SPD=6") == 2


def test_battery_voltage_reinitialises_the_charge():
    ls = loiter(1.0)
    ls.ap.params.set("SIM_BATT_VOLTAGE", 15.0)
    ls.run(0.5)
    t = ls.sim.truth()
    assert 0.05 < t.battery_remaining < 0.9
    ls.ap.params.set("SIM_BATT_CAP_AH", 5.0)  # re-initialised from SIM_BATT_VOLTAGE in the new pack
    ls.run(0.5)
    assert ls.sim.af.batt_C == 5.0
    assert resting_voltage(ls.sim.af, ls.sim.x[I_CHARGE]) == pytest.approx(15.0, abs=0.05)
    assert ls.sim.truth().battery_remaining != t.battery_remaining


def test_mag_offsets_and_imu_noise_reach_the_readings():
    quiet, ls = loiter(1.0), loiter(1.0)   # the same flight twice, one with the faults
    ls.ap.params.set("SIM_MAG1_OFS_X", 205.0)  # 200 mGauss more hard iron
    ls.ap.params.set("SIM_GYR1_RND", 30.0)
    quiet.run(1.0)
    ls.run(1.0)
    s, q = ls.ap_link.last_sensor, quiet.ap_link.last_sensor
    assert q.mag[0] - s.mag[0] == pytest.approx(200e-7, abs=20e-7)  # (the flights part a little in 1 s)
    assert max(abs(a - b) for a, b in zip(s.gyro, q.gyro)) > 0.05   # the gyro noise on top of the turn


def test_sim_table_in_expectations_is_read(tmp_path):
    from gcs_tools.fly import load_expectations, vehicle_params
    p = tmp_path / "m.expect.toml"
    p.write_text('[params]\nWP_RADIUS = 30\n[sim]\nWIND_SPD = 4\nSIM_GPS_NUMSATS = 8\n')
    assert vehicle_params(load_expectations(p)) == {"WP_RADIUS": 30, "SIM_WIND_SPD": 4, "SIM_GPS_NUMSATS": 8}


@pytest.mark.slow
def test_sim_wind_set_over_two_processes(tmp_path):
    """A pymavlink ground station sets SIM_WIND_SPD on a running stack: the vehicle answers, the
    simulator confirms ("SIM: SIM_WIND_SPD=7") and the WIND the vehicle reports follows."""
    from pymavlink import mavutil

    from harness.stack import Stack, free_port
    port = free_port()
    with Stack("max", [f"udpin:127.0.0.1:{port}"], [], str(tmp_path), quiet=True):
        m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
        m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert m.wait_heartbeat(timeout=60) is not None
        m.mav.param_set_send(1, 1, b"SIM_WIND_SPD", 7.0, mav.MAV_PARAM_TYPE_REAL32)
        got = m.recv_match(type="PARAM_VALUE", condition="PARAM_VALUE.param_id=='SIM_WIND_SPD'",
                           blocking=True, timeout=30)
        assert got is not None and got.param_value == 7.0
        text = m.recv_match(type="STATUSTEXT", condition="'SIM: SIM_WIND_SPD' in STATUSTEXT.text",
                            blocking=True, timeout=30)
        assert text is not None and text.text == "SIM: SIM_WIND_SPD=7"
