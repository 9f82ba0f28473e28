"""Terrain asked of the ground station (autopilot/terrain_grid.py, AP_Terrain's grid) and a
ground station's answer (gcs_tools/terrain_server.py): where points fall in ArduPilot's blocks,
what is asked for and when, what arrives, and the TERRAIN_REPORT and TERRAIN_REQUEST a link sends."""
import math
import random
from types import SimpleNamespace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.services.telemetry import SENDERS
from autopilot.terrain_grid import (ALL_PIECES, BLOCKS_HELD, SIZE_X, SIZE_Y, STEP_X, STEP_Y, GcsTerrain,
                                    distance_ne, grid_info, offset, piece_bit)
from autopilot.vehicle import Autopilot
from gcs_tools.terrain_server import terrain_data
from harness.lockstep import Lockstep
from sitl.simulator import DEFAULT_HOME, Simulator
from uavmath.terrain import TerrainError


class Slope:
    """A plane: 100 m at 23.15 N 113.35 E, rising 1.1 m per 100 m north and 0.5 m per 100 m east
    (bilinear between grid points of a plane is exact, so only the int16 rounding remains)."""
    def height_amsl(self, lat, lon):
        return 100.0 + (lat - 23.15) * 1113.0 + (lon - 113.35) * 512.0


def served(terrain: GcsTerrain, model, lat: float, lon: float, t0: float = 0.0) -> int:
    """Answer the requests a link makes at (lat, lon), 2 s apart, until it asks for nothing."""
    for k in range(50):
        r = terrain.request(t0 + 2.0 * k, lat, lon, None if k == 0 else t0 + 2.0 * (k - 1))
        if r is None:
            return k
        for m in terrain_data(SimpleNamespace(lat=r[0], lon=r[1], grid_spacing=r[2], mask=r[3]), model):
            assert terrain.take(m.lat, m.lon, m.grid_spacing, m.gridbit, m.data)
    raise AssertionError("still asking after 50 requests")


@pytest.mark.parametrize("spacing", [30, 100])
def test_a_point_falls_in_a_square_of_its_block_and_blocks_overlap_by_one_point(spacing):
    rng = random.Random(4)
    for _ in range(300):   # both hemispheres, both sides of Greenwich
        lat, lon = int(rng.uniform(-60, 60) * 1e7), int(rng.uniform(-179, 179) * 1e7)
        g = grid_info(lat, lon, spacing)
        assert 0 <= g.idx_x < STEP_X and 0 <= g.idx_y < STEP_Y and 0 <= g.frac_x < 1 and 0 <= g.frac_y < 1
        assert g.idx_x + 1 < SIZE_X and g.idx_y + 1 < SIZE_Y   # the square's far corner is in the block too
        assert g.corner[0] // 10_000_000 == lat // 10_000_000   # blocks start on the point's whole degree
        assert g.corner[1] // 10_000_000 == lon // 10_000_000
        north, east = distance_ne(*g.corner, lat, lon)   # (flat-earth arithmetic from another origin:
        assert -spacing < north - (g.idx_x + g.frac_x) * spacing < spacing   # within a square, as ArduPilot)
    # a block's first square is just inside its corner; the next block north starts STEP_X squares
    # up, so this block's last rows overlap it
    here = grid_info(int(23.1586e7), int(113.354e7), 100)
    inside = grid_info(*offset(*here.corner, 25.0, 25.0), 100)
    assert inside.corner == here.corner and (inside.idx_x, inside.idx_y) == (0, 0)
    up = grid_info(*offset(*here.corner, STEP_X * 100 + 25.0, 25.0), 100)
    assert up.corner != here.corner and (up.idx_x, up.idx_y) == (0, 0)
    assert piece_bit(0, 0) == 0 and piece_bit(0, 31) == 7 and piece_bit(27, 31) == 55


@pytest.mark.parametrize("home", [(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg), (-35.363262, 149.165237),
                                  (51.5, -0.2)], ids=["default", "CMAC", "west"])
def test_heights_arrive_from_the_ground_station_and_are_interpolated_within_a_metre(home):
    lat, lon = home

    class Slope:   # a plane through this home (bilinear of a plane is exact but for int16 rounding)
        def height_amsl(self, la, lo):
            return 300.0 + (la - lat) * 1113.0 + (lo - lon) * 512.0

    t = GcsTerrain(100)
    with pytest.raises(TerrainError, match="no terrain data yet"):
        t.height_amsl(lat, lon)
    asked = served(t, Slope(), lat, lon)
    pending, loaded = t.statistics()
    assert asked >= 1 and pending == 0 and loaded == asked * 56   # each request a whole block's 56 grids
    rng = random.Random(1)
    for _ in range(200):   # anywhere within 1 km
        la, lo = lat + rng.uniform(-0.009, 0.009), lon + rng.uniform(-0.009, 0.009)
        assert t.height_amsl(la, lo) == pytest.approx(Slope().height_amsl(la, lo), abs=1.0)
    assert t.request(1000.0, lat, lon) is None   # all held: nothing more to ask


def test_a_link_asks_at_most_every_2_s():
    t = GcsTerrain(100)
    lat, lon = DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg
    first = t.request(10.0, lat, lon)
    assert first is not None and first[2] == 100 and first[3] == ALL_PIECES
    assert first[:2] == grid_info(int(lat * 1e7), int(lon * 1e7), 100).corner   # the block under the aircraft first
    assert t.request(11.9, lat, lon, last_asked_s=10.0) is None
    assert t.request(12.0, lat, lon, last_asked_s=10.0) is not None


def test_data_for_a_block_not_asked_for_another_spacing_or_a_bad_gridbit_is_ignored():
    t = GcsTerrain(100)
    lat, lon, spacing, _ = t.request(0.0, DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg)
    heights = [50] * 16
    assert not t.take(lat + 1, lon, spacing, 0, heights)
    assert not t.take(lat, lon, 30, 0, heights)
    assert not t.take(lat, lon, spacing, 56, heights)
    assert t.take(lat, lon, spacing, 0, heights) and t.statistics()[1] == 1


def test_twelve_blocks_are_held_the_least_recently_used_given_up_and_a_new_spacing_drops_them():
    t = GcsTerrain(100)
    for k in range(BLOCKS_HELD + 3):   # blocks 4 km apart along the equator's north
        with pytest.raises(TerrainError):
            t.height_amsl(10.0 + k * 0.04, 20.0)
    assert len(t.blocks) == BLOCKS_HELD
    corners = {b.corner for b in t.blocks}
    assert grid_info(int(10.0 * 1e7), int(20.0 * 1e7), 100).corner not in corners   # the first, least used
    t.set_spacing(30)
    assert t.blocks == [] and t.spacing == 30


def test_the_terrain_report_counts_the_grids_and_the_link_asks_for_what_is_missing():
    ap = Autopilot()
    ap.terrain = GcsTerrain(100)
    ls = Lockstep(Simulator(seed=1), ap)
    ls.run(1.0)
    session = GcsSession(VehicleHub(ap, 0.0), 0.0)
    report, request = SENDERS["TERRAIN_REPORT"](session)
    assert report.spacing == 0 and report.pending > 0 and report.loaded == 0   # nothing yet: asked
    assert isinstance(request, mav.MAVLink_terrain_request_message) and request.mask == ALL_PIECES
    assert not isinstance(SENDERS["TERRAIN_REPORT"](session), list)   # this link again within 2 s: no
    other = GcsSession(session.hub, 0.0)   # another link asks for itself (the link keeps when)
    assert isinstance(SENDERS["TERRAIN_REPORT"](other), list)
    served(ap.terrain, Slope(), DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, t0=100.0)
    ls.run(2.1)
    got = SENDERS["TERRAIN_REPORT"](session)
    report = got[0] if isinstance(got, list) else got
    here = Slope().height_amsl(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg)
    assert report.spacing == 100 and report.pending == 0 and report.loaded >= 56
    assert report.terrain_height == pytest.approx(here, abs=3.0)   # (the aircraft sits near home)
    assert math.isfinite(report.current_height)
    ap.params.set("TERRAIN_ENABLE", 0)
    assert SENDERS["TERRAIN_REPORT"](session) is None
