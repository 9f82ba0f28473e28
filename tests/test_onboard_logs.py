"""Onboard logs: the DataFlash writer read back by pymavlink's DFReader (as MAVExplorer and
mavlogdump.py read ArduPilot's .BIN), the log directory's numbering, and the LOG_* and MAVFTP
services, all without sockets."""
import math
import random
from collections import Counter

import pytest
from pymavlink import mavutil
from pymavlink.DFReader import DFReader_binary
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from autopilot.dataflash import DataFlashWriter
from autopilot.log_store import LogStore
from autopilot.services.ftp import FtpServer, Op, Packet
from autopilot.services.log_service import DATA_LEN, DISARM_TEXT, LogTransfer
from autopilot.params import Params
from harness.inprocess import fly, lockstep
from harness.plan import square
from sitl.simulator import DEFAULT_HOME

TYPES = {"FMT", "UNIT", "MULT", "FMTU", "PARM", "MSG", "MODE", "ATT", "GPS", "BARO", "IMU", "CTUN", "NTUN", "CMD", "BAT", "RCIN", "RCOU", "RCO2", "SIM"}


def _messages(path):
    r = DFReader_binary(str(path))
    out = []
    while (m := r.recv_msg()) is not None:
        out.append(m)
    return out


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """A hand-launched square flown 40 s in lockstep with logs on, the state at every step kept."""
    d = tmp_path_factory.mktemp("logs")
    ls = lockstep(seed=5, params=None)
    ls.__init__(ls.sim, ls.ap, log_dir=d)
    states, fixes = {}, {}
    step = ls.step

    def recording_step():
        step()
        st = ls.ap.state
        if st is not None:
            states[round(st.t * 1e6)] = st
        if ls.ap_link.last_gps is not None:
            fixes[round(ls.ap.state_time * 1e6)] = ls.ap_link.last_gps
    ls.step = recording_step
    assert ls.ap.plans.replace(0, square(DEFAULT_HOME)) == []
    ls.run(1.0)
    assert ls.ap.set_mode(M.AUTO)[0] and ls.ap.arm()[0]
    ls.run(40.0)
    ls.ap.disarm(force=True)
    ls.run(0.1)
    return d, _messages(d / "00000001.BIN"), states, fixes


def test_a_flight_writes_every_message_type_in_arduPilot_s_order(flown):
    d, msgs, _, _ = flown
    assert (d / "LASTLOG.TXT").read_bytes() == b"1\r\n"
    kinds = Counter(m.get_type() for m in msgs)
    assert set(kinds) == TYPES, kinds
    order = [m.get_type() for m in msgs]
    # FMT first (FMT's own first of all), the units (UNIT, MULT, then FMTU, which refers to
    # them), then the parameters, the banner, the mission
    assert order[0] == "FMT" and msgs[0].Name == "FMT"
    first_parm = order.index("PARM")
    head = [k for i, k in enumerate(order[:first_parm]) if i == 0 or k != order[i - 1]]
    assert head == ["FMT", "UNIT", "MULT", "FMTU"]
    assert kinds["FMT"] == len(TYPES) + 2  # (CAM: no shot taken; MNT: no gimbal)
    texts = [m.Message for m in msgs if m.get_type() == "MSG"]
    assert texts[0] == "ArduPlane V4.5.7 (00000000)" and texts[2] == "New mission"
    assert "Throttle armed" in texts and texts[-1] == "Throttle disarmed"
    assert kinds["PARM"] == len(Params().names())
    # 40 s: ATT/IMU at 25 Hz, CTUN at 10 Hz
    assert 990 <= kinds["ATT"] <= 1010 and 395 <= kinds["CTUN"] <= 405


def test_the_simulator_s_truth_is_logged_as_sim_beside_the_ekf_s_att(flown):
    _, msgs, _, _ = flown
    sims = {m.TimeUS: m for m in msgs if m.get_type() == "SIM"}
    atts = [m for m in msgs if m.get_type() == "ATT" and m.TimeUS in sims and m.TimeUS > 3_000_000]
    assert len(atts) > 900
    # the EKF's attitude (ATT) against the truth (SIM): within a few degrees once flying (in the
    # throw's first second the EKF resets to wings level: the launch pitch is 10 deg)
    worst = max(max(abs(a.Roll - sims[a.TimeUS].Roll), abs(a.Pitch - sims[a.TimeUS].Pitch)) for a in atts)
    assert 0.0 < worst < 5.0, worst


def test_values_read_back_as_the_state_had_them(flown):
    _, msgs, states, fixes = flown
    atts = [m for m in msgs if m.get_type() == "ATT"]
    checked = 0
    for m in atts:
        st = states.get(m.TimeUS)
        if st is None:
            continue
        assert m.Roll == pytest.approx(math.degrees(st.roll), abs=0.006)
        assert m.Pitch == pytest.approx(math.degrees(st.pitch), abs=0.006)
        assert m.Yaw == pytest.approx(math.degrees(st.yaw) % 360, abs=0.006)
        checked += 1
    assert checked > 900
    gps = [m for m in msgs if m.get_type() == "GPS"]
    assert gps and all(m.TimeUS in fixes for m in gps)
    for m in gps:
        fix = fixes[m.TimeUS]
        assert m.Lat == pytest.approx(fix.lat_deg, abs=1e-7) and m.Lng == pytest.approx(fix.lon_deg, abs=1e-7)
        assert m.Alt == pytest.approx(fix.alt_m, abs=0.01) and m.Status == 3
    cmds = [m for m in msgs if m.get_type() == "CMD"]
    items = square(DEFAULT_HOME)
    assert [c.CId for c in cmds[:len(items)]] == [it.command for it in items]
    assert cmds[1].Lat == pytest.approx(items[1].lat_deg, abs=1e-7)
    assert [m.Mode for m in msgs if m.get_type() == "MODE"] == [M.AUTO]


def test_dfreader_reads_every_column_s_unit(flown):
    """The units as MAVExplorer and mavlogdump.py show them: DFReader's FMTU handling."""
    d = flown[0]
    r = DFReader_binary(str(d / "00000001.BIN"))
    assert r.unit_lookup["d"] == "deg" and r.unit_lookup["Y"] == "us" and r.mult_lookup["B"] == 0.01
    fmt = {f.name: f for f in r.formats.values()}
    expect = {  # (message, column): unit as DFReader derives it
        ("ATT", "Roll"): "deg", ("ATT", "Yaw"): "degheading", ("IMU", "GyrX"): "rad/s",
        ("IMU", "AccZ"): "m/s/s", ("GPS", "Lat"): "deglatitude", ("GPS", "Alt"): "m",
        ("GPS", "Spd"): "m/s", ("GPS", "GMS"): "ms", ("BARO", "Press"): "Pa", ("BARO", "Temp"): "degC",
        ("CTUN", "As"): "m/s", ("NTUN", "TAlt"): "cm", ("NTUN", "AltErr"): "m", ("BAT", "Volt"): "V",
        ("BAT", "CurrTot"): "mAh", ("BAT", "RemPct"): "%", ("RCOU", "C1"): "us", ("RCIN", "C14"): "us",
        ("CMD", "Alt"): "m", ("PARM", "TimeUS"): "µs", ("MODE", "Mode"): "",
    }
    assert {k: fmt[k[0]].get_unit(k[1]) for k in expect} == expect
    from autopilot.flight_log import FORMATS  # every type this vehicle logs declares its units
    for name, *_ in FORMATS:
        if name in fmt:
            assert fmt[name].units is not None and len(fmt[name].units) == len(fmt[name].columns), name
    # the instance column ('#') is recognised as ArduPilot's multi-instance messages are
    assert fmt["IMU"].instance_field == "I" and fmt["BAT"].instance_field == "Inst"


def test_mavutil_reads_the_bin_as_mavlogdump_does(flown):
    d = flown[0]
    m = mavutil.mavlink_connection(str(d / "00000001.BIN"))
    att = m.recv_match(type="ATT")
    assert att is not None and att.get_type() == "ATT"
    assert m.param("WP_RADIUS") == Params()["WP_RADIUS"]  # the PARM messages, as MAVExplorer shows them


def test_the_same_seed_writes_the_same_bytes(tmp_path):
    logs = []
    for k in range(2):
        d = tmp_path / str(k)
        fly(square(DEFAULT_HOME), seed=3, max_s=15.0, record=False, log_dir=d)
        logs.append((d / "00000001.BIN").read_bytes())
    assert len(logs[0]) > 10_000 and logs[0] == logs[1]


def test_the_in_process_harness_writes_no_logs_unless_asked():
    ls = lockstep()
    assert ls.flight_log is None


def test_the_writer_scales_as_the_format_characters_say(tmp_path):
    path = tmp_path / "x.BIN"
    w = DataFlashWriter(open(path, "wb"), chunk_bytes=64)
    w.define("TST", "QcCeLMbBhHiIfd", "TimeUS,c,C,e,L,M,b,B,h,H,i,I,f,d")
    w.define("TS2", "QnNZqE", "TimeUS,n,N,Z,q,E")
    w.start()
    w.write("TST", 1.5, -12.34, 359.99, -1234.56, -35.3632621, 10, -5, 200, -300, 60000, -70000, 4000000000,
            0.25, 1.0 / 3)
    w.write("TS2", 2.0, "ab", "PARAM_NAME", "some text", -(1 << 40), 123.45)
    w.close()
    msgs = _messages(path)
    (m,) = [m for m in msgs if m.get_type() == "TST"]
    assert m.TimeUS == 1_500_000 and m.c == pytest.approx(-12.34) and m.C == pytest.approx(359.99)
    assert m.e == pytest.approx(-1234.56) and m.L == pytest.approx(-35.3632621, abs=1e-7) and m.M == 10
    assert (m.b, m.B, m.h, m.H, m.i, m.I, m.f, m.d) == (-5, 200, -300, 60000, -70000, 4000000000, 0.25, 1.0 / 3)
    (m,) = [m for m in msgs if m.get_type() == "TS2"]
    assert (m.n, m.N, m.Z, m.q) == ("ab", "PARAM_NAME", "some text", -(1 << 40)) and m.E == pytest.approx(123.45)


# --- the log directory ------------------------------------------------------------------------

def test_new_logs_take_the_next_number_and_reuse_an_empty_newest(tmp_path):
    s = LogStore(tmp_path / "logs")
    assert s.num_logs() == 0 and s.info(1) == (0, 0)
    n, f = s.new_log()
    f.close()
    assert n == 1 and (tmp_path / "logs" / "00000001.BIN").exists()
    n, f = s.new_log()  # the newest was empty: reused
    f.write(b"x" * 10)
    f.close()
    assert n == 1
    n, f = s.new_log()
    f.close()
    assert n == 2 and (tmp_path / "logs" / "LASTLOG.TXT").read_bytes() == b"2\r\n"
    assert s.num_logs() == 2 and s.info(1)[0] == 10
    s.erase_all()
    assert s.num_logs() == 0 and s.files() == []


# --- LOG_REQUEST_LIST / DATA / END / ERASE ----------------------------------------------------

@pytest.fixture
def store(tmp_path):
    s = LogStore(tmp_path / "logs")
    rng = random.Random(1)
    for size in (5000, 181):
        _, f = s.new_log()
        f.write(bytes(rng.randrange(256) for _ in range(size)))
        f.close()
    return s


def _drain(transfer, first, link="a"):
    out = list(first)
    while True:
        more = transfer.poll(link, False)
        if not more:
            return out
        out += more


def test_log_list_answers_one_entry_per_log(store):
    t = LogTransfer(store)
    out = _drain(t, t.handle(mav.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), "a", False))
    assert [(e.id, e.num_logs, e.last_log_num, e.size) for e in out] == [(1, 2, 2, 5000), (2, 2, 2, 181)]
    assert all(e.time_utc > 1_600_000_000 for e in out)
    store.erase_all()
    out = _drain(t, t.handle(mav.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), "a", False))
    assert [(e.id, e.num_logs, e.last_log_num, e.size) for e in out] == [(0, 0, 0, 0)]


def test_log_data_comes_in_90_byte_chunks_that_make_the_file(store):
    t = LogTransfer(store)
    for log_id in (1, 2):
        out = _drain(t, t.handle(mav.MAVLink_log_request_data_message(1, 1, log_id, 0, 0xFFFFFFFF), "a", False))
        size = store.info(log_id)[0]
        assert all(m.id == log_id for m in out)
        assert [m.count for m in out[:-1]] == [DATA_LEN] * (len(out) - 1) and out[-1].count < DATA_LEN
        assert [m.ofs for m in out] == list(range(0, DATA_LEN * len(out), DATA_LEN))
        data = b"".join(bytes(m.data[:m.count]) for m in out)
        assert data == store.path(store.log_number(log_id)).read_bytes() and len(data) == size
    # a part: ofs and count; past the end: one LOG_DATA with count 0
    out = _drain(t, t.handle(mav.MAVLink_log_request_data_message(1, 1, 1, 4950, 500), "a", False))
    assert [(m.ofs, m.count) for m in out] == [(4950, 50)]
    out = _drain(t, t.handle(mav.MAVLink_log_request_data_message(1, 1, 1, 6000, 90), "a", False))
    assert [(m.ofs, m.count) for m in out] == [(6000, 0)]


def test_an_unknown_log_is_not_answered_and_erase_removes_all(store):
    t = LogTransfer(store)
    for bad in (0, 3, 65535):
        assert _drain(t, t.handle(mav.MAVLink_log_request_data_message(1, 1, bad, 0, 90), "a", False)) == []
    t.handle(mav.MAVLink_log_erase_message(1, 1), "a", False)
    assert store.num_logs() == 0 and store.numbers() == []
    assert _drain(t, t.handle(mav.MAVLink_log_request_data_message(1, 1, 1, 0, 90), "a", False)) == []


def test_downloads_are_refused_while_armed_and_bursts_leave_room(store):
    t = LogTransfer(store)
    out = t.handle(mav.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), "a", True)
    assert [m.text for m in out] == [DISARM_TEXT]
    assert t.handle(mav.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), "a", True) == []  # said once
    first = t.handle(mav.MAVLink_log_request_data_message(1, 1, 1, 0, 0xFFFFFFFF), "a", False)
    assert len(first) == 40 < len(range(0, 5000, DATA_LEN))  # a burst, the rest on later polls
    assert t.poll("b", False) == []  # another link's turn never comes
    refused = t.handle(mav.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), "b", False)
    assert [m.text for m in refused] == ["Log download in progress"]
    t.handle(mav.MAVLink_log_request_end_message(1, 1), "a", False)
    assert t.poll("a", False) == []


# --- MAVFTP -----------------------------------------------------------------------------------

def _ftp(server, packet):
    msg = mav.MAVLink_file_transfer_protocol_message(0, 1, 1, list(packet.pack()))
    msg._header = type("H", (), {"srcSystem": 255, "srcComponent": 190})()
    msg.get_srcSystem = lambda: 255
    msg.get_srcComponent = lambda: 190
    return [Packet.parse(bytes(r.payload)) for r in server.handle(msg, 0.0)]


def _req(seq, op, path=b"", offset=0, size=None):
    return Packet(seq, 0, op, len(path) if size is None else size, offset=offset, data=path)


def test_ftp_lists_and_reads_the_logs_directory_as_arduPilot_sitl(store):
    s = FtpServer(Params(), logs=store)
    (r,) = _ftp(s, _req(1, Op.LIST_DIRECTORY, b"/"))
    assert r.data[:r.size] == b"D@PARAM\0Dlogs\0"
    (r,) = _ftp(s, _req(3, Op.LIST_DIRECTORY, b"logs"))
    assert r.data[:r.size] == b"F00000001.BIN\t5000\0F00000002.BIN\t181\0FLASTLOG.TXT\t3\0"
    (r,) = _ftp(s, _req(5, Op.OPEN_FILE_RO, b"/logs/00000002.BIN"))
    assert r.opcode == Op.ACK and int.from_bytes(r.data[:4], "little") == 181
    burst = _ftp(s, _req(7, Op.BURST_READ_FILE, b"", size=0))
    data = b"".join(p.data[:p.size] for p in burst if p.opcode == Op.ACK)
    assert data == store.path(2).read_bytes()
    (r,) = _ftp(s, _req(100, Op.TERMINATE_SESSION))
    (r,) = _ftp(s, _req(102, Op.OPEN_FILE_RO, b"logs/00000009.BIN"))
    assert r.opcode == Op.NACK


def _logged_lockstep(d, log_disarmed):
    ls = lockstep(seed=5, params=Params({"LOG_DISARMED": log_disarmed}))
    ls.__init__(ls.sim, ls.ap, log_dir=d)
    return ls


def test_log_disarmed_0_writes_nothing_until_armed(tmp_path):
    ls = _logged_lockstep(tmp_path, 0)
    ls.run(2.0)
    assert LogStore(tmp_path).numbers() == [] and ls.flight_log.log is None


def test_log_disarmed_1_logs_from_boot_through_the_flight_and_a_disarm_starts_the_next(tmp_path):
    ls = _logged_lockstep(tmp_path, 1)
    ls.run(2.0)
    assert LogStore(tmp_path).numbers() == [1] and ls.flight_log.number == 1
    assert ls.ap.plans.replace(0, square(DEFAULT_HOME)) == []
    assert ls.ap.set_mode(M.AUTO)[0] and ls.ap.arm()[0]
    ls.run(5.0)
    assert ls.flight_log.number == 1  # arming carries on in the same log
    ls.ap.disarm(force=True)
    ls.run(1.0)
    assert LogStore(tmp_path).numbers() == [1, 2] and ls.flight_log.number == 2
    first = _messages(tmp_path / "00000001.BIN")
    times = [m.TimeUS for m in first if m.get_type() == "ATT"]
    texts = [m.Message for m in first if m.get_type() == "MSG"]
    assert times[0] < 0.5e6 and "Throttle armed" in texts and texts[-1] == "Throttle disarmed"
    assert max(times) >= 6.5e6  # 2 s disarmed, 5 s armed
    ls.flight_log.log.flush()
    ls.flight_log.log.out.flush()  # (the file is still open: its own buffer too)
    second = _messages(tmp_path / "00000002.BIN")
    assert any(m.get_type() == "ATT" for m in second)  # disarmed, still logging
    assert "Throttle armed" not in [m.Message for m in second if m.get_type() == "MSG"]


def test_log_disarmed_set_to_0_while_disarmed_closes_the_log(tmp_path):
    ls = _logged_lockstep(tmp_path, 1)
    ls.run(1.0)
    assert ls.flight_log.log is not None
    ls.ap.params.set("LOG_DISARMED", 0)
    ls.run(0.5)
    assert ls.flight_log.log is None and LogStore(tmp_path).numbers() == [1]
    ls.ap.params.set("LOG_DISARMED", 1)
    ls.run(0.5)
    assert ls.flight_log.number == 2
