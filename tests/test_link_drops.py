"""The one catch-all a ground-station datagram meets is its session's receive(): a frame that does
not parse and a message whose handling raises are each dropped and counted by reason (the latter
by message type, in the session, the hub's callback and the process's --stats), and the link
answers the next request as before. Unknown requests still get their NAK, not a drop."""
import logging

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.process import AutopilotProcess
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.vehicle import Autopilot
from uavlink.urls import Url

PEER = ("127.0.0.1", 14550)


def client():
    return mav.MAVLink(None, srcSystem=255, srcComponent=190)


def decoded(data: bytes) -> list:
    return mav.MAVLink(None).parse_buffer(data) or []


def of_type(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


def read_param(c) -> bytes:
    return mav.MAVLink_param_request_read_message(1, 1, b"WP_RADIUS", -1).pack(c)


def set_mode(c, mode=10) -> bytes:
    return mav.MAVLink_set_mode_message(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode).pack(c)


def broken_set_mode(*args):
    raise RuntimeError("a bug in a handler")


@pytest.fixture
def link():
    dropped = []
    hub = VehicleHub(Autopilot(), 0.0, on_input_dropped=lambda kind, e: dropped.append((kind, type(e))))
    return GcsSession(hub, 0.0), dropped


def test_a_malformed_datagram_is_counted_unparseable_and_the_link_goes_on(link):
    s, dropped = link
    c = client()
    frame = bytearray(read_param(c))
    frame[-1] ^= 0xFF  # bad CRC
    assert of_type(decoded(s.receive(bytes(frame), 1.0)), "PARAM_VALUE") == []
    assert s.receive(b"hello world", 1.1) == b""  # no MAVLink magic at all
    assert s.bad_frames == 2 and s.handler_errors == 0 and dropped == []
    [value] = of_type(decoded(s.receive(read_param(c), 1.2)), "PARAM_VALUE")
    assert value.param_id == "WP_RADIUS"


def test_a_message_whose_handler_raises_is_dropped_by_type_said_once_and_the_link_goes_on(link):
    s, dropped = link
    s.hub.ap.set_mode = broken_set_mode
    c = client()
    out = decoded(s.receive(set_mode(c), 1.0))
    assert [m.text for m in of_type(out, "STATUSTEXT")] == ["SET_MODE dropped: RuntimeError"]
    assert s.dropped == {"SET_MODE": 1} and s.handler_errors == 1 and s.bad_frames == 0
    assert dropped == [("SET_MODE", RuntimeError)]
    # the same datagram's other message is handled; the warning is not repeated within 10 s
    out = decoded(s.receive(set_mode(c) + read_param(c), 2.0))
    assert len(of_type(out, "PARAM_VALUE")) == 1 and of_type(out, "STATUSTEXT") == []
    assert s.dropped == {"SET_MODE": 2} and len(dropped) == 2


def test_a_bug_inside_the_mission_service_reaches_the_edge_and_the_stored_plan_is_kept(link):
    s, dropped = link
    ap = s.hub.ap

    def broken_replace(kind, items):
        raise KeyError("a bug in validation")

    ap.plans.replace = broken_replace
    c = client()
    [req] = of_type(decoded(s.receive(mav.MAVLink_mission_count_message(1, 1, 1, 0).pack(c), 1.0)),
                    "MISSION_REQUEST")
    item = mav.MAVLink_mission_item_int_message(1, 1, 0, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT, 0, 1,
                                                0, 0, 0, 0, 473977420, 85455940, 50.0, 0)
    out = decoded(s.receive(item.pack(c), 1.1))
    assert of_type(out, "MISSION_ACK") == [] and s.dropped == {"MISSION_ITEM_INT": 1}
    assert ap.plans.get(0) == () and not s.mission_svc.uploading(0)
    assert dropped == [("MISSION_ITEM_INT", KeyError)]


def test_unknown_requests_still_get_their_nak_not_a_drop(link):
    s, dropped = link
    c = client()
    cmd = mav.MAVLink_command_long_message(1, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0).pack(c)
    [ack] = of_type(decoded(s.receive(cmd, 1.0)), "COMMAND_ACK")
    assert (ack.command, ack.result) == (31999, mav.MAV_RESULT_UNSUPPORTED)
    partial = mav.MAVLink_mission_write_partial_list_message(1, 1, 0, 1, 0).pack(c)
    [nak] = of_type(decoded(s.receive(partial, 1.1)), "MISSION_ACK")
    assert nak.type == mav.MAV_MISSION_UNSUPPORTED
    assert s.handler_errors == 0 and s.bad_frames == 0 and dropped == []


class _Endpoint:
    def __init__(self):
        self.url = Url("udpin", "127.0.0.1", 1)
        self.sent = []

    def send(self, data, peer=None):
        if data:
            self.sent.append(data)


def test_the_process_counts_both_reasons_in_its_stats_and_logs_the_traceback(caplog):
    proc = AutopilotProcess(Url("udpin", "127.0.0.1", 1), [], None, None)
    gcs = _Endpoint()
    c = client()
    proc._on_gcs(gcs, b"hello world", PEER)
    proc.ap.set_mode = broken_set_mode
    with caplog.at_level(logging.ERROR, logger="uav-autopilot"):
        proc._on_gcs(gcs, set_mode(c), PEER)
    assert "internal error handling a SET_MODE from a ground station" in caplog.text
    assert "a bug in a handler" in caplog.text  # the traceback's last line
    gcs.sent.clear()
    proc._on_gcs(gcs, read_param(c), PEER)
    assert of_type(decoded(b"".join(gcs.sent)), "PARAM_VALUE")
    s = proc.stats()
    assert s["gcs_bad_frames"] == 1 and s["gcs_dropped_messages"] == {"SET_MODE": 1}
    assert s["internal_errors"] == 1 and s["gcs_handler_errors_open_sessions"] == 1
    assert s["gcs_datagrams"] == 3 and s["gcs_frames"] == 2


def test_a_bug_in_a_hil_step_drops_that_datagram_and_is_counted():
    proc = AutopilotProcess(Url("udpin", "127.0.0.1", 1), [], None, None)

    def broken_step(data, peer):
        raise ZeroDivisionError

    proc._on_hil = broken_step
    proc._on_hil_datagram(b"frame", PEER)
    proc._on_hil_datagram(b"frame", PEER)
    assert proc.stats()["internal_errors"] == 2 and proc.stats()["gcs_dropped_messages"] == {}
