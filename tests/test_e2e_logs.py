"""The two processes: an armed flight writes its onboard log in the state directory, and a
ground station downloads it with LOG_REQUEST_LIST / LOG_REQUEST_DATA, as MAVProxy's `log list`
and `log download` do; the bytes are the file's, and DFReader reads them."""
import time

from pymavlink.DFReader import DFReader_binary
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from gcs_tools.client import Client
from harness.plan import square
from harness.stack import udp_and_tcp
from sitl.simulator import DEFAULT_HOME


def test_fly_disarm_then_download_the_log(tmp_path):
    state = tmp_path / "state"
    stack, udp, tcp = udp_and_tcp("max", str(state))
    try:
        c = Client(f"tcp:127.0.0.1:{tcp}", timeout=30)
        c.wait_ready()
        assert c.log_list() == []  # nothing flown yet
        assert c.upload(list(square(DEFAULT_HOME))) == mav.MAV_MISSION_ACCEPTED
        assert c.set_mode(M.AUTO) == mav.MAV_RESULT_ACCEPTED
        assert c.arm() == mav.MAV_RESULT_ACCEPTED
        # armed: downloads wait ("Disarm for log download", as ArduPilot)
        c.m.mav.log_request_list_send(*c.target, 0, 0xFFFF)
        assert c.wait("STATUSTEXT", 10, cond=lambda m: m.text == "Disarm for log download") is not None
        reached = c.wait("MISSION_ITEM_REACHED", 60, cond=lambda m: m.seq == 1)  # the takeoff is done
        assert reached is not None, c.statustexts[-5:]
        assert c.disarm(force=True) == mav.MAV_RESULT_ACCEPTED
        assert c.wait("HEARTBEAT", 10, cond=lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        entries = c.log_list()
        assert [(e.id, e.num_logs, e.last_log_num) for e in entries] == [(1, 1, 1)]
        on_disk = state / "logs" / "00000001.BIN"
        assert entries[0].size == on_disk.stat().st_size > 10_000
        t0 = time.monotonic()
        data = c.log_download(1, entries[0].size)
        assert time.monotonic() - t0 < 20
        assert data == on_disk.read_bytes()
        c.close()
    finally:
        stack.stop()
    path = tmp_path / "down.BIN"
    path.write_bytes(data)
    r = DFReader_binary(str(path))
    kinds, texts = set(), []
    while (m := r.recv_msg()) is not None:
        kinds.add(m.get_type())
        if m.get_type() == "MSG":
            texts.append(m.Message)
    assert {"PARM", "MSG", "MODE", "ATT", "GPS", "IMU", "CTUN", "CMD", "BAT"} <= kinds
    assert texts[0].startswith("ArduPlane V4.5.7") and "Throttle disarmed" in texts
