"""The two processes over loopback, driven with dronekit-python 2.9.2 as its users still drive an
ArduPilot SITL: connect and wait for every attribute, read parameters, upload a mission with
`vehicle.commands` and download it again (dronekit asks with the deprecated MISSION_REQUEST, which
ArduPilot answers with MISSION_ITEM: found in review, the download never completed here).

dronekit predates Python 3.10's removal of the `collections` aliases; its users add the shim
below, and so does this test. dronekit is in the test extras, so CI runs this."""
import collections
import collections.abc
import math
import threading

import pytest

collections.MutableMapping = collections.abc.MutableMapping  # dronekit's users' shim on 3.10+
dronekit = pytest.importorskip("dronekit")

from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from autopilot import params  # noqa: E402
from harness.stack import udp_and_tcp  # noqa: E402
from sitl.simulator import DEFAULT_HOME  # noqa: E402
from uavmath.geodesy import ned_to_geodetic  # noqa: E402

TIMEOUT_S = 120  # dronekit's waits, generous for a slow machine


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    st, udp, tcp = udp_and_tcp("1", str(tmp_path_factory.mktemp("state")))
    v = dronekit.connect(f"tcp:127.0.0.1:{tcp}", wait_ready=True, heartbeat_timeout=TIMEOUT_S, timeout=TIMEOUT_S)
    yield v
    v.close()
    st.stop()


def _wait_attribute(v, name: str, ready) -> None:
    """Until dronekit has `name` as `ready(v)` wants it: dronekit's own attribute listener."""
    done = threading.Event()
    def check(*_):
        if ready(v):
            done.set()
    v.add_attribute_listener(name, check)
    check()
    assert done.wait(TIMEOUT_S), f"dronekit never had {name}"
    v.remove_attribute_listener(name, check)


def test_every_attribute_is_read_as_from_an_arduplane(vehicle):
    v = vehicle
    # dronekit asks for AUTOPILOT_VERSION at each heartbeat until it has it, not in wait_ready
    _wait_attribute(v, "autopilot_version", lambda v: v.version.major is not None)
    assert v.version.autopilot_type == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert (v.version.major, v.version.minor, v.version.patch) == (4, 5, 7) and v.version.is_stable()  # type 255: official
    assert v.mode.name == "MANUAL" and v.armed is False
    loc = v.location.global_frame
    assert abs(loc.lat - DEFAULT_HOME.lat_deg) < 1e-4 and abs(loc.lon - DEFAULT_HOME.lon_deg) < 1e-4
    assert v.gps_0.fix_type >= 3 and v.gps_0.satellites_visible > 5
    assert v.battery.voltage > 10.0 and math.isfinite(v.attitude.roll) and v.airspeed is not None
    assert v.parameters["SYSID_THISMAV"] == 1 and len(v.parameters) == len(params.TABLE)  # every one
    assert v.home_location is None or abs(v.home_location.lat - DEFAULT_HOME.lat_deg) < 1e-4


def test_a_mission_uploaded_with_vehicle_commands_downloads_again(vehicle):
    cmds = vehicle.commands
    cmds.download()  # as dronekit's examples do first: its list then holds home as item 0
    cmds.wait_ready(timeout=TIMEOUT_S)
    cmds.clear()
    points = [(300.0, 0.0, 60.0), (300.0, 300.0, 60.0), (0.0, 300.0, 60.0)]
    rel = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT
    cmds.add(dronekit.Command(0, 0, 0, rel, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0,
                              DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, 40.0))
    for n, e, alt in points:
        lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, n, e, 0.0)
        cmds.add(dronekit.Command(0, 0, 0, rel, mav.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 0, 0, lat, lon, alt))
    cmds.upload(timeout=TIMEOUT_S)
    cmds.download()
    cmds.wait_ready(timeout=TIMEOUT_S)
    got = list(cmds)  # dronekit leaves out seq 0 (home)
    assert [c.command for c in got] == [mav.MAV_CMD_NAV_TAKEOFF] + [mav.MAV_CMD_NAV_WAYPOINT] * 3
    for c, (n, e, alt) in zip(got[1:], points):
        lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, n, e, 0.0)
        assert abs(c.x - lat) < 1e-5 and abs(c.y - lon) < 1e-5 and c.z == pytest.approx(alt)
