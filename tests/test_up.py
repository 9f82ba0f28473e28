"""`uav-gcs up` leaves no process behind: SIGTERM stops both children in order, and if it is
killed outright (SIGKILL, no chance to clean up) the children notice and stop themselves."""
import os
import signal
import subprocess
import sys
import time

import pytest

from gcs_tools.client import Client
from harness.stack import free_port, running


def _children(pid: int) -> list[int]:
    out = []
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                with open(f"/proc/{name}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(name))
    return out


@pytest.fixture
def up(tmp_path):
    gcs = free_port()
    p = subprocess.Popen([sys.executable, "-m", "gcs_tools", "up", "--hil-port", str(free_port()),
                          "--gcs", f"udpin:127.0.0.1:{gcs}", "--state-dir", str(tmp_path / "state")],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    banner = []
    for line in p.stdout:
        banner.append(line)
        if "Ctrl-C stops both" in line:
            break
    assert p.poll() is None, "".join(banner)
    kids = _children(p.pid)
    assert len(kids) == 2, (kids, banner)
    c = Client(f"udpout:127.0.0.1:{gcs}", connect_timeout=60)  # both children up and exchanging
    c.wait_ready()
    c.close()
    yield p, kids
    for pid in [p.pid, *kids]:
        if running(pid):
            os.kill(pid, signal.SIGKILL)
    p.wait(5)


def _wait_gone(pids, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and any(running(k) for k in pids):
        time.sleep(0.1)
    return [k for k in pids if running(k)]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigterm_stops_both_and_exits_cleanly(up):
    p, kids = up
    p.send_signal(signal.SIGTERM)
    assert p.wait(30) == 0
    assert _wait_gone(kids, 10) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_killed_outright_its_children_stop_themselves(up):
    p, kids = up
    p.kill()
    p.wait(5)
    left = _wait_gone(kids, 15)  # they notice within 0.5 s; the margin is for a loaded machine
    assert left == [], f"still running after the parent was SIGKILLed: {left}"
