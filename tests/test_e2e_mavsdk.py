"""The two processes over loopback, driven with MAVSDK as a user's script would: connect,
telemetry, mission_raw upload/download, arm, start, follow progress; and a QGroundControl plan
imported by MAVSDK's own importer, uploaded as is and downloaded back unchanged.

Both MAVSDK packages users have today, each driven the way its own documentation does:
- `mavsdk` 4.x (`pip install mavsdk`): the native C++ library through ctypes, no server process;
  `mavsdk.asyncio.Mavsdk` with a ground-station Configuration, `first_autopilot()`, one
  `...Async` plugin object per plugin, streams as `subscribe_*()` and the latest value as `*()`.
- `mavsdk` 3.x (`pip install "mavsdk<4"`, now also `mavsdk-grpc`): MAVSDK-Python, a gRPC client
  of its bundled mavsdk_server; `System().connect()`, streams as `drone.telemetry.position()`.

`mavsdk` 4.x is in the test extras, so CI runs this with it; 3.x is checked by hand in a venv of
its own (README). Skipped when `mavsdk` is not installed.

As ArduPlane, the vehicle does not stream HOME_POSITION (it sends it when home is set and when it
arms): a client that wants to watch home asks for it with SET_MESSAGE_INTERVAL, MAVSDK's
`set_rate_home`, as QGroundControl does."""
import asyncio
import importlib.metadata
import logging
import math
import socket
from pathlib import Path

import pytest

mavsdk = pytest.importorskip("mavsdk")
MAJOR = int(importlib.metadata.version("mavsdk").split(".")[0])

from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from harness.plan import square  # noqa: E402
from harness.stack import Stack, free_port  # noqa: E402
from sitl.simulator import DEFAULT_HOME  # noqa: E402
from uavmath.geodesy import geodetic_to_ned  # noqa: E402

# A plan from QGroundControl's own tests (missions/corpus/SOURCES.md): takeoff and four waypoints.
# Not MAVSDK's fly_qgc_mission sample: its version 1 geofence section is refused by MAVSDK 4's
# importer. Not ArduPilotSITL-ArduPlane.plan: its LOITER_TURNS has a null altitude ("above
# terrain"), which MAVSDK imports as NaN and the vehicle refuses (MAV_MISSION_INVALID_PARAM7).
QGC_PLAN = Path(__file__).resolve().parent.parent / "missions" / "corpus" / "qgc" / "simple_square.plan"


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.lines = []

    def emit(self, record):
        self.lines.append(f"{record.levelname}: {record.getMessage()}")


class _Client:
    """One vehicle connection, MAVSDK 4 or 3: the plugins by their names, and the streams
    (`stream("position")`) by the name both versions share."""

    async def connect(self, url, grpc_port, log):
        raise NotImplementedError

    def stream(self, name):
        raise NotImplementedError

    def close(self):
        raise NotImplementedError


class _Mavsdk4(_Client):
    async def connect(self, url, grpc_port, log):
        from mavsdk import LogLevel, log_subscribe
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.info import InfoAsync
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
        from mavsdk.asyncio.plugins.param import ParamAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        def on_log(level, message, file, line):
            log.lines.append(f"{LogLevel(level).name}: {message} ({file}:{line})")
            return True  # kept here, shown on failure
        log_subscribe(on_log)
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        await self.mavsdk.add_any_connection(url)
        system = await self.mavsdk.first_autopilot(timeout_s=30.0)
        assert system is not None, "no autopilot within 30 s"
        self.telemetry = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.param = ParamAsync(system)
        self.info = InfoAsync(system)
        self.mission_raw = MissionRawAsync(system)

    def stream(self, name):
        if name == "mission_progress":
            return self.mission_raw.subscribe_mission_progress()
        return getattr(self.telemetry, "subscribe_" + name)()

    def close(self):
        from mavsdk import log_unsubscribe
        self.mavsdk.destroy()
        log_unsubscribe()


class _Mavsdk3(_Client):
    async def connect(self, url, grpc_port, log):
        from mavsdk import System
        self.drone = System(mavsdk_server_address=None, port=grpc_port)
        await self.drone.connect(system_address=url)
        await _first(self.drone.core.connection_state(), lambda s: s.is_connected, 30)
        d = self.drone
        self.telemetry, self.action, self.param = d.telemetry, d.action, d.param
        self.info, self.mission_raw = d.info, d.mission_raw

    def stream(self, name):
        if name == "mission_progress":
            return self.mission_raw.mission_progress()
        return getattr(self.telemetry, name)()

    def close(self):
        self.drone._stop_mavsdk_server()


def _raw_item(*fields):
    """A mission_raw MissionItem, MISSION_ITEM_INT's fields in order (both versions take them so)."""
    if MAJOR >= 4:
        from mavsdk.plugins.mission_raw import MissionItem
    else:
        from mavsdk.mission_raw import MissionItem
    return MissionItem(*fields)


def _raw_items(items):
    return [_raw_item(i.seq, i.frame, i.command, 1 if i.seq == 0 else 0, int(i.autocontinue),
                      i.param1, i.param2, i.param3, i.param4,
                      int(round(i.lat_deg * 1e7)), int(round(i.lon_deg * 1e7)), float(i.alt_m),
                      mav.MAV_MISSION_TYPE_MISSION)
            for i in items]


def _fields(it):
    """What a download must give back of an uploaded item (NaN, "the default", compared as such)."""
    return tuple("NaN" if isinstance(v, float) and math.isnan(v) else v
                 for v in (it.seq, it.frame, it.command, it.autocontinue, it.param1, it.param2, it.param3,
                           it.param4, it.x, it.y, it.z, it.mission_type))


async def _first(aiter, cond=lambda x: True, timeout=30.0):
    """The first item of the stream meeting `cond`, within `timeout` s (generous: a loaded
    two-core machine)."""
    async def get():
        async for x in aiter:
            if cond(x):
                return x
    try:
        return await asyncio.wait_for(get(), timeout)
    finally:
        if hasattr(aiter, "aclose"):
            await aiter.aclose()


async def _fly(c, log):
    info = await c.info.get_identification()  # AUTOPILOT_VERSION answered
    assert info is not None

    # telemetry: where it sits, and its battery
    await _first(c.stream("health"), lambda h: h.is_global_position_ok and h.is_home_position_ok, 60)
    pos = await _first(c.stream("position"))
    assert abs(pos.latitude_deg - DEFAULT_HOME.lat_deg) < 1e-3
    assert abs(pos.longitude_deg - DEFAULT_HOME.lon_deg) < 1e-3
    await c.telemetry.set_rate_home(1.0)  # SET_MESSAGE_INTERVAL: ArduPlane does not stream it
    home = await _first(c.stream("home"))
    assert abs(home.latitude_deg - DEFAULT_HOME.lat_deg) < 5e-5   # the EKF's, GPS noise off the truth
    bat = await _first(c.stream("battery"))
    assert bat.voltage_v > 5 and (math.isnan(bat.remaining_percent) or bat.remaining_percent > 50)
    armed = await _first(c.stream("armed"))
    assert armed is False

    # parameters, through MAVSDK's param plugin
    assert await c.param.get_param_float("WP_RADIUS") > 0

    # a QGroundControl plan through MAVSDK's own importer, uploaded as is: the same items back
    imported = await c.mission_raw.import_qgroundcontrol_mission(str(QGC_PLAN))
    plan = imported.mission_items
    assert len(plan) == 6 and plan[0].command == mav.MAV_CMD_NAV_WAYPOINT  # home first, for ArduPilot
    await c.mission_raw.upload_mission(plan)
    back = await c.mission_raw.download_mission()
    assert [_fields(b) for b in back[1:]] == [_fields(p) for p in plan[1:]]
    # seq 0, home: MAVSDK writes the plan's planned home in MAV_FRAME_GLOBAL_INT (5); it comes back
    # as the vehicle's own home in MAV_FRAME_GLOBAL (0), as AP_Mission gives command 0 (the AHRS's
    # home, an absolute altitude)
    assert plan[0].frame == mav.MAV_FRAME_GLOBAL_INT and back[0].frame == mav.MAV_FRAME_GLOBAL
    assert abs(back[0].x / 1e7 - DEFAULT_HOME.lat_deg) < 5e-5 and abs(back[0].y / 1e7 - DEFAULT_HOME.lon_deg) < 5e-5
    assert abs(back[0].z - DEFAULT_HOME.alt_m) < 1.0

    # the flight's mission: ArduPilot convention, home at seq 0, uploaded as raw items
    items = list(square(DEFAULT_HOME))
    await c.mission_raw.upload_mission(_raw_items(items))
    back = await c.mission_raw.download_mission()
    assert [(b.seq, b.command, b.x, b.y) for b in back[1:]] == \
           [(i.seq, i.command, int(round(i.lat_deg * 1e7)), int(round(i.lon_deg * 1e7))) for i in items[1:]]
    for b, i in zip(back[1:], items[1:]):
        assert abs(b.z - i.alt_m) < 1e-3 and b.frame == i.frame

    # follow progress from before the start: in lockstep the flight is quick
    total = len(items)
    progress = []
    started = asyncio.Event()

    async def follow():
        aiter = c.stream("mission_progress")
        try:
            started.set()
            async for p in aiter:
                progress.append((p.current, p.total))
                if p.current >= total - 1:
                    return
        finally:
            await aiter.aclose()
    follower = asyncio.ensure_future(follow())
    await started.wait()

    # arm, start the mission (MAVSDK sets AUTO for an ArduPilot vehicle)
    await c.action.arm()
    await _first(c.stream("armed"), lambda a: a)
    await c.mission_raw.start_mission()
    await _first(c.stream("flight_mode"), lambda m: m == m.MISSION)
    await asyncio.wait_for(follower, 120)
    seen = {cur for cur, _ in progress}
    assert {t for _, t in progress} == {total}, progress  # seq 0 (home) counted, as ArduPilot
    assert {1, 2, 3, 4, 5, 6, total - 1} <= seen, progress
    assert [cur for cur, _ in progress] == sorted(cur for cur, _ in progress), progress  # only forward

    # the landing at the end: on the ground near home, and disarmed
    await _first(c.stream("armed"), lambda a: not a, 90)
    pos = await _first(c.stream("position"))
    n, e, _ = geodetic_to_ned(DEFAULT_HOME, pos.latitude_deg, pos.longitude_deg, pos.absolute_altitude_m)
    assert math.hypot(n, e) < 80 and pos.relative_altitude_m < 2


async def _run(url, grpc_port, log):
    c = _Mavsdk4() if MAJOR >= 4 else _Mavsdk3()
    try:
        await c.connect(url, grpc_port, log)
        await _fly(c, log)
    finally:
        if hasattr(c, "mavsdk") or hasattr(c, "drone"):
            c.close()


def test_mavsdk_mission_flight(tmp_path):
    log = _Collect()
    lg = logging.getLogger("mavsdk_server")  # MAVSDK 3: mavsdk_server's output
    lg.setLevel(logging.DEBUG)
    lg.addHandler(log)
    udp, tcp, hil, mavsdk_port = free_port(), free_port(socket.SOCK_STREAM), free_port(), free_port()
    grpc = free_port(socket.SOCK_STREAM)
    st = Stack("max", [f"udpin:127.0.0.1:{udp}", f"tcpin:127.0.0.1:{tcp}", f"udpout:127.0.0.1:{mavsdk_port}"],
               [], str(tmp_path / "state"), hil_port=hil, quiet=True)
    try:
        asyncio.run(asyncio.wait_for(_run(f"udpin://127.0.0.1:{mavsdk_port}", grpc, log), 300))
    except BaseException:
        print(f"MAVSDK {importlib.metadata.version('mavsdk')}")
        print("\n".join(log.lines[-80:]))
        raise
    finally:
        lg.removeHandler(log)
        st.stop()
    assert st.sim.poll() is not None and st.autopilot.poll() is not None
    print("\n".join(l for l in log.lines if l.startswith(("WARN", "ERROR"))))
