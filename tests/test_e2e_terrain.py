"""Terrain from the ground station, over the wire: an autopilot started without tiles asks its
ground station for the grids around it (TERRAIN_REQUEST), a ground station answers from SRTM
tiles as MAVProxy's terrain module does (gcs_tools/terrain_server.py), and TERRAIN_REPORT and
TERRAIN_CHECK then give the tiles' heights, as ArduPlane's do."""
import pytest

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
