"""Control-surface layouts: the shared mixing (uavmath.surfaces), the simulator's airframe layout,
the autopilot's SERVOn_FUNCTION mixer, and what a user sees when the two do not match."""
import math
from importlib import resources

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.mission import MISSION
from autopilot.params import Params
from autopilot.services.param_service import ParamService
from autopilot.vehicle import Autopilot
from harness.lockstep import Lockstep
from harness.plan import mission
from sitl.airframe import DEFAULT_AIRFRAME, load_airframe
from sitl.simulator import DEFAULT_HOME, Simulator
from uavmath.surfaces import CONVENTIONAL, ELEVON, LAYOUTS, mix, mix_normalised, unmix, unmix_coefficients

CONVENTIONAL_PARAMS = {"SERVO1_FUNCTION": 4, "SERVO2_FUNCTION": 19}
angle = st.floats(-0.5, 0.5)


@pytest.mark.parametrize("layout", LAYOUTS.values(), ids=LAYOUTS)
@given(e=angle, a=angle)
def test_unmix_undoes_mix(layout, e, a):
    assert unmix(layout, *mix(layout, e, a)) == pytest.approx((e, a), abs=1e-15)


def test_the_layouts_signs_and_the_elevon_unmixing_is_the_papers_exactly():
    e, a = 0.1, 0.02
    assert mix(ELEVON, e, a) == (e + a, e - a)         # left = e + a (+ aileron: left down), right = e - a
    assert mix(CONVENTIONAL, e, a) == (a, e)           # channel 1 aileron, 2 elevator
    assert unmix_coefficients(ELEVON) == (0.5, 0.5, 0.5, -0.5)  # de = (l + r)/2, da = (l - r)/2
    l, r = 0.3, -0.1234567
    assert unmix(ELEVON, l, r) == (0.5 * (l + r), 0.5 * (l - r))  # bit for bit


def test_normalised_mix_gives_elevator_priority_where_a_surface_carries_both():
    travel = 0.4
    assert mix_normalised(ELEVON, 0.1, 0.1, travel) == pytest.approx((0.5, 0.0))
    # full elevator leaves an elevon no travel for aileron ...
    assert mix_normalised(ELEVON, 0.5, 0.2, travel) == (1.0, 1.0)
    # ... and some elevator leaves the rest: e 0.3 -> aileron clipped to 0.1
    assert mix_normalised(ELEVON, 0.3, 0.2, travel) == pytest.approx((1.0, 0.5))
    # separate surfaces: each gets its whole travel
    assert mix_normalised(CONVENTIONAL, 0.5, 0.2, travel) == pytest.approx((0.5, 1.0))
    assert mix_normalised(CONVENTIONAL, -0.1, -0.9, travel) == pytest.approx((-1.0, -0.25))


@pytest.fixture
def conventional_airframe(tmp_path):
    """The paper's aircraft with its two surfaces wired as aileron and elevator."""
    text = resources.files("sitl.data").joinpath(DEFAULT_AIRFRAME).read_text(encoding="utf-8")
    assert 'layout = { value = "elevon"' in text
    path = tmp_path / "conventional.toml"
    path.write_text(text.replace('layout = { value = "elevon"', 'layout = { value = "conventional"'))
    return load_airframe(path)


def _fly_straight(airframe, params, seconds=8.0):
    """Trimmed at 18 m/s, 100 m up, then AUTO to a waypoint 3 km straight ahead at that height:
    (worst |roll| deg, worst |pitch| deg, worst height change m, crashed, the simulator)."""
    sim = Simulator(airframe, seed=3)
    sim.start_in_trim(18.0, altitude_agl=100.0)
    ap = Autopilot(Params({**params, "AHRS_EKF_TYPE": 10}))   # a start in mid-air: on the truth
    assert ap.plans.replace(MISSION, mission(DEFAULT_HOME, (mavlink.MAV_CMD_NAV_WAYPOINT, 3000, 0, 100.0))) == []
    ls = Lockstep(sim, ap)
    ls.run(0.2)
    assert ap.set_mode(M.AUTO)[0] and ap.arm()[0]
    h0 = -sim.truth().pos_ned[2]
    roll = pitch = dh = 0.0
    for _ in range(round(seconds * 50)):
        ls.step()
        tr = sim.truth()
        roll = max(roll, abs(math.degrees(tr.euler[0])))
        pitch = max(pitch, abs(math.degrees(tr.euler[1])))
        dh = max(dh, abs(-tr.pos_ned[2] - h0))
        if sim.crashed:
            break
    return roll, pitch, dh, sim.crashed, sim


def test_conventional_airframe_with_conventional_servo_functions_flies_as_the_elevon_one(conventional_airframe):
    roll, pitch, dh, crashed, sim = _fly_straight(conventional_airframe, CONVENTIONAL_PARAMS)
    assert not crashed and roll < 5.0 and pitch < 15.0 and dh < 10.0
    # The same aircraft, only wired differently: the same flight (to the servos' rounding).
    *_, elevon = _fly_straight(None, {})
    assert sim.x[:13] == pytest.approx(elevon.x[:13], abs=1e-4)


@pytest.mark.parametrize("wired", ["elevon airframe, conventional servo functions",
                                   "conventional airframe, elevon servo functions"])
def test_servo_functions_that_do_not_match_the_airframe_depart_from_level_flight(wired, conventional_airframe):
    airframe, params = ((None, CONVENTIONAL_PARAMS) if wired.startswith("elevon")
                        else (conventional_airframe, {}))
    roll, pitch, dh, crashed, _ = _fly_straight(airframe, params)
    assert crashed or roll > 60.0 or dh > 30.0


def test_vehicle_outputs_follow_the_servo_functions():
    p = Params()
    ap = Autopilot(p)
    assert (p["SERVO1_FUNCTION"], p["SERVO2_FUNCTION"]) == (77, 78)  # ElevonLeft, ElevonRight
    assert ap.output_layout.elevator_share == ELEVON.elevator_share
    p.set("SERVO1_FUNCTION", 4)
    p.set("SERVO2_FUNCTION", 19)
    ap.step(0.0)  # a parameter change is looked up at the next step
    assert ap.output_layout.aileron_share == CONVENTIONAL.aileron_share
    assert ap.output_layout.elevator_share == CONVENTIONAL.elevator_share


def test_param_set_of_a_servo_function_the_mixer_cannot_serve_is_refused_and_keeps_its_value():
    svc = ParamService(Params(), 1, 1, on_set=lambda n, v: None)
    out = svc.handle(mavlink.MAVLink_param_set_message(1, 1, b"SERVO1_FUNCTION", 33.0,
                                                       mavlink.MAV_PARAM_TYPE_INT32), 0.0)
    [m] = out  # the old value is the answer
    assert (m.param_id, m.param_value) == ("SERVO1_FUNCTION", 77.0)
    assert svc.params["SERVO1_FUNCTION"] == 77
    [(sev, text)] = svc.events
    assert sev == mavlink.MAV_SEVERITY_WARNING and "SERVO1_FUNCTION: 33 is not one of 0, 4, 19, 77, 78" in text
    [m] = svc.handle(mavlink.MAVLink_param_set_message(1, 1, b"SERVO1_FUNCTION", 4.0,
                                                       mavlink.MAV_PARAM_TYPE_INT32), 0.0)
    assert m.param_value == 4.0 and svc.params["SERVO1_FUNCTION"] == 4


def test_servo_output_raw_reports_channels_1_and_2_as_the_hil_controls_and_no_pulse_when_disabled():
    from autopilot.services.gcs import GcsSession, VehicleHub
    from autopilot.services.telemetry import SENDERS
    from autopilot.vehicle import Actuators
    ap = Autopilot()
    ls = Lockstep(Simulator(seed=1), ap)
    ls.run(1.0)
    hub = VehicleHub(ap, 0.0)
    hub.take_hil(None, ls.ap_link.last_sensor)
    hub.actuators = Actuators(0.2, -0.3, 0.5, False)
    session = GcsSession(hub, 0.0)
    m = SENDERS["SERVO_OUTPUT_RAW"](session)
    assert (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw) == (1600, 1350, 0, 1500)
    ap.params.set("SERVO2_FUNCTION", 0)
    m = SENDERS["SERVO_OUTPUT_RAW"](session)
    assert (m.servo1_raw, m.servo2_raw) == (1600, 0)
