"""The Docker image as a user runs it (opt-in: UAV_TEST_DOCKER=1 and an image built as uav-sitl).

    docker build --network host -t uav-sitl . && UAV_TEST_DOCKER=1 python -m pytest tests/test_docker.py
"""
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from gcs_tools.client import Client
from gcs_tools.fly import fly

pytestmark = pytest.mark.skipif(os.environ.get("UAV_TEST_DOCKER") != "1" or not shutil.which("docker"),
                                reason="opt-in: set UAV_TEST_DOCKER=1 with a Docker engine and the uav-sitl image")


@pytest.fixture(scope="module")
def container():
    name = f"uav-sitl-test-{os.getpid()}"
    subprocess.run(["docker", "run", "-d", "--rm", "--name", name, "-e", "UAV_SPEEDUP=max",
                    "-p", "24550:14550/udp", "-p", "25760:5760", "uav-sitl"], check=True, capture_output=True)
    time.sleep(5)
    yield name
    t0 = time.monotonic()
    subprocess.run(["docker", "stop", "-t", "10", name], capture_output=True)
    assert time.monotonic() - t0 < 10, "SIGTERM did not stop the stack promptly"


def test_heartbeat_on_both_published_ports(container):
    for url in ("tcp:127.0.0.1:25760", "udpout:127.0.0.1:24550"):
        c = Client(url, timeout=15)
        assert c.last_heartbeat.type == 1  # MAV_TYPE_FIXED_WING
        c.close()


def test_flies_a_mission_through_the_published_port(container):
    mission = Path(__file__).resolve().parent.parent / "missions" / "square.waypoints"
    report = fly(mission, connect="tcp:127.0.0.1:25760", max_sim_s=600)
    assert report.completed and report.landed, report.end_reason


def _in_image(*cmd):
    return subprocess.run(["docker", "run", "--rm", "--entrypoint", cmd[0], "uav-sitl", *cmd[1:]],
                          capture_output=True, text=True, timeout=120)


def test_the_image_holds_only_what_runs_the_stack_under_500_mb():
    size = subprocess.run(["docker", "image", "inspect", "uav-sitl", "--format", "{{.Size}}"],
                          capture_output=True, text=True, check=True).stdout
    assert int(size) < 500e6, f"{int(size) / 1e6:.0f} MB"


def test_the_kernels_are_compiled_into_the_image_for_its_user():
    # A container that compiled them at start would take tens of seconds per process.
    p = _in_image("sh", "-c", "whoami; find $HOME/.cache/uav-sitl/numba -name '*.nbi' | wc -l")
    user, count = p.stdout.split()
    assert user == "uav" and int(count) >= 10, p.stdout + p.stderr


def test_a_plot_asked_for_in_the_container_says_how_to_get_matplotlib():
    p = _in_image("uav-gcs", "plot", "flight.tlog", "--out", "out.png")
    assert p.returncode == 2 and p.stderr.startswith("uav-gcs plot: error: plots need matplotlib"), p.stderr
