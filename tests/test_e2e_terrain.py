"""Terrain from the ground station, over the wire: an autopilot started without tiles asks its
ground station for the grids around it (TERRAIN_REQUEST), a ground station answers from SRTM
tiles as MAVProxy's terrain module does (gcs_tools/terrain_server.py), and TERRAIN_REPORT and
TERRAIN_CHECK then give the tiles' heights, as ArduPlane's do."""
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.mission import MissionItem
from gcs_tools.client import Client
from gcs_tools.terrain_server import terrain_data
from harness.stack import udp_and_tcp
from sitl.simulator import DEFAULT_HOME
from uavmath.geodesy import ned_to_geodetic
from uavmath.terrain import SrtmTerrain

from test_terrain import HILL_HEIGHT_M, HILL_N_M, hill, write_tile

WAIT_S = 120.0   # for a slow machine; at --speedup max the grids arrive within seconds


@pytest.fixture(scope="module")
def tiles(tmp_path_factory):
    d = tmp_path_factory.mktemp("srtm")
    write_tile(d, "N23E113.hgt", hill())
    return SrtmTerrain(d)


def test_an_autopilot_without_tiles_asks_the_ground_station_and_reports_its_heights(tmp_path, tiles):
    st, _, tcp = udp_and_tcp("max", str(tmp_path))   # (no --terrain: the autopilot has no tiles)
    try:
        c = Client(f"tcp:127.0.0.1:{tcp}", connect_timeout=60)
        c.wait_ready(60)
        first = c.wait("TERRAIN_REPORT", WAIT_S)
        assert first is not None and first.spacing == 0 and first.pending > 0   # nothing yet: asking
        answered = 0

        def answer_until(cond):
            nonlocal answered
            while True:
                m = c.wait(["TERRAIN_REQUEST", "TERRAIN_REPORT"], WAIT_S)
                assert m is not None, "no terrain message"
                if m.get_type() == "TERRAIN_REQUEST":
                    assert m.grid_spacing == 100 and m.mask
                    for d in terrain_data(m, tiles):
                        c.m.mav.send(d)
                        answered += 1
                elif cond(m):
                    return m

        report = answer_until(lambda r: r.spacing == 100 and r.pending == 0)
        assert answered >= 56 and report.loaded >= 56
        here = tiles.height_amsl(report.lat / 1e7, report.lon / 1e7)
        assert report.terrain_height == pytest.approx(here, abs=1.0)
        # a place on the hill, asked with TERRAIN_CHECK (QGroundControl's and MAVProxy's "terrain check")
        lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, HILL_N_M, 0.0, 0.0)
        c.m.mav.terrain_check_send(int(lat * 1e7), int(lon * 1e7))
        top = c.wait("TERRAIN_REPORT", WAIT_S, cond=lambda r: abs(r.lat - int(lat * 1e7)) < 2)
        assert top is not None and top.spacing == 100
        # (bilinear between points 100 m apart, over a hill of 250 m sigma: up to 3 m under its top)
        assert top.terrain_height == pytest.approx(tiles.height_amsl(lat, lon), abs=3.0)
        assert top.terrain_height > DEFAULT_HOME.alt_m + 0.8 * HILL_HEIGHT_M
        c.close()
    finally:
        st.stop()


def terrain_mission():
    """Takeoff, then a waypoint 3 km north (a block away) at 80 m above the terrain."""
    h = DEFAULT_HOME
    lat, lon, _ = ned_to_geodetic(h, 3000.0, 0.0, 0.0)
    return [MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, lat_deg=h.lat_deg,
                        lon_deg=h.lon_deg, alt_m=h.alt_m),
            MissionItem(1, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, alt_m=40.0),
            MissionItem(2, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                        lat_deg=lat, lon_deg=lon, alt_m=80.0)]


def test_a_terrain_mission_arms_only_once_the_ground_station_has_sent_its_terrain(tmp_path, tiles):
    """AP_Arming::terrain_checks: a mission with items above the terrain needs the terrain under
    the aircraft, at home and around its waypoints: until a ground station has sent them the
    arm is refused, "Arm: waiting for terrain data", and SYS_STATUS says not ready (QGroundControl's
    "Not Ready"); once one answers (as MAVProxy's terrain module), the vehicle is ready and arms,
    and the waypoint's terrain, 3 km away, is already known (fetched ahead of the flight)."""
    st, _, tcp = udp_and_tcp("max", str(tmp_path))
    try:
        c = Client(f"tcp:127.0.0.1:{tcp}", connect_timeout=60)
        c.wait_ready(60)
        assert c.upload(terrain_mission()) == mavlink.MAV_MISSION_ACCEPTED
        assert c.set_mode(M.AUTO) == mavlink.MAV_RESULT_ACCEPTED
        assert not c.wait_ready_to_arm(3.0)                  # nobody answers: never ready
        assert c.arm() != mavlink.MAV_RESULT_ACCEPTED
        refusal = "Arm: waiting for terrain data"      # (its STATUSTEXT may come after the COMMAND_ACK)
        assert refusal in c.statustexts or c.wait("STATUSTEXT", WAIT_S, cond=lambda m: m.text == refusal)
        c.terrain = tiles                                     # now the ground station answers
        assert c.wait_ready_to_arm(WAIT_S)
        lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, 3000.0, 0.0, 0.0)
        c.m.mav.terrain_check_send(int(lat * 1e7), int(lon * 1e7))
        far = c.wait("TERRAIN_REPORT", WAIT_S, cond=lambda r: abs(r.lat - int(lat * 1e7)) < 2)
        assert far is not None and far.spacing == 100        # known before anything flew there
        assert far.terrain_height == pytest.approx(tiles.height_amsl(lat, lon), abs=3.0)
        assert c.arm() == mavlink.MAV_RESULT_ACCEPTED
        c.close()
    finally:
        st.stop()


def test_a_restarted_autopilot_flies_on_the_terrain_it_kept_without_asking_again(tmp_path, tiles):
    """As ArduPilot keeps what it is sent in terrain/ (on a board, the SD card's APM/TERRAIN): the
    second run of the same state directory has the grids at once, from STATE_DIR/terrain's .DAT
    files, with no ground station answering."""
    st, _, tcp = udp_and_tcp("max", str(tmp_path))
    try:
        c = Client(f"tcp:127.0.0.1:{tcp}", connect_timeout=60)
        c.terrain = tiles
        c.wait_ready(60)
        done = lambda r: r.spacing == 100 and r.pending == 0   # noqa: E731
        assert c.wait("TERRAIN_REPORT", WAIT_S, cond=done) is not None      # the block under it ...
        t0 = c.wait("ATTITUDE", WAIT_S).time_boot_ms                         # ... and, asked for 2 s apart,
        assert c.wait("ATTITUDE", WAIT_S, cond=lambda m: m.time_boot_ms > t0 + 6000) is not None
        first = c.wait("TERRAIN_REPORT", WAIT_S, cond=done)                   # the blocks around it
        assert first is not None and first.loaded > 56
        c.close()
    finally:
        st.stop()                   # (what is not on disk yet is written as the autopilot stops)
    assert list(tmp_path.rglob("terrain/N23E113.DAT"))
    st, _, tcp = udp_and_tcp("max", str(tmp_path))
    try:
        c = Client(f"tcp:127.0.0.1:{tcp}", connect_timeout=60)   # (answers nothing)
        c.wait_ready(60)
        # Nobody answers, so what it holds can only have come from the disk. (It may want a block
        # more than the first run did: the blocks around are taken 0.7 of a block away from a
        # position that wanders by centimetres at rest, and this home is near such an edge.)
        report = c.wait("TERRAIN_REPORT", WAIT_S, cond=lambda r: r.spacing == 100 and r.loaded >= first.loaded)
        assert report is not None
        here = tiles.height_amsl(report.lat / 1e7, report.lon / 1e7)
        assert report.terrain_height == pytest.approx(here, abs=1.0)
        c.close()
    finally:
        st.stop()


def test_uav_gcs_fly_over_srtm_tiles_follows_the_terrain(tmp_path, uav_gcs):
    """`uav-gcs fly FILE --terrain DIR`: both programs over the tiles, the terrain-frame legs at
    their height above the hill, not above home; a directory without tiles is refused before
    anything starts, naming it."""
    from gcs_tools import missionfile
    from test_terrain import hill_mission
    write_tile(tmp_path, "N23E113.hgt", hill())
    plan = tmp_path / "hill.waypoints"
    plan.write_text(missionfile.format_waypoints(list(hill_mission(45.0))))
    from gcs_tools.fly import fly
    r = fly(plan, sim_args=["--terrain", str(tmp_path)])     # (what `fly --terrain DIR` passes)
    assert r.completed and not r.crashed and r.waypoints_reached == r.waypoints_total, r.statustext[-5:]
    over_hill = [alt for _, n, e, alt, *_ in r.track if abs(n - HILL_N_M) < 50.0 and abs(e) < 50.0]
    assert over_hill and max(over_hill) > HILL_HEIGHT_M + 45.0 - 8.0      # over the top: the hill higher
    empty = tmp_path / "none"
    empty.mkdir()
    bad = uav_gcs("fly", str(plan), "--terrain", str(empty))
    assert bad.returncode == 2 and str(empty) in bad.stderr
