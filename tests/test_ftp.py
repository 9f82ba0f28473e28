"""MAVLink FTP as ArduPilot serves it (GCS_FTP.cpp): @PARAM/param.pck in sessions, with reads,
bursts and ArduPilot's NAK codes; through a ground-station session, sans I/O."""
import errno
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.params import TABLE, Params
from autopilot.services import firmware
from autopilot.services.ftp import Err, Op, Packet, SESSION_KILL_S, SESSION_TIMEOUT_S, _arduPilot_crc32
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.vehicle import Autopilot
from test_param_pck import decode_param_pck

GCS = (255, 190)
PCK = b"@PARAM/param.pck"


def vehicle(params: dict | None = None) -> GcsSession:
    s = GcsSession(VehicleHub(Autopilot(Params(params or {})), 0.0), 0.0)
    s.tick(0.0)  # the banner at start: heard
    return s


def exchange(s: GcsSession, op: Packet, now: float = 1.0, target=(1, 1), source=GCS) -> list[Packet]:
    """One request from a ground station; the FTP replies addressed back to it."""
    gcs = mav.MAVLink(None, srcSystem=source[0], srcComponent=source[1])
    req = gcs.file_transfer_protocol_encode(0, *target, list(op.pack()))
    msgs = [m for m in mav.MAVLink(None).parse_buffer(s.receive(req.pack(gcs), now)) or []
            if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    assert all((m.target_system, m.target_component) == source for m in msgs)
    return [Packet.parse(bytes(m.payload)) for m in msgs]


def request(seq, session, opcode, data=b"", size=None, offset=0) -> Packet:
    return Packet(seq, session, opcode, len(data) if size is None else size, 0, False, offset, data)


def nak_code(reply: Packet) -> list[int]:
    assert reply.opcode == Op.NACK and reply.size == len(reply.data[:reply.size])
    return list(reply.data[:reply.size])


def open_pck(s, session=0, seq=1, name=PCK, now=1.0) -> Packet:
    (reply,) = exchange(s, request(seq, session, Op.OPEN_FILE_RO, name), now)
    return reply


def burst(s, session, offset, size, seq=10, now=1.0) -> list[Packet]:
    return exchange(s, request(seq, session, Op.BURST_READ_FILE, size=size, offset=offset), now)


def download(s, size: int, session: int = 0) -> bytes:
    """The whole file by bursts, continuing where a burst ended without the end of the file."""
    assert open_pck(s, session).opcode == Op.ACK
    data, offset, seq = b"", 0, 10
    while True:
        replies = burst(s, session, offset, size, seq)
        for r in replies:
            if r.opcode == Op.ACK:
                assert r.offset == len(data)
                data += r.data[:r.size]
        seq = replies[-1].seq + 1
        if replies[-1].opcode == Op.NACK:
            assert nak_code(replies[-1]) == [Err.END_OF_FILE]
            return data
        offset = len(data)


def test_open_answers_the_size_estimate_with_the_next_sequence_number_and_the_banner():
    s = vehicle()
    reply = open_pck(s, session=3, seq=41)
    assert (reply.seq, reply.session, reply.opcode, reply.size, reply.req_opcode) == (42, 3, Op.ACK, 4, Op.OPEN_FILE_RO)
    assert struct.unpack("<I", reply.data[:4])[0] == len(TABLE) * 12
    texts = [m.text for m in mav.MAVLink(None).parse_buffer(s.tick(1.1)) or [] if m.get_type() == "STATUSTEXT"]
    assert texts == firmware.banner()


@pytest.mark.parametrize("size", [239, 110, 80, 0])
def test_a_burst_read_of_the_whole_file_decodes_to_every_parameter(size):
    s = vehicle({"WP_RADIUS": 42.0})
    data = download(s, size)
    num, total, got = decode_param_pck(data)
    assert num == total == len(TABLE) and got["WP_RADIUS"][1] == 42.0 and got["SYSID_THISMAV"][1] == 1


def test_a_burst_has_consecutive_sequence_numbers_and_ends_complete_then_end_of_file():
    s = vehicle()
    open_pck(s)
    replies = burst(s, 0, 0, 80, seq=20)
    assert [r.seq for r in replies] == list(range(21, 21 + len(replies)))
    data_packets, eof = replies[:-1], replies[-1]
    assert all(r.size == 80 and not r.burst_complete for r in data_packets[:-1])
    assert data_packets[-1].burst_complete and data_packets[-1].size < 80
    assert nak_code(eof) == [Err.END_OF_FILE] and eof.offset == sum(r.size for r in data_packets)
    assert [r.offset for r in data_packets] == [80 * i for i in range(len(data_packets))]


def test_with_defaults_as_qgroundcontrol_and_mavproxy_ask():
    s = vehicle({"WP_RADIUS": 42.0})
    assert open_pck(s, name=PCK + b"?withdefaults=1").opcode == Op.ACK
    data = b""
    for r in burst(s, 0, 0, 239):
        data += r.data[:r.size] if r.opcode == Op.ACK else b""
    _, _, got = decode_param_pck(data)
    assert got["WP_RADIUS"][1:] == (42.0, 20.0) and got["ALT_P"][2] is None


def test_read_file_gap_fills_at_the_same_size_and_other_sizes_fail_with_einval():
    s = vehicle()
    open_pck(s)
    whole = b"".join(r.data[:r.size] for r in burst(s, 0, 0, 80) if r.opcode == Op.ACK)
    (r,) = exchange(s, request(30, 0, Op.READ_FILE, size=80, offset=160))
    assert (r.opcode, r.offset, r.data[:r.size]) == (Op.ACK, 160, whole[160:240])
    (r,) = exchange(s, request(31, 0, Op.READ_FILE, size=50, offset=160))
    assert nak_code(r) == [Err.FAIL_ERRNO, errno.EINVAL]
    (r,) = exchange(s, request(32, 0, Op.READ_FILE, size=80, offset=len(whole) + 10))
    assert nak_code(r) == [Err.END_OF_FILE]


def test_a_repeated_request_gets_the_same_reply_again():
    s = vehicle()
    first = open_pck(s, seq=5)
    again = open_pck(s, seq=5)  # the client lost the reply: the same, not "a file is open"
    assert again == first and again.opcode == Op.ACK


def test_a_second_open_on_a_session_fails_until_it_is_terminated():
    s = vehicle()
    open_pck(s, seq=1)
    assert nak_code(open_pck(s, seq=3)) == [Err.FAIL]
    (r,) = exchange(s, request(5, 0, Op.TERMINATE_SESSION))
    assert (r.opcode, r.req_opcode, r.seq) == (Op.ACK, Op.TERMINATE_SESSION, 6)
    assert open_pck(s, seq=7).opcode == Op.ACK
    (r,) = exchange(s, request(9, 0, Op.RESET_SESSIONS))
    assert r.opcode == Op.ACK
    (r,) = exchange(s, request(11, 0, Op.READ_FILE, size=80))
    assert nak_code(r) == [Err.FILE_NOT_FOUND]  # reset: no file open


def test_an_open_abandoned_for_longer_than_the_session_timeout_may_open_again():
    s = vehicle()
    open_pck(s, seq=1, now=1.0)
    assert open_pck(s, seq=3, now=1.0 + SESSION_TIMEOUT_S + 0.1).opcode == Op.ACK


def test_sessions_are_limited_and_an_active_one_is_not_taken_over():
    s = vehicle()
    for session in range(5):
        assert open_pck(s, session=session, seq=2 * session).opcode == Op.ACK
    assert nak_code(open_pck(s, session=9, seq=20, now=1.5)) == [Err.NO_SESSIONS_AVAILABLE]
    # once the oldest has been quiet for the timeout, it is taken over
    assert open_pck(s, session=9, seq=22, now=1.0 + SESSION_TIMEOUT_S + 0.1).opcode == Op.ACK


def test_idle_sessions_are_closed():
    s = vehicle()
    open_pck(s, seq=1)
    (r,) = exchange(s, request(3, 0, Op.READ_FILE, size=80), now=1.0 + SESSION_KILL_S + 1)
    assert nak_code(r) == [Err.FILE_NOT_FOUND]


@pytest.mark.parametrize("name, code", [
    (b"@PARAM/other.pck", [Err.FILE_NOT_FOUND]),
    (b"/APM/params.parm", [Err.FILE_NOT_FOUND]),
    (b"@PARAM/param.pck?start=65535", [Err.FAIL_ERRNO, errno.EINVAL]),
    (b"@PARAM/param.pck?withdefaults=3", [Err.FAIL_ERRNO, errno.EINVAL]),
])
def test_open_refusals_are_arduplanes(name, code):
    assert nak_code(open_pck(vehicle(), name=name)) == code


def test_a_path_whose_length_is_not_its_size_is_invalid_data_size():
    (r,) = exchange(vehicle(), request(1, 0, Op.OPEN_FILE_RO, PCK, size=4))
    assert nak_code(r) == [Err.INVALID_DATA_SIZE]
    (r,) = exchange(vehicle(), request(1, 0, Op.OPEN_FILE_RO, PCK + b"\0", size=len(PCK) + 1))
    assert r.opcode == Op.ACK  # the size may count the terminating NUL
    (r,) = exchange(vehicle(), request(1, 0, Op.READ_FILE, size=240))
    assert nak_code(r) == [Err.INVALID_DATA_SIZE]


def test_reads_without_an_open_file():
    s = vehicle()
    for opcode in (Op.READ_FILE, Op.BURST_READ_FILE, Op.WRITE_FILE):
        (r,) = exchange(s, request(1, 4, opcode, size=80))
        assert nak_code(r) == [Err.FILE_NOT_FOUND], opcode


@pytest.mark.parametrize("opcode, data, code", [
    (Op.CREATE_FILE, b"/APM/x.txt", [Err.FAIL_ERRNO, errno.EROFS]),
    (Op.OPEN_FILE_WO, PCK, [Err.FAIL_ERRNO, errno.EROFS]),
    (Op.CREATE_DIRECTORY, b"/APM", [Err.FAIL_ERRNO, errno.EROFS]),
    (Op.CREATE_DIRECTORY, b"@PARAM", [Err.FILE_EXISTS]),
    (Op.REMOVE_FILE, PCK, [Err.FAIL_ERRNO, errno.EROFS]),
    (Op.REMOVE_FILE, b"/nothing", [Err.FILE_NOT_FOUND]),
    (Op.REMOVE_DIRECTORY, b"@PARAM", [Err.FAIL_ERRNO, errno.EROFS]),
    (Op.RENAME, PCK + b"\0/x.pck", [Err.FAIL_ERRNO, errno.EROFS]),
    (Op.RENAME, b"/a\0/b", [Err.FILE_NOT_FOUND]),
    (Op.RENAME, b"/only-one", [Err.INVALID_DATA_SIZE]),
])
def test_the_files_are_read_only(opcode, data, code):
    (r,) = exchange(vehicle(), request(1, 0, opcode, data))
    assert nak_code(r) == code


def test_truncate_and_unknown_opcodes_fail_with_arduplanes_debug_text():
    s = vehicle()
    for seq, opcode in ((1, Op.TRUNCATE_FILE), (3, 77)):
        (r,) = exchange(s, request(seq, 0, opcode, b"/x"))
        assert nak_code(r) == [Err.FAIL] and r.req_opcode == opcode
    texts = [m.text for m in mav.MAVLink(None).parse_buffer(s.tick(2.0)) or [] if m.get_type() == "STATUSTEXT"]
    assert texts == ["Unsupported FTP: 12", "Unsupported FTP: 77"]


def test_none_is_acked_and_replies_from_a_client_are_not_answered():
    s = vehicle()
    (r,) = exchange(s, request(65535, 2, Op.NONE))
    assert (r.opcode, r.seq, r.session) == (Op.ACK, 0, 2)  # seq wraps
    assert exchange(s, request(8, 0, Op.NACK, bytes([1]))) == []
    assert exchange(s, request(8, 0, Op.ACK)) == []


def test_list_directory():
    s = vehicle()
    (r,) = exchange(s, request(1, 0, Op.LIST_DIRECTORY, b"/"))
    assert (r.opcode, r.data[:r.size]) == (Op.ACK, b"D@PARAM\0")
    (r,) = exchange(s, request(3, 0, Op.LIST_DIRECTORY, b"/", offset=1))
    assert nak_code(r) == [Err.END_OF_FILE]
    (r,) = exchange(s, request(5, 0, Op.LIST_DIRECTORY, b"@PARAM"))
    assert nak_code(r) == [Err.FILE_NOT_FOUND]


def test_crc32_is_arduplanes_over_64_byte_reads():
    s = vehicle()
    (r,) = exchange(s, request(1, 0, Op.CALC_FILE_CRC32, PCK))
    from autopilot.services.param_pck import Query, pack
    assert r.opcode == Op.ACK and struct.unpack("<I", r.data[:4])[0] == _arduPilot_crc32(pack(Params(), Query(), 64))
    assert _arduPilot_crc32(b"123456789") == 0x2DFD2D88  # CRC-32 with no inversion at either end


def test_requests_for_another_system_or_component_are_not_answered():
    s = vehicle()
    assert exchange(s, request(1, 0, Op.OPEN_FILE_RO, PCK), target=(7, 1)) == []
    assert exchange(s, request(1, 0, Op.OPEN_FILE_RO, PCK), target=(1, 154)) == []


def test_two_clients_sessions_are_their_own():
    s = vehicle()
    assert open_pck(s, session=0).opcode == Op.ACK
    (r,) = exchange(s, request(1, 0, Op.OPEN_FILE_RO, PCK), source=(250, 1))
    assert r.opcode == Op.ACK  # another client's session 0
