"""MAVLink FTP is answered at once with a NAK (no files are served), so a ground station that
tries FTP before the parameter protocol (MAVProxy does) falls back without waiting out a timeout."""
from pymavlink.dialects.v20 import ardupilotmega as mav
from pymavlink.mavftp_op import OP_Ack, OP_Nack, OP_OpenFileRO, OP_ReadFile, OP_ResetSessions, FTP_OP

from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.vehicle import Autopilot

GCS = (255, 190)


def exchange(session, op: FTP_OP, now: float = 1.0):
    """Send one FTP request from a ground station; the FTP replies addressed back to it."""
    gcs = mav.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    req = gcs.file_transfer_protocol_encode(0, 1, 1, list(op.pack().ljust(251, b"\0")))
    out = session.receive(req.pack(gcs), now)
    rx = mav.MAVLink(None)
    msgs = [m for m in (rx.parse_buffer(out) or []) if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    assert all((m.target_system, m.target_component) == GCS for m in msgs)
    return [bytes(m.payload) for m in msgs]


def header(payload: bytes):
    import struct
    return struct.unpack_from("<HBBBBBBI", payload)  # seq, session, opcode, size, req_opcode, ...


def test_open_for_reading_gets_file_not_found_with_the_next_sequence_number():
    s = GcsSession(VehicleHub(Autopilot(), 0.0), 0.0)
    (reply,) = exchange(s, FTP_OP(41, 0, OP_OpenFileRO, 18, 0, 0, 0, bytearray(b"@PARAM/param.pck")))
    seq, session, opcode, size, req_opcode, _, _, _ = header(reply)
    assert (seq, session, opcode, size, req_opcode) == (42, 0, OP_Nack, 1, OP_OpenFileRO)
    assert reply[12] == 10  # FileNotFound


def test_other_requests_unknown_command_and_session_resets_acknowledged():
    s = GcsSession(VehicleHub(Autopilot(), 0.0), 0.0)
    (reply,) = exchange(s, FTP_OP(65535, 3, OP_ReadFile, 0, 0, 0, 0, None))
    seq, session, opcode, _, req_opcode, _, _, _ = header(reply)
    assert (seq, session, opcode, req_opcode, reply[12]) == (0, 3, OP_Nack, OP_ReadFile, 7)  # seq wraps
    (reply,) = exchange(s, FTP_OP(7, 0, OP_ResetSessions, 0, 0, 0, 0, None))
    assert header(reply)[2:5] == (OP_Ack, 0, OP_ResetSessions)
    assert exchange(s, FTP_OP(8, 0, OP_Nack, 1, OP_ReadFile, 0, 0, bytearray([1]))) == []  # a reply: no answer


def test_requests_for_another_system_are_not_answered():
    s = GcsSession(VehicleHub(Autopilot(), 0.0), 0.0)
    gcs = mav.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    op = FTP_OP(1, 0, OP_OpenFileRO, 4, 0, 0, 0, bytearray(b"@SYS"))
    req = gcs.file_transfer_protocol_encode(0, 7, 1, list(op.pack().ljust(251, b"\0")))
    out = mav.MAVLink(None).parse_buffer(s.receive(req.pack(gcs), 1.0)) or []
    assert not [m for m in out if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
