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
