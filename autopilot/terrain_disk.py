"""Terrain blocks kept on disk as ArduPilot keeps them (TerrainIO.cpp; the same files
create_terrain.py writes and MAVProxy and Mission Planner copy to an SD card's APM/TERRAIN).

One file per whole degree, named after its south-west corner (S36E149.DAT, N23E113.DAT). A block
of AP_Terrain's lattice (terrain_grid.py) sits at (east_blocks x grid_idx_x + grid_idx_y) x 2048
bytes, east_blocks being the degree's width in blocks of 28 spacings plus two. Each 2048-byte
record is the packed grid_block (little-endian): the bitmap of the 4x4 pieces held (uint64), the
corner (int32 lat, lon in 1e-7 degrees), the CRC (uint16: CRC-16/XMODEM, ArduPilot's
crc16_ccitt, of the 1821-byte struct taken with the CRC 0), the format version (1), the spacing
(uint16 m), the heights (int16 m, 28 rows north of 32 east), grid_idx_x, grid_idx_y (uint16),
lon_degrees (int16), lat_degrees (int8), then zeros. A record that is short, empty, for another
corner or spacing, of another version or with a bad CRC is read as nothing held, as read_block
does: the pieces are asked of the ground station again.

*Differs*: read and written at once, not from an IO thread (a record is 2 KB), and not fsync'd.
"""
from __future__ import annotations

import binascii
import struct
from pathlib import Path

import numpy as np

from .terrain_grid import ALL_PIECES, SIZE_X, SIZE_Y, STEP_Y, distance_ne, offset

RECORD_BYTES = 2048
FORMAT_VERSION = 1
HEADER = struct.Struct("<QiiHHH")       # bitmap, lat, lon, crc, version, spacing
TRAILER = struct.Struct("<HHhb")        # grid_idx_x, grid_idx_y, lon_degrees, lat_degrees
BLOCK_BYTES = HEADER.size + SIZE_X * SIZE_Y * 2 + TRAILER.size   # 1821: sizeof(struct grid_block)
CORNER_SLACK = 5                        # TERRAIN_MARGIN's 0.05 m, in 1e-7 degrees (generators round differently)


def file_name(lat_degrees: int, lon_degrees: int) -> str:
    return (f"{'S' if lat_degrees < 0 else 'N'}{abs(lat_degrees):02d}"
            f"{'W' if lon_degrees < 0 else 'E'}{abs(lon_degrees):03d}.DAT")


def east_blocks(lat_degrees: int, lon_degrees: int, spacing_m: int) -> int:
    """Blocks per row of a degree's file: the degree's width, two blocks more, in steps of 28 spacings."""
    lat, lon = lat_degrees * 10_000_000, lon_degrees * 10_000_000
    lat2, lon2 = offset(lat, lon + 10_000_000, 0.0, 2.0 * spacing_m * SIZE_Y)
    return int(distance_ne(lat, lon, lat2, lon2)[1] / (spacing_m * STEP_Y))


def crc(record: bytes) -> int:
    """ArduPilot's get_block_crc: crc16_ccitt (XMODEM) of the struct with its CRC field zeroed."""
    return binascii.crc_hqx(record[:16] + b"\0\0" + record[18:BLOCK_BYTES], 0)


def pack(block) -> bytes:
    body = (HEADER.pack(block.pieces, block.corner[0], block.corner[1], 0, FORMAT_VERSION, block.spacing)
            + np.ascontiguousarray(block.heights, dtype="<i2").tobytes()
            + TRAILER.pack(block.grid_idx[0], block.grid_idx[1], block.degrees[1], block.degrees[0]))
    body = body[:16] + struct.pack("<H", crc(body)) + body[18:]
    return body + bytes(RECORD_BYTES - len(body))


def unpack(record: bytes, corner: tuple[int, int], spacing_m: int) -> tuple[int, np.ndarray] | None:
    """(pieces, heights) of a record for this corner and spacing; None for anything else."""
    if len(record) < BLOCK_BYTES:
        return None
    pieces, lat, lon, check, version, spacing = HEADER.unpack_from(record)
    if (pieces == 0 or pieces & ~ALL_PIECES or version != FORMAT_VERSION or spacing != spacing_m or check != crc(record)
            or abs(lat - corner[0]) > CORNER_SLACK or abs(lon - corner[1]) > CORNER_SLACK):
        return None
    heights = np.frombuffer(record, dtype="<i2", count=SIZE_X * SIZE_Y, offset=HEADER.size)
    return pieces, heights.reshape(SIZE_X, SIZE_Y).astype(np.int16)


class TerrainStore:
    """A directory of degree files (ArduPilot SITL's terrain/, a board's APM/TERRAIN)."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.failed: str | None = None   # the first IO error (then nothing more is tried, as io_failure)

    def _where(self, block) -> tuple[Path, int]:
        lat_d, lon_d = block.degrees
        index = east_blocks(lat_d, lon_d, block.spacing) * block.grid_idx[0] + block.grid_idx[1]
        return self.directory / file_name(lat_d, lon_d), index * RECORD_BYTES

    def read(self, block) -> tuple[int, np.ndarray] | None:
        if self.failed:
            return None
        path, at = self._where(block)
        try:
            with open(path, "rb") as f:
                f.seek(at)
                record = f.read(RECORD_BYTES)
        except FileNotFoundError:
            return None
        except OSError as e:
            self.failed = f"{path}: {e}"
            return None
        return unpack(record, block.corner, block.spacing)

    def write(self, block) -> None:
        if self.failed:
            return
        path, at = self._where(block)
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            record = pack(block)   # (struct.error for a block off the earth: none is ever made)
            with open(path, "r+b" if path.exists() else "w+b") as f:
                f.seek(at)
                f.write(record)
        except (OSError, struct.error) as e:
            self.failed = f"{path}: {e}"
