"""The vehicle says it is ArduPlane V4.5.7 (official), as ArduPilot encodes it, with ArduPlane's
capabilities that it has, and its banner at boot and whenever ArduPilot sends one."""
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.params import Params
from autopilot.services import firmware
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.vehicle import Autopilot

GCS = (255, 190)


def session(sysid: int = 1) -> GcsSession:
    return GcsSession(VehicleHub(Autopilot(Params({"SYSID_THISMAV": sysid})), 0.0), 0.0)


def send(s: GcsSession, msg, now: float = 1.0) -> list:
    gcs = mav.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    return mav.MAVLink(None).parse_buffer(s.receive(msg.pack(gcs), now)) or []


def command(s: GcsSession, cmd: int, *params: float) -> list:
    p = list(params) + [0.0] * (7 - len(params))
    return send(s, mav.MAVLink_command_long_message(s.sysid, 1, cmd, 0, *p))


def texts(msgs) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def version_of(s: GcsSession):
    [v] = [m for m in command(s, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
           if m.get_type() == "AUTOPILOT_VERSION"]
    return v


def test_flight_sw_version_decodes_as_arduplane_4_5_7_official():
    sw = version_of(session()).flight_sw_version
    assert (sw >> 24, (sw >> 16) & 0xFF, (sw >> 8) & 0xFF, sw & 0xFF) == (4, 5, 7, mav.FIRMWARE_VERSION_TYPE_OFFICIAL)


def test_fields_as_arduplane_sitl_fills_them():
    v = version_of(session())
    assert (v.middleware_sw_version, v.os_sw_version, v.board_version, v.vendor_id, v.product_id) == (0, 0, 0, 0, 0)
    assert bytes(v.flight_custom_version).decode() == firmware.git_hash()
    assert list(v.middleware_custom_version) == [0] * 8 and list(v.os_custom_version) == [0] * 8


def test_capabilities_are_arduplanes_that_this_vehicle_has():
    caps = version_of(session()).capabilities
    for bit in ("PARAM_FLOAT", "MISSION_FLOAT", "MISSION_INT", "COMMAND_INT", "MAVLINK2", "MISSION_FENCE",
                "MISSION_RALLY", "FTP", "TERRAIN"):   # (TERRAIN: TERRAIN_ENABLE 1, as AP_Terrain sets it)
        assert caps & getattr(mav, f"MAV_PROTOCOL_CAPABILITY_{bit}"), bit
    for bit in ("SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET", "COMPASS_CALIBRATION",
                "FLIGHT_TERMINATION", "PARAM_ENCODE_C_CAST"):
        assert not caps & getattr(mav, f"MAV_PROTOCOL_CAPABILITY_{bit}"), bit


def test_uid_is_stable_non_zero_and_differs_between_system_ids():
    a, b = version_of(session(1)).uid, version_of(session(2)).uid
    assert a == version_of(session(1)).uid and a != 0 and b != 0 and a != b


def test_the_hash_is_eight_hex_digits_as_arduPilots_git_version_and_the_project_version_is_installed():
    h = firmware.git_hash()
    assert len(h) == 8 and all(c in "0123456789abcdef" for c in h)
    assert h == firmware.NO_GIT_HASH  # no build step records the checkout's hash
    assert firmware.PROJECT_VERSION != "unknown"


def test_the_banner_is_the_first_thing_a_session_says():
    s = session()
    out = mav.MAVLink(None).parse_buffer(s.tick(0.0)) or []
    assert texts(out)[:2] == firmware.banner()
    assert texts(out)[0] == f"ArduPlane V4.5.7 ({firmware.git_hash()})"
    assert texts(out)[1].startswith("uav-sitl ") and len(texts(out)[1]) <= 50


def test_boot_problems_follow_the_banner():
    hub = VehicleHub(Autopilot(), 0.0)
    hub.problem_at_boot(mav.MAV_SEVERITY_ERROR, "params.json refused: default params")
    out = mav.MAVLink(None).parse_buffer(GcsSession(hub, 0.0).tick(0.0)) or []
    assert texts(out)[:3] == firmware.banner() + ["params.json refused: default params"]


def test_banner_on_param_request_list_and_on_do_send_banner():
    s = session()
    s.tick(0.0)
    out = send(s, mav.MAVLink_param_request_list_message(1, 1))
    assert texts(out) == firmware.banner()
    out = command(s, mav.MAV_CMD_DO_SEND_BANNER)
    [ack] = [m for m in out if m.get_type() == "COMMAND_ACK"]
    assert ack.result == mav.MAV_RESULT_ACCEPTED and texts(out) == firmware.banner()
    assert out.index(ack) < len(out) - 2  # the ack first, then the texts (ArduPilot queues them)


def test_a_param_request_list_for_another_system_gets_no_banner():
    s = session()
    s.tick(0.0)
    assert texts(send(s, mav.MAVLink_param_request_list_message(7, 1))) == []


@pytest.mark.parametrize("param1, result", [(1, mav.MAV_RESULT_ACCEPTED), (0, mav.MAV_RESULT_FAILED)])
def test_request_autopilot_capabilities_needs_param1_1(param1, result):
    out = command(session(), mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, param1)
    [ack] = [m for m in out if m.get_type() == "COMMAND_ACK"]
    assert ack.result == result
    assert any(m.get_type() == "AUTOPILOT_VERSION" for m in out) == (result == mav.MAV_RESULT_ACCEPTED)


def test_flight_sw_version_encoding():
    assert firmware.flight_sw_version() == struct.unpack(">I", bytes([4, 5, 7, 255]))[0]
