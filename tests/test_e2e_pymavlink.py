"""The two processes over loopback, driven with pymavlink's mavutil as a user's script would."""
import math
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from gcs_tools.client import Client
from harness.plan import square
from harness.stack import Stack, free_port, udp_and_tcp
from sitl.simulator import DEFAULT_HOME
from uavmath.geodesy import geodetic_to_ned



@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    st, udp, tcp = udp_and_tcp("max", str(tmp_path_factory.mktemp("state")))
    yield st, udp, tcp
    st.stop()
    assert st.sim.poll() is not None and st.autopilot.poll() is not None


def test_link_quality_as_mavutil_and_mavproxy_count_it(stack):
    """Each frame carries the next sequence number, so mavutil (MAVProxy's link statistics, as
    QGC's) sees no loss on loopback. Found in review: every frame carried 0, which mavutil counts
    as 255 frames lost per frame, 99.6 % loss."""
    st, udp, tcp = stack
    c = Client(f"tcp:127.0.0.1:{tcp}")
    t0 = time.monotonic()
    while time.monotonic() - t0 < 3.0:
        c.wait("HEARTBEAT", 0.5)
    assert c.m.mav_count > 50 and c.m.packet_loss() < 1.0, (c.m.mav_count, c.m.mav_loss)
    c.close()


def test_a_mode_change_is_in_a_heartbeat_at_once(stack):
    """Not at the next 1 Hz (wall-time) heartbeat: at --speedup max that is minutes of flight
    later, and a ground station (or `uav-gcs fly`) would see the old mode or arming meanwhile."""
    st, udp, tcp = stack
    c = Client(f"tcp:127.0.0.1:{tcp}")
    for mode in (M.FBWA, M.MANUAL, M.FBWA):
        c.wait("HEARTBEAT", 1.5)  # just after a periodic one: the next is about a second away
        assert c.set_mode(mode) == mav.MAV_RESULT_ACCEPTED
        # the HEARTBEAT showing it came with the COMMAND_ACK (the client keeps the newest)
        assert c.last_heartbeat.custom_mode == mode
    c.close()


def test_qgroundcontrol_connect_sequence(stack):
    """What QGroundControl does on connect: capabilities, the full parameter list, then the
    mission, fence and rally downloads, each answered completely."""
    st, udp, tcp = stack
    c = Client(f"udpout:127.0.0.1:{udp}")
    assert c.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == mav.MAV_RESULT_ACCEPTED
    v = c.wait("AUTOPILOT_VERSION", 5)
    assert v is not None and v.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    params = c.params()
    assert "SYSID_THISMAV" in params and "FS_GCS_ENABL" in params
    mission = c.download(mav.MAV_MISSION_TYPE_MISSION)
    assert len(mission) == 1 and mission[0].seq == 0  # empty mission: home as seq 0, as ArduPilot
    # the vehicle's home: where the EKF put it at start (GPS noise: a metre or two off the truth)
    n, e, _ = geodetic_to_ned(DEFAULT_HOME, mission[0].lat_deg, mission[0].lon_deg, DEFAULT_HOME.alt_m)
    assert math.hypot(n, e) < 5.0
    assert c.download(mav.MAV_MISSION_TYPE_FENCE) == []
    assert c.download(mav.MAV_MISSION_TYPE_RALLY) == []
    assert c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 50_000) == mav.MAV_RESULT_ACCEPTED
    # ArduPilot's answer for a message it has no sender for (and SITL says which)
    assert c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 50_000) == mav.MAV_RESULT_DENIED
    # AUTO with no mission: taken, then RTL at once, in ArduPlane's words
    assert c.set_mode(M.AUTO) == mav.MAV_RESULT_ACCEPTED
    assert c.wait("HEARTBEAT", 30, cond=lambda m: m.custom_mode == M.RTL) is not None
    def said(text: str) -> bool:
        return text in c.statustexts or c.wait("STATUSTEXT", 30, cond=lambda m: m.text == text) is not None
    assert said("Aircraft in auto without a running mission")
    assert c.set_mode(99) == mav.MAV_RESULT_FAILED and said("No such mode 99")  # ArduPilot's ack and words
    c.close()


def test_mission_flight_over_udp(stack):
    st, udp, tcp = stack
    c = Client(f"udpout:127.0.0.1:{udp}")
    hb = c.last_heartbeat
    assert hb.type == mav.MAV_TYPE_FIXED_WING and hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    params = c.params()
    assert params["WP_RADIUS"] == 20.0 and len(params) > 60
    assert c.set_param("WP_RADIUS", 25.0) == 25.0
    assert c.set_param("WP_RADIUS", -5.0) == 25.0  # refused: the old value answers
    items = list(square(DEFAULT_HOME))
    assert c.upload(items) == mav.MAV_MISSION_ACCEPTED
    back = c.download()
    assert [(i.command, round(i.lat_deg, 6), round(i.lon_deg, 6)) for i in back[1:]] == \
           [(i.command, round(i.lat_deg, 6), round(i.lon_deg, 6)) for i in items[1:]]   # (seq 0: the vehicle's home)
    bad = list(items)
    bad[2] = type(bad[2])(**{**bad[2].__dict__, "lat_deg": 91.0})
    assert c.upload(bad) == mav.MAV_MISSION_INVALID_PARAM5_X
    assert len(c.download()) == len(items)  # the refused upload left the stored mission
    assert c.set_mode(M.AUTO) == mav.MAV_RESULT_ACCEPTED
    assert c.arm() == mav.MAV_RESULT_ACCEPTED
    # channel 1 is an elevon's: ArduPilot's AP_ServoRelayEvents refuses a channel in use
    assert c.command(mav.MAV_CMD_DO_SET_SERVO, 1, 1500) == mav.MAV_RESULT_FAILED
    assert c.command(mav.MAV_CMD_DO_GO_AROUND, 0) == mav.MAV_RESULT_FAILED  # not landing: ArduPlane's FAILED
    reached = set()
    deadline = time.monotonic() + 120
    pos = None
    while time.monotonic() < deadline and 7 not in reached:
        msg = c.wait(["MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT"], 5.0)
        if msg is None:
            continue
        if msg.get_type() == "MISSION_ITEM_REACHED":
            reached.add(msg.seq)
        else:
            pos = msg
    assert reached >= {1, 2, 3, 4, 5, 6, 7}, f"reached {sorted(reached)}; {c.statustexts[-5:]}"
    # landed near home, and disarms
    hb = c.wait("HEARTBEAT", 10, cond=lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None
    pos = c.wait("GLOBAL_POSITION_INT", 5)
    n, e, _ = geodetic_to_ned(DEFAULT_HOME, pos.lat / 1e7, pos.lon / 1e7, pos.alt / 1000)
    assert math.hypot(n, e) < 80 and pos.relative_alt < 1000
    c.close()


def test_tcp_client_gets_heartbeat_and_parameters(stack):
    st, udp, tcp = stack
    c = Client(f"tcp:127.0.0.1:{tcp}")
    assert c.last_heartbeat.type == mav.MAV_TYPE_FIXED_WING
    assert c.params()["WP_RADIUS"] == 25.0  # the set over UDP is seen by every client
    c.m.mav.command_long_send(*c.target, mav.MAV_CMD_REQUEST_MESSAGE, 0, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    v = c.wait("AUTOPILOT_VERSION", 5)
    assert v.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert v.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    c.close()


def test_garbage_datagrams_are_dropped_and_services_still_answer(stack):
    st, udp, tcp = stack
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    import random
    rng = random.Random(1)
    for _ in range(2000):
        s.sendto(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))), ("127.0.0.1", udp))
    s.close()
    c = Client(f"udpout:127.0.0.1:{udp}")
    assert c.set_param("WP_RADIUS", 20.0) == 20.0
    assert st.alive()
    c.close()


def test_record_a_tlog_that_pymavlink_reads_and_plot_it(stack, tmp_path):
    from pymavlink import mavutil
    from gcs_tools.logs import plot, read_log
    st, udp, tcp = stack
    log = tmp_path / "flight.tlog"
    from gcs_tools.logs import record
    assert record(f"tcp:127.0.0.1:{tcp}", str(log), duration=3.0) == 0
    m = mavutil.mavlink_connection(str(log))
    kinds = set()
    while (msg := m.recv_match(blocking=False)) is not None:
        kinds.add(msg.get_type())
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE"} <= kinds
    assert len(read_log(str(log))["t"]) > 5
    png = tmp_path / "flight.png"
    assert plot(str(log), str(png)) == 0 and png.stat().st_size > 10_000


def test_ground_tool_commands_against_the_running_stack(stack, tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    st, udp, tcp = stack
    url = f"tcp:127.0.0.1:{tcp}"

    def gcs(*args):
        p = subprocess.run([sys.executable, "-m", "gcs_tools", *args, "--connect", url],
                           capture_output=True, text=True, timeout=60)
        return p.returncode, p.stdout + p.stderr
    missions = Path(__file__).resolve().parent.parent / "missions"
    rc, out = gcs("mission", "upload", str(missions / "fenced_plan.plan"))
    assert rc == 0 and "fence: 4 items: MAV_MISSION_ACCEPTED" in out and "mission: 7 items" in out
    rc, out = gcs("mission", "download", str(tmp_path / "back.plan"))
    assert rc == 0 and "7 mission items, 4 fence, 1 rally" in out
    rc, out = gcs("param", "set", "WP_LOITER_RAD", "75")
    assert rc == 0 and "WP_LOITER_RAD = 75" in out
    rc, out = gcs("param", "set", "WP_LOITER_RAD", "5")
    assert rc == 1 and "refused, still 75" in out
    rc, out = gcs("param", "get", "WP_LOITER_RAD")
    assert rc == 0 and "75" in out
    rc, out = gcs("param", "set", "NAV_K_PATH", "0.03")  # not a float32: the echo is 0.0299999993
    assert rc == 0 and "NAV_K_PATH = 0.03" in out, out
    rc, out = gcs("param", "save", str(tmp_path / "p.parm"))
    assert rc == 0 and "WP_LOITER_RAD" in (tmp_path / "p.parm").read_text()
    rc, out = gcs("mode", "NOSUCHMODE")
    assert rc == 2 and "unknown mode" in out
    rc, out = gcs("mode", "fbwa")
    assert rc == 0 and "MAV_RESULT_ACCEPTED" in out
    rc, out = gcs("mission", "clear")
    assert rc == 0 and "MAV_MISSION_ACCEPTED" in out
    rc, out = gcs("param", "set", "WP_LOITER_RAD", "60")
    assert rc == 0


def test_ground_station_heartbeat_loss_triggers_rtl_and_it_flies_home(tmp_path):
    """FS_GCS_ENABL set, flying AUTO: when the ground station's heartbeats stop for
    FS_LONG_TIMEOUT (wall time), the vehicle returns (RTL) and the track goes home."""
    udp, hil = free_port(), free_port()
    st = Stack("max", [f"udpin:127.0.0.1:{udp}"], [], str(tmp_path), hil_port=hil, quiet=True)
    try:
        c = Client(f"udpout:127.0.0.1:{udp}")
        # positions at 5 Hz (ArduPlane streams them at 1 Hz): the last 20 are the last 4 s of flight
        assert c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 200_000) == \
            mav.MAV_RESULT_ACCEPTED
        assert c.set_param("FS_GCS_ENABL", 1) == 1 and c.set_param("FS_LONG_TIMEOUT", 2) == 2
        c.wait("GLOBAL_POSITION_INT", 10)
        items = list(square(DEFAULT_HOME, side=600, laps=20, land=False))
        assert c.upload(items) == mav.MAV_MISSION_ACCEPTED
        assert c.set_mode(M.AUTO) == mav.MAV_RESULT_ACCEPTED and c.arm() == mav.MAV_RESULT_ACCEPTED
        c.wait("MISSION_ITEM_REACHED", 30, cond=lambda m: m.seq == 3)  # far out on the square
        p = c.latest("GLOBAL_POSITION_INT")
        n, e, _ = geodetic_to_ned(DEFAULT_HOME, p.lat / 1e7, p.lon / 1e7, p.alt / 1000)
        assert math.hypot(n, e) > 500
        c._hb_next = math.inf  # the ground station goes silent (it keeps listening)
        hb = c.wait("HEARTBEAT", 15, cond=lambda m: m.custom_mode == M.RTL)
        assert hb is not None, c.statustexts[-5:]
        # It comes home and circles there: 20 positions in a row (4 s of flight) within 150 m of
        # home. Waited for as an event, with a bound for a slow machine (lockstep pace varies).
        near = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(near) < 20:
            p = c.wait("GLOBAL_POSITION_INT", 10)
            assert p is not None, "telemetry stopped"
            n, e, _ = geodetic_to_ned(DEFAULT_HOME, p.lat / 1e7, p.lon / 1e7, p.alt / 1000)
            near = near + [math.hypot(n, e)] if math.hypot(n, e) < 150 else []
        assert len(near) == 20, f"not home within the bound: {near}"
        assert "GCS Failsafe On: switched to RTL" in c.statustexts, c.statustexts[-5:]  # ArduPlane's words
        c.close()
    finally:
        st.stop()
