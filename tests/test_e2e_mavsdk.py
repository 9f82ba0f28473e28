"""The two processes over loopback, driven with MAVSDK-Python (its bundled mavsdk_server), as a
user's script would: connect, telemetry, mission_raw upload/download, arm, start, follow progress.

Skipped when `mavsdk` is not installed (CI does not install it): `pip install "mavsdk<4"`."""
import asyncio
import logging
import math
import socket
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")

from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from harness.plan import square  # noqa: E402
from harness.stack import Stack, free_port  # noqa: E402
from sitl.simulator import DEFAULT_HOME  # noqa: E402
from uavmath.geodesy import geodetic_to_ned  # noqa: E402



class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.lines = []

    def emit(self, record):
        self.lines.append(f"{record.levelname}: {record.getMessage()}")


def _raw_items(items):
    from mavsdk.mission_raw import MissionItem as RawItem
    return [RawItem(i.seq, i.frame, i.command, 1 if i.seq == 0 else 0, int(i.autocontinue),
                    i.param1, i.param2, i.param3, i.param4,
                    int(round(i.lat_deg * 1e7)), int(round(i.lon_deg * 1e7)), float(i.alt_m),
                    mav.MAV_MISSION_TYPE_MISSION)
            for i in items]


async def _first(aiter, cond=lambda x: True, timeout=15.0):
    async def get():
        async for x in aiter:
            if cond(x):
                return x
    return await asyncio.wait_for(get(), timeout)


async def _fly(mavsdk_port, grpc_port, log):
    from mavsdk import System
    drone = System(mavsdk_server_address=None, port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{mavsdk_port}")
    try:
        await _first(drone.core.connection_state(), lambda s: s.is_connected, 20)
        info = await drone.info.get_identification()  # AUTOPILOT_VERSION answered
        assert info is not None

        # telemetry: where it sits, and its battery
        await _first(drone.telemetry.health(), lambda h: h.is_global_position_ok, 30)
        pos = await _first(drone.telemetry.position())
        assert abs(pos.latitude_deg - DEFAULT_HOME.lat_deg) < 1e-3
        assert abs(pos.longitude_deg - DEFAULT_HOME.lon_deg) < 1e-3
        home = await _first(drone.telemetry.home())
        assert abs(home.latitude_deg - DEFAULT_HOME.lat_deg) < 1e-5
        bat = await _first(drone.telemetry.battery())
        assert bat.voltage_v > 5 and (math.isnan(bat.remaining_percent) or bat.remaining_percent > 50)
        armed = await _first(drone.telemetry.armed())
        assert armed is False

        # parameters, through MAVSDK's param plugin
        assert await drone.param.get_param_float("WP_RADIUS") > 0

        # the mission: ArduPilot convention, home at seq 0, uploaded as raw items
        items = list(square(DEFAULT_HOME))
        await drone.mission_raw.upload_mission(_raw_items(items))
        back = await drone.mission_raw.download_mission()
        assert [(b.seq, b.command, b.x, b.y) for b in back] == \
               [(i.seq, i.command, int(round(i.lat_deg * 1e7)), int(round(i.lon_deg * 1e7))) for i in items]
        for b, i in zip(back[1:], items[1:]):
            assert abs(b.z - i.alt_m) < 1e-3 and b.frame == i.frame

        # follow progress from before the start: in lockstep the flight is quick
        total = len(items)
        progress = []

        async def follow():
            async for p in drone.mission_raw.mission_progress():
                progress.append((p.current, p.total))
                if p.current >= total - 1:
                    return
        follower = asyncio.ensure_future(follow())

        # arm, start the mission (MAVSDK sets AUTO for an ArduPilot vehicle)
        await drone.action.arm()
        await _first(drone.telemetry.armed(), lambda a: a, 10)
        await drone.mission_raw.start_mission()
        await _first(drone.telemetry.flight_mode(), lambda m: m == m.MISSION, 10)
        await asyncio.wait_for(follower, 90)
        seen = {c for c, _ in progress}
        assert {t for _, t in progress} == {total}, progress  # seq 0 (home) counted, as ArduPilot
        assert {1, 2, 3, 4, 5, 6, total - 1} <= seen, progress
        assert [c for c, _ in progress] == sorted(c for c, _ in progress), progress  # only forward

        # the landing at the end: on the ground near home, and disarmed
        await _first(drone.telemetry.armed(), lambda a: not a, 60)
        pos = await _first(drone.telemetry.position())
        n, e, _ = geodetic_to_ned(DEFAULT_HOME, pos.latitude_deg, pos.longitude_deg, pos.absolute_altitude_m)
        assert math.hypot(n, e) < 80 and pos.relative_altitude_m < 2
    finally:
        drone._stop_mavsdk_server()


def test_mavsdk_mission_flight(tmp_path):
    log = _Collect()
    lg = logging.getLogger("mavsdk_server")
    lg.setLevel(logging.DEBUG)
    lg.addHandler(log)
    udp, tcp, hil, mavsdk_port = free_port(), free_port(socket.SOCK_STREAM), free_port(), free_port()
    grpc = free_port(socket.SOCK_STREAM)
    st = Stack("max", [f"udpin:127.0.0.1:{udp}", f"tcpin:127.0.0.1:{tcp}", f"udpout:127.0.0.1:{mavsdk_port}"],
               [], str(tmp_path / "state"), hil_port=hil, quiet=True)
    try:
        asyncio.run(asyncio.wait_for(_fly(mavsdk_port, grpc, log), 150))
    except BaseException:
        print("\n".join(log.lines[-60:]))
        raise
    finally:
        lg.removeHandler(log)
        st.stop()
    assert st.sim.poll() is not None and st.autopilot.poll() is not None
    print("\n".join(l for l in log.lines if l.startswith(("WARNING", "ERROR"))))
