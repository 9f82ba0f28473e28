"""Hostile traffic against the two running processes (seeded, bounded in count and time), while the
aircraft flies a mission at real time: tens of thousands of datagrams on every port (random
bytes, truncated frames, bad CRCs, MAVLink 1 and 2 frames of every dialect message with hostile
fields, a flood), a TCP stream of the same, the autopilot's HIL port and the simulator's socket.
Afterwards both processes are alive, their memory is bounded, the control loop kept its rate and
the services answer. Prints what it sent and what held."""
import json
import os
import random
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from gcs_tools.client import Client
from harness.hostile import CATEGORIES, Hostile
from harness.plan import square
from harness.stack import udp_and_tcp
from sitl.simulator import DEFAULT_HOME

SEED = 20240611
RSS_BOUND_KB = 50_000
RATE_PER_S = 5000   # paced sends (the flood is not paced)
FLOOD_S = 2.0


def rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(local address, port) of the process's UDP sockets, from /proc."""
    return [(addr, port) for addr, port, _ in _udp_table(pid)]


def udp_drops(pid: int, port: int) -> int:
    """Datagrams the kernel dropped for the process's socket on `port` (its receive buffer full)."""
    return sum(drops for _, p, drops in _udp_table(pid) if p == port)


def _udp_table(pid: int) -> list[tuple[str, int, int]]:
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    with open("/proc/net/udp") as f:
        next(f)
        for line in f:
            cols = line.split()
            if cols[9] in inodes:
                hexaddr, hexport = cols[1].split(":")
                addr = socket.inet_ntoa(bytes.fromhex(hexaddr)[::-1])
                out.append((addr, int(hexport, 16), int(cols[12])))
    return out


def paced(sock_for, frames, target):
    """Send each frame at RATE_PER_S, rotating the sender; returns how many were sent."""
    n, t0 = 0, time.monotonic()
    for i, f in enumerate(frames):
        sock_for(i).sendto(f, target)
        n += 1
        ahead = t0 + n / RATE_PER_S - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
    return n


@pytest.fixture(scope="module")
def hostile_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    stats_path = d / "stats.json"
    st, udp, tcp = udp_and_tcp("1", str(d / "state"), quiet=os.environ.get("UAV_FUZZ_VERBOSE") is None,
                               autopilot_args=["--stats", str(stats_path)])
    try:
        c = Client(f"udpout:127.0.0.1:{udp}")
        assert c.upload(list(square(DEFAULT_HOME, laps=20, land=False))) == mav.MAV_MISSION_ACCEPTED
        assert c.set_mode(M.AUTO) == mav.MAV_RESULT_ACCEPTED and c.arm() == mav.MAV_RESULT_ACCEPTED
        rss0 = {"autopilot": rss_kb(st.autopilot.pid), "simulator": rss_kb(st.sim.pid)}
        sim_socks = udp_sockets(st.sim.pid)
        ap_socks = udp_sockets(st.autopilot.pid)
        h = Hostile(random.Random(SEED))
        senders = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(48)]
        for s in senders:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        sent: dict[str, int] = {}
        t0 = time.monotonic()
        gcs = ("127.0.0.1", udp)
        gcs_drops0 = udp_drops(st.autopilot.pid, udp)
        for cat in ("random_bytes", "truncated", "bad_crc"):
            sent[f"gcs/{cat}"] = paced(lambda i: senders[i % 48], (h.sample(cat) for _ in range(3000)), gcs)
        for v1 in (False, True):
            frames = list(h.every_message(10, v1))
            sent[f"gcs/every_message_mavlink{1 if v1 else 2}"] = paced(lambda i: senders[i % 48], frames, gcs)
        gcs_paced_drops = udp_drops(st.autopilot.pid, udp) - gcs_drops0
        # a flood: as fast as one socket sends, valid requests among junk
        flood = [h.sample(random.Random(i).choice(CATEGORIES)) for i in range(2000)]
        flood = [f for f in flood if f] + [mav.MAVLink_param_request_list_message(1, 1).pack(h.mav)] * 200
        n, end = 0, time.monotonic() + FLOOD_S
        while time.monotonic() < end:
            try:
                senders[0].sendto(flood[n % len(flood)], gcs)
            except BlockingIOError:
                pass
            n += 1
        sent["gcs/flood"] = n
        # TCP: the same as a byte stream
        tcp_sock = socket.create_connection(("127.0.0.1", tcp))
        stream = b"".join(h.sample(h.rng.choice(CATEGORIES)) or b"" for _ in range(3000))
        tcp_sock.sendall(stream)
        sent["tcp/bytes"] = len(stream)
        # the HIL port: HIL frames with hostile fields and junk, from a stranger
        hil_types = [mav.MAVLink_hil_state_quaternion_message, mav.MAVLink_hil_sensor_message,
                     mav.MAVLink_hil_gps_message, mav.MAVLink_battery_status_message]
        frames = [h.frame(h.rng.choice(hil_types)) or b"x" if i % 2 else h.random_bytes() for i in range(3000)]
        drops0 = udp_drops(st.autopilot.pid, st.hil_port)
        sent["hil_port"] = paced(lambda i: senders[i % 48], frames, ("127.0.0.1", st.hil_port))
        # the simulator's socket (connected to the autopilot's HIL port: the kernel keeps these out)
        frames = [h.frame(mav.MAVLink_hil_actuator_controls_message) or b"x" for _ in range(1000)]
        for addr, port in sim_socks:
            sent[f"simulator:{port}"] = paced(lambda i: senders[i % 48], frames, (addr, port))
        fuzz_s = time.monotonic() - t0
        time.sleep(1.0)
        tcp_sock.close()
        for s in senders:
            s.close()
        rss1 = {"autopilot": rss_kb(st.autopilot.pid), "simulator": rss_kb(st.sim.pid)}
        # what the kernel threw away before the autopilot could read it (a loaded machine)
        hil_kernel_drops = udp_drops(st.autopilot.pid, st.hil_port) - drops0
        alive = st.alive()
        # the services still answer, on a fresh connection
        c2 = Client(f"udpout:127.0.0.1:{udp}")
        answers = {
            "param_read": c2.params().get("SYSID_THISMAV"),
            "mission_download": len(c2.download()),
            "command_ack": c2.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
            "telemetry_time_advances": None,
        }
        # Asked for explicitly: the hostile REQUEST_DATA_STREAMs may have set (and, as ArduPlane
        # does, saved) the position stream's rate to anything, 0 included.
        c2.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 200_000)
        a = c2.wait("GLOBAL_POSITION_INT", 30)
        b = c2.wait("GLOBAL_POSITION_INT", 30, cond=lambda m: m.time_boot_ms >= a.time_boot_ms + 1000)
        answers["telemetry_time_advances"] = b.time_boot_ms - a.time_boot_ms
        c3 = Client(f"tcp:127.0.0.1:{tcp}")
        answers["tcp_heartbeat"] = c3.last_heartbeat.type
        c3.close()
        c2.close()
        c.close()
    finally:
        st.stop()
    stats = json.loads(stats_path.read_text())
    return {"sent": sent, "fuzz_s": fuzz_s, "rss0": rss0, "rss1": rss1, "alive": alive, "answers": answers,
            "hil_kernel_drops": hil_kernel_drops, "gcs_paced_drops": gcs_paced_drops,
            "stats": stats, "sim_socks": sim_socks, "ap_socks": ap_socks}


def test_hostile_traffic_report(hostile_run):
    r = hostile_run
    s = r["stats"]
    print(f"\nsent in {r['fuzz_s']:.1f} s (seed {SEED}):")
    for k, v in r["sent"].items():
        print(f"  {k:<32} {v}")
    print(f"autopilot counted: {s['gcs_datagrams']} GCS reads, {s['gcs_frames']} frames decoded, "
          f"{s['gcs_bad_frames']} malformed dropped; HIL: {s['hil_foreign_datagrams']} foreign dropped, "
          f"{s['hil_bad_frames']} bad; sessions dropped {s['sessions_dropped']}; internal errors "
          f"{s['internal_errors']}")
    print(f"RSS kB before {r['rss0']} after {r['rss1']}")
    print(f"control loop: {s['steps']} steps, period p50 {s['period_p50_ms']:.2f} ms p99 {s['period_p99_ms']:.2f} ms "
          f"max {s['period_max_ms']:.1f} ms, missed deadlines (> {s['deadline_factor']} x median) "
          f"{s['missed_deadlines']}")
    print(f"services after: {r['answers']}")
    assert sum(r["sent"].values()) > 20_000


def test_both_processes_alive_and_memory_bounded(hostile_run):
    r = hostile_run
    assert r["alive"]
    for proc in ("autopilot", "simulator"):
        assert r["rss1"][proc] - r["rss0"][proc] < RSS_BOUND_KB, (proc, r["rss0"], r["rss1"])


def test_nothing_reached_the_catch_alls(hostile_run):
    s = hostile_run["stats"]
    assert s["internal_errors"] == 0 and s["gcs_handler_errors_open_sessions"] == 0
    # Thousands of each reach the session: 2000 of each at least, in the share of the paced
    # datagrams the kernel delivered (a loaded machine's full receive buffer drops some before the
    # autopilot reads them: 3158 good frames of 6000 sent were read in one run).
    paced = sum(n for k, n in hostile_run["sent"].items() if k.startswith("gcs/") and k != "gcs/flood")
    share = (paced - hostile_run["gcs_paced_drops"]) / paced
    assert s["gcs_bad_frames"] >= 2000 * share and s["gcs_frames"] >= 2000 * share, share
    # The stranger on the HIL port was not listened to: each of its datagrams the kernel delivered
    # (all but what a loaded machine's full receive buffer dropped: 2800 of 3000 in one CI run)
    # was counted foreign and dropped.
    delivered = hostile_run["sent"]["hil_port"] - hostile_run["hil_kernel_drops"]
    assert s["hil_foreign_datagrams"] > 0 and s["hil_foreign_datagrams"] >= 0.9 * delivered, (
        s["hil_foreign_datagrams"], delivered)


def test_control_loop_kept_its_rate(hostile_run):
    s = hostile_run["stats"]
    assert 17.0 < s["period_p50_ms"] < 23.0       # 50 Hz at real time
    # A starved loop misses most of its deadlines (and its median period shows it, above); a
    # loaded two-core machine's scheduler alone makes some: 81 of 1797 steps (4.5 %) with seven
    # other jobs running, 167 of 1350 (12.4 %) in a full run at load average 8.
    assert s["missed_deadlines"] < 0.20 * s["steps"]


def test_services_still_answer(hostile_run):
    a = hostile_run["answers"]
    assert a["param_read"] == 1.0 and a["mission_download"] >= 1
    assert a["command_ack"] == mav.MAV_RESULT_ACCEPTED
    assert 500 < a["telemetry_time_advances"] < 3000  # the simulator and the control loop run on
    assert a["tcp_heartbeat"] == mav.MAV_TYPE_FIXED_WING


def test_servers_listen_on_loopback_only(hostile_run):
    for addr, port in hostile_run["ap_socks"] + hostile_run["sim_socks"]:
        assert addr == "127.0.0.1", (addr, port)
