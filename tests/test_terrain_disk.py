"""Terrain kept on disk as ArduPilot keeps it (autopilot/terrain_disk.py): the record's layout
and where it sits in its degree's file as ArduPilot's TerrainIO.cpp and create_terrain.py put it,
and a restarted autopilot that has it needs nothing from the ground station."""
import math
import struct

import numpy as np
import pytest

from autopilot.terrain_disk import BLOCK_BYTES, RECORD_BYTES, TerrainStore, east_blocks, file_name, unpack
from autopilot.terrain_grid import ALL_PIECES, GcsTerrain, grid_info

from test_terrain_grid import Slope, served

LAT, LON = 23.1586, 113.3540


def f32(x: float) -> float:
    return struct.unpack("f", struct.pack("f", x))[0]


def create_terrain_east_blocks(lat_deg: int, lon_deg: int, spacing: int) -> int:
    """create_terrain.py's east_blocks, written out here from its formulas (float32 as ArduPilot)."""
    scale = max(f32(math.cos(f32(math.radians(lat_deg)))), 0.01)
    lon2 = (lon_deg + 1) * 10_000_000 + int(2 * spacing * 32 * f32(89.83204953368922) / scale)
    return int((lon2 - lon_deg * 10_000_000) * f32(0.011131884502145034) * scale / (spacing * 28))


@pytest.mark.parametrize("lat,lon", [(23, 113), (-36, 149), (64, -140), (0, 0), (51, -1)])
@pytest.mark.parametrize("spacing", [30, 100])
def test_a_degree_files_rows_are_as_wide_as_ardupilot_makes_them(lat, lon, spacing):
    assert east_blocks(lat, lon, spacing) == create_terrain_east_blocks(lat, lon, spacing)
    assert file_name(lat, lon) == {(23, 113): "N23E113.DAT", (-36, 149): "S36E149.DAT", (64, -140): "N64W140.DAT",
                                   (0, 0): "N00E000.DAT", (51, -1): "N51W001.DAT"}[(lat, lon)]


def filled(tmp_path, lat=LAT, lon=LON) -> tuple[GcsTerrain, TerrainStore]:
    store = TerrainStore(tmp_path)
    t = GcsTerrain(store=store)
    served(t, Slope(), lat, lon)
    t.flush(most=99)
    return t, store


def test_blocks_written_are_read_back_by_a_restarted_autopilot_without_asking(tmp_path):
    t, _ = filled(tmp_path)
    before = t.height_amsl(LAT, LON)
    again = GcsTerrain(store=TerrainStore(tmp_path))          # a restart: nothing in memory
    assert again.height_amsl(LAT, LON) == pytest.approx(before, abs=1e-9)
    assert again.request(0.0, LAT, LON) is None                # the block and its eight neighbours: all on disk
    assert again.statistics()[0] == 0


def test_the_record_is_ardupilots_grid_block(tmp_path):
    """The 22-byte header, the heights row by row north, the trailer, zeros to 2048, the CRC-16/XMODEM
    of the 1821-byte struct with its CRC 0, at (east_blocks x grid_idx_x + grid_idx_y) x 2048."""
    filled(tmp_path)
    info = grid_info(int(LAT * 1e7), int(LON * 1e7), 100)
    data = (tmp_path / "N23E113.DAT").read_bytes()
    at = (east_blocks(23, 113, 100) * info.grid_idx[0] + info.grid_idx[1]) * RECORD_BYTES
    rec = data[at:at + RECORD_BYTES]
    bitmap, lat, lon, crc, version, spacing = struct.unpack_from("<QiiHHH", rec)
    assert (bitmap, (lat, lon), version, spacing) == (ALL_PIECES, info.corner, 1, 100)
    gx, gy, lon_d, lat_d = struct.unpack_from("<HHhb", rec, 22 + 28 * 32 * 2)
    assert (gx, gy, lat_d, lon_d) == (*info.grid_idx, 23, 113)
    assert rec[BLOCK_BYTES:] == bytes(RECORD_BYTES - BLOCK_BYTES)
    import binascii
    assert crc == binascii.crc_hqx(rec[:16] + b"\0\0" + rec[18:BLOCK_BYTES], 0)
    heights = np.frombuffer(rec, "<i2", 28 * 32, 22).reshape(28, 32)
    # row x north, column y east, from the corner: the slope's heights there (int16 m)
    assert heights[0, 0] == round(Slope().height_amsl(lat * 1e-7, lon * 1e-7))
    assert heights[27, 0] > heights[0, 0] and heights[0, 31] > heights[0, 0]


def test_a_damaged_or_foreign_record_is_read_as_nothing_held(tmp_path):
    filled(tmp_path)
    path = tmp_path / "N23E113.DAT"
    data = bytearray(path.read_bytes())
    info = grid_info(int(LAT * 1e7), int(LON * 1e7), 100)
    at = (east_blocks(23, 113, 100) * info.grid_idx[0] + info.grid_idx[1]) * RECORD_BYTES
    assert unpack(bytes(data[at:at + RECORD_BYTES]), info.corner, 100) is not None
    assert unpack(bytes(data[at:at + RECORD_BYTES]), info.corner, 30) is None       # another spacing
    data[at + 100] ^= 0xFF                                                            # a flipped byte: bad CRC
    path.write_bytes(bytes(data))
    again = GcsTerrain(store=TerrainStore(tmp_path))
    from uavmath.terrain import TerrainError
    with pytest.raises(TerrainError):
        again.height_amsl(LAT, LON)
    assert again.request(0.0, LAT, LON)[:2] == info.corner        # asked of the ground station again


def test_an_unwritable_directory_is_noted_and_the_terrain_still_works(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    store = TerrainStore(blocker / "terrain")
    t = GcsTerrain(store=store)
    served(t, Slope(), LAT, LON)
    t.flush(most=99)
    assert store.failed and "terrain" in store.failed
    assert math.isfinite(t.height_amsl(LAT, LON))


def test_a_peer_cannot_make_blocks_off_the_earth_or_a_record_claim_pieces_a_block_lacks(tmp_path):
    """A TERRAIN_CHECK may name any latitude: one off the earth makes no block (it would not fit
    the record's int8 degrees, and the write would fail every step); a record whose bitmap claims
    bits beyond the block's 56 pieces (the CRC is no secret) is read as nothing held."""
    from uavmath.terrain import TerrainError
    import binascii
    t = GcsTerrain(store=TerrainStore(tmp_path))
    with pytest.raises(TerrainError, match="not a place on the earth"):
        t.height_amsl(150.0, 10.0)
    assert t.blocks == []
    filled(tmp_path)
    info = grid_info(int(LAT * 1e7), int(LON * 1e7), 100)
    path = tmp_path / "N23E113.DAT"
    data = bytearray(path.read_bytes())
    at = (east_blocks(23, 113, 100) * info.grid_idx[0] + info.grid_idx[1]) * RECORD_BYTES
    data[at:at + 8] = struct.pack("<Q", (1 << 63) | ALL_PIECES)
    data[at + 16:at + 18] = b"\0\0"
    data[at + 16:at + 18] = struct.pack("<H", binascii.crc_hqx(bytes(data[at:at + BLOCK_BYTES]), 0))
    assert unpack(bytes(data[at:at + RECORD_BYTES]), info.corner, 100) is None
