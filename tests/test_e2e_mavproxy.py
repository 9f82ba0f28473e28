"""The two processes over loopback, driven by MAVProxy as a user would from its console: load the
square mission from a QGC WPL file, arm, switch to AUTO; a pymavlink listener on MAVProxy's
`--out` watches the flight to the landing and the disarm. Once unsigned, once with MAVLink 2 signing (the
vehicle's --signing-key file holds the passphrase MAVProxy's `signing key` hashes); and an
unsigned MAVProxy against a signed vehicle is refused.

Skipped when MAVProxy is not installed: `pip install MAVProxy`. CI does not install it, as its
dependencies bring opencv-python and vtk (some 220 MB of binary wheels, about a minute to install)
and this module takes about a minute.

MAVProxy's `--non-interactive` ignores stdin (it only sleeps in its main thread), so it runs in
its normal interactive mode with commands written to a stdin pipe."""
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("MAVProxy")
# beside this Python first: a venv's scripts, whether or not the venv is activated
MAVPROXY = shutil.which("mavproxy.py", path=os.pathsep.join([str(Path(sys.executable).parent),
                                                             os.environ.get("PATH", "")]))
if MAVPROXY is None:
    pytest.skip("mavproxy.py not on PATH", allow_module_level=True)

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from harness.stack import Stack, free_port  # noqa: E402

MISSION = Path(__file__).resolve().parent.parent / "missions" / "square.waypoints"
AUTO = 10  # ArduPlane


class _MAVProxy:
    """mavproxy.py as a child process in its own session; its stdout collected line by line."""

    def __init__(self, master, out, cwd):
        self.lines = []
        # --streamrate 1 (MAVProxy asks 4 Hz by default): the vehicle streams on simulator time,
        # and at --speedup max 4 Hz of every stream is more than MAVProxy reads on a loaded
        # machine: its TCP link backs up by seconds and a mission upload times out item by item.
        self.p = subprocess.Popen([MAVPROXY, f"--master={master}", f"--out={out}", "--streamrate=1"], cwd=cwd,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True, bufsize=1,
                                  start_new_session=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.p.stdout:
            self.lines.append(line.rstrip("\n"))

    def send(self, cmd):
        self.p.stdin.write(cmd + "\n")
        self.p.stdin.flush()

    def saw(self, text):
        return any(text in line for line in self.lines)

    def wait_for(self, text, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.saw(text):
                return True
            time.sleep(0.1)
        return False

    def stop(self):
        if self.p.poll() is None:
            try:
                self.p.stdin.close()  # EOF on its console ends MAVProxy ('exit' needs requireexit)
                self.p.wait(5)
            except (OSError, subprocess.TimeoutExpired):
                pass
        if self.p.poll() is None:
            os.killpg(self.p.pid, signal.SIGTERM)
            try:
                self.p.wait(3)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait()
        self._reader.join(2)


def _wait(m, types, timeout, cond=lambda msg: True, reached=None):
    """The next vehicle message of `types` meeting `cond`; every MISSION_ITEM_REACHED seen on the
    way goes into `reached` (at max speedup waypoint 1 can come while waiting for the mode)."""
    types = [types] if isinstance(types, str) else list(types)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = m.recv_match(type=types + ["MISSION_ITEM_REACHED"], blocking=True, timeout=0.5)
        if msg is None or msg.get_srcSystem() != 1:
            continue
        if msg.get_type() == "MISSION_ITEM_REACHED" and reached is not None:
            reached.add(msg.seq)
        if msg.get_type() in types and cond(msg):
            return msg
    return None


PARAMS_FETCHED = "parameters to mav.parm"  # "Saved N parameters to mav.parm", after either fetch
PASSPHRASE = "mavproxy-and-uav-sitl"  # one word: MAVProxy takes the first argument only


def _signed_stack(tmp_path, tcp, signed):
    args = []
    if signed:  # the vehicle's key file holds MAVProxy's passphrase: the same SHA-256 key
        key = tmp_path / "key.txt"
        key.write_text(PASSPHRASE + "\n")
        key.chmod(0o600)
        args = ["--signing-key", str(key)]
    return Stack("max", [f"tcpin:127.0.0.1:{tcp}"], [], str(tmp_path / "state"),
                 hil_port=free_port(), quiet=True, autopilot_args=args)


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_mavproxy_loads_square_mission_arms_and_flies_it(tmp_path, signed):
    """Unsigned, or signed: the vehicle started with --signing-key, MAVProxy given the key
    with `signing key PASSPHRASE`."""
    tcp, watch = free_port(socket.SOCK_STREAM), free_port()
    st = _signed_stack(tmp_path, tcp, signed)
    tele = mavutil.mavlink_connection(f"udpin:127.0.0.1:{watch}")  # bound before MAVProxy sends
    mp = None
    try:
        mp = _MAVProxy(f"tcp:127.0.0.1:{tcp}", f"udpout:127.0.0.1:{watch}", str(tmp_path))
        hb = _wait(tele, "HEARTBEAT", 30, lambda m: m.type == mav.MAV_TYPE_FIXED_WING)
        assert hb is not None, "no vehicle heartbeat through MAVProxy's --out:\n" + "\n".join(mp.lines)
        assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
        # MAVProxy's connect chatter (the parameter fetch, by MAVFTP) done before the upload
        assert mp.wait_for(PARAMS_FETCHED, 90), "no parameter fetch:\n" + "\n".join(mp.lines)
        if signed:  # once connected: mavutil replaces its MAVLink object when it first sees MAVLink 2
            mp.send("module load signing")
            mp.send(f"signing key {PASSPHRASE}")
            assert mp.wait_for("Setup signing key", 10), "\n".join(mp.lines)

        mp.send(f"wp load {MISSION}")
        ack = _wait(tele, "MISSION_ACK", 30)
        assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED, "\n".join(mp.lines)
        assert mp.wait_for("Loaded 8 waypoints", 5), "\n".join(mp.lines)

        reached = set()
        t0 = time.monotonic()
        mp.send("arm throttle")
        armed = _wait(tele, "HEARTBEAT", 15, lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED,
                      reached)
        assert armed is not None, "not armed:\n" + "\n".join(mp.lines)
        mp.send("mode AUTO")
        auto = _wait(tele, "HEARTBEAT", 15, lambda m: m.custom_mode == AUTO, reached)
        assert auto is not None, "not in AUTO:\n" + "\n".join(mp.lines)

        disarmed = False
        deadline = t0 + 90
        while time.monotonic() < deadline and not (7 in reached and disarmed):
            msg = _wait(tele, ["MISSION_ITEM_REACHED", "HEARTBEAT"], 1.0, reached=reached)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ITEM_REACHED":
                reached.add(msg.seq)
            elif 7 in reached and msg.type == mav.MAV_TYPE_FIXED_WING:
                disarmed = not msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        tail = "\n".join(mp.lines[-40:])
        assert reached >= {1, 2, 3, 4, 5, 6, 7}, f"reached {sorted(reached)}\n{tail}"
        assert disarmed, f"still armed after the landing\n{tail}"
        assert mp.wait_for("Auto disarmed", 5), tail  # ArduPlane's landing STATUSTEXT, shown by MAVProxy
        assert mp.p.poll() is None, f"MAVProxy exited\n{tail}"
    finally:
        if mp is not None:
            mp.stop()
            print("\n".join(mp.lines))  # shown with -s or on failure
        tele.close()
        st.stop()
    assert mp.p.poll() is not None
    assert st.sim.poll() is not None and st.autopilot.poll() is not None


def test_unsigned_mavproxy_is_refused_by_a_signed_vehicle(tmp_path):
    tcp, watch = free_port(socket.SOCK_STREAM), free_port()
    st = _signed_stack(tmp_path, tcp, True)
    tele = mavutil.mavlink_connection(f"udpin:127.0.0.1:{watch}")
    mp = None
    try:
        mp = _MAVProxy(f"tcp:127.0.0.1:{tcp}", f"udpout:127.0.0.1:{watch}", str(tmp_path))
        assert _wait(tele, "HEARTBEAT", 30, lambda m: m.type == mav.MAV_TYPE_FIXED_WING) is not None
        assert mp.wait_for("online system 1", 30), "\n".join(mp.lines)  # MAVProxy took the vehicle
        mp.send(f"wp load {MISSION}")
        mp.send("arm throttle")
        ack = _wait(tele, "MISSION_ACK", 8)
        assert ack is None or ack.type != mav.MAV_MISSION_ACCEPTED
        hb = _wait(tele, "HEARTBEAT", 5, lambda m: m.type == mav.MAV_TYPE_FIXED_WING)
        assert hb is not None and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        assert mp.wait_for("Signing:", 10), "\n".join(mp.lines)  # the vehicle's STATUSTEXT, shown
    finally:
        if mp is not None:
            mp.stop()
            print("\n".join(mp.lines))
        tele.close()
        st.stop()
