"""One sender per telemetry message (autopilot/services/telemetry.py): every message a ground
station can get from the streams, REQUEST_MESSAGE or the heartbeat has exactly one, and each
packs into a frame a ground station decodes as that message."""
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.services import telemetry
from autopilot import modes as M
from autopilot.services.gcs import MSG_NAMES, GcsSession, VehicleHub
from autopilot.services.streams import STREAMS
from autopilot.services.telemetry import SENDERS, sender
from autopilot.vehicle import Actuators, Autopilot
from harness.lockstep import Lockstep
from sitl.simulator import Simulator

STREAMED = {name for stream in STREAMS for name in stream.messages}


@pytest.fixture(scope="module")
def located_session():
    """A session over a vehicle with a state and a home, and actuator output to report, in a
    mode that navigates (ArduPlane sends no NAV_CONTROLLER_OUTPUT in MANUAL), with a gimbal (the
    gimbal messages say nothing without one)."""
    ap = Autopilot()
    ap.params.set("MNT1_TYPE", 1)
    ls = Lockstep(Simulator(seed=1), ap)
    ls.run(1.0)
    assert ap.set_mode(M.FBWA)[0]
    hub = VehicleHub(ap, 0.0)
    hub.take_hil(None, ls.ap_link.last_sensor)  # as the driver hands over the readings
    hub.actuators = Actuators(0.2, -0.3, 0.5, False)
    return GcsSession(hub, 0.0)


def test_every_message_the_vehicle_sends_on_its_own_has_a_sender():
    assert STREAMED <= set(SENDERS)
    assert {"HEARTBEAT", "AUTOPILOT_VERSION"} <= set(SENDERS)
    assert set(MSG_NAMES.values()) == set(SENDERS)  # what REQUEST_MESSAGE can name


def test_a_second_sender_for_one_message_is_refused():
    with pytest.raises(ValueError, match="ATTITUDE has a sender already"):
        sender("ATTITUDE")(lambda link: None)
    assert SENDERS["ATTITUDE"].__name__ == "send_attitude"


@pytest.mark.parametrize("name", sorted(SENDERS))
def test_each_sender_packs_a_frame_of_its_message(name, located_session):
    msg = SENDERS[name](located_session)
    assert msg is not None and msg.get_type() == name
    frame = msg.pack(mav.MAVLink(None, srcSystem=1, srcComponent=1))
    [decoded] = mav.MAVLink(None).parse_buffer(frame)
    assert decoded.get_type() == name and decoded.get_msgId() == getattr(mav, f"MAVLINK_MSG_ID_{name}")


def test_senders_of_the_aircraft_state_wait_for_a_state_and_a_home():
    s = GcsSession(VehicleHub(Autopilot(), 0.0), 0.0)
    silent = {name for name, send in SENDERS.items() if send(s) is None}
    assert silent == {"ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "GPS_RAW_INT", "VFR_HUD",
                      "NAV_CONTROLLER_OUTPUT", "SERVO_OUTPUT_RAW", "WIND", "EXTENDED_SYS_STATE", "HOME_POSITION",
                      "SIMSTATE", "RAW_IMU", "SCALED_PRESSURE", "VIBRATION", "TERRAIN_REPORT",
                      "AHRS2",   # no reading yet: the DCM has no attitude
                      # no gimbal (MNT1_TYPE 0, ArduPilot's default)
                      "GIMBAL_DEVICE_ATTITUDE_STATUS", "GIMBAL_MANAGER_INFORMATION", "GIMBAL_MANAGER_STATUS"}


def test_autopilot_version_reports_the_capabilities_and_the_system_id(located_session):
    from autopilot.services import firmware
    v = SENDERS["AUTOPILOT_VERSION"](located_session)
    assert v.capabilities == telemetry.CAPABILITIES | mav.MAV_PROTOCOL_CAPABILITY_TERRAIN   # TERRAIN_ENABLE 1
    assert v.uid == firmware.uid(located_session.sysid) != 0
    assert v.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    params = located_session.hub.ap.params
    params.set("TERRAIN_ENABLE", 0)
    try:
        assert SENDERS["AUTOPILOT_VERSION"](located_session).capabilities == telemetry.CAPABILITIES
    finally:
        params.set("TERRAIN_ENABLE", 1)
