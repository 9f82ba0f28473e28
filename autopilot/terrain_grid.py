"""Terrain data asked of the ground stations, kept as AP_Terrain keeps it (TerrainGCS.cpp,
TerrainUtil.cpp, AP_Terrain.cpp): what the autopilot flies on when it is given no tiles of its own.

The world is cut into blocks of 28 x 32 points TERRAIN_SPACING metres apart (x north, y east),
each block's south-west corner on a lattice that starts at a whole degree of latitude and
longitude, neighbouring blocks overlapping by one row and column so any point is interpolated
inside one block. A block is filled in 4 x 4 pieces, one TERRAIN_DATA each (`gridbit` = 8 x the
piece's row of pieces + its column, 56 of them), asked for with TERRAIN_REQUEST (the block's corner,
the spacing, a mask of the pieces missing). As AP_Terrain: every link that sends TERRAIN_REPORT
asks at most every 2 s for the missing pieces of the block under the aircraft, then of the eight
around it, then of any other block held; twelve blocks are held, the least recently used given
up; heights are int16 metres, bilinear between points; a height is known only where all four
points around it have arrived. Positions use ArduPilot's own flat-earth arithmetic on 1e-7
degree integers (Location's offset and get_distance_NE), so the corners asked for are the ones
ArduPilot would ask for, and a ground station that answers ArduPilot answers this.
Blocks are kept on disk as ArduPilot keeps them (terrain_disk.py: its terrain/ directory of .DAT
files), so a restarted autopilot asks only for what it has never been sent.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uavmath.terrain import TerrainError

PIECE = 4                     # TERRAIN_GRID_MAVLINK_SIZE: one TERRAIN_DATA carries 4 x 4 heights
PIECES_X, PIECES_Y = 7, 8     # TERRAIN_GRID_BLOCK_MUL_X/Y: a block is 7 x 8 pieces
SIZE_X, SIZE_Y = PIECE * PIECES_X, PIECE * PIECES_Y                      # 28 x 32 points
STEP_X, STEP_Y = PIECE * (PIECES_X - 1), PIECE * (PIECES_Y - 1)          # 24, 28: one point of overlap
ALL_PIECES = (1 << (PIECES_X * PIECES_Y)) - 1
BLOCKS_HELD = 12              # TERRAIN_GRID_BLOCK_CACHE_SIZE
REQUEST_INTERVAL_S = 2.0      # send_request: not again on a link within 2 s
NEIGHBOUR_REACH = 0.7         # send_request's reach to the eight blocks around, of a block's size
LOCATION_SCALING_FACTOR = 0.011131884502145034   # m per 1e-7 degree of latitude (ArduPilot's)


def longitude_scale(lat_e7: float) -> float:
    """ArduPilot's Location::longitude_scale: east metres per 1e-7 degree, over LOCATION_SCALING_FACTOR."""
    return max(0.01, min(1.0, math.cos(math.radians(lat_e7 * 1e-7))))


def offset(lat_e7: int, lon_e7: int, north_m: float, east_m: float) -> tuple[int, int]:
    """Location::offset: the point north_m and east_m away, in 1e-7 degrees (truncated as int32)."""
    dlat = int(north_m / LOCATION_SCALING_FACTOR)
    dlng = int(east_m / LOCATION_SCALING_FACTOR / longitude_scale(lat_e7 + dlat / 2))
    return lat_e7 + dlat, lon_e7 + dlng


def distance_ne(lat0_e7: int, lon0_e7: int, lat1_e7: int, lon1_e7: int) -> tuple[float, float]:
    """Location::get_distance_NE: metres north and east from point 0 to point 1."""
    return ((lat1_e7 - lat0_e7) * LOCATION_SCALING_FACTOR,
            (lon1_e7 - lon0_e7) * LOCATION_SCALING_FACTOR * longitude_scale((lat0_e7 + lat1_e7) / 2))


@dataclass(frozen=True)
class GridInfo:
    """Where a point falls (calculate_grid_info): its block's corner, the grid square it is in
    (idx_x north, idx_y east) and where in that square (0..1)."""
    corner: tuple[int, int]
    idx_x: int
    idx_y: int
    frac_x: float
    frac_y: float
    degrees: tuple[int, int] = (0, 0)    # the whole degrees the lattice starts from (lat, lon)
    grid_idx: tuple[int, int] = (0, 0)   # the block's place on that lattice (north, east)


def grid_info(lat_e7: int, lon_e7: int, spacing_m: int) -> GridInfo:
    # blocks start on whole degrees, rounded down (AP_Terrain: "(lat<0 ? lat-9999999 : lat) / 1e7")
    degrees = (lat_e7 // 10_000_000, lon_e7 // 10_000_000)
    ref = (degrees[0] * 10_000_000, degrees[1] * 10_000_000)
    north, east = distance_ne(*ref, lat_e7, lon_e7)
    ix, iy = int(north / spacing_m), int(east / spacing_m)
    gx, gy = ix // STEP_X, iy // STEP_Y
    corner = offset(*ref, gx * STEP_X * float(spacing_m), gy * STEP_Y * float(spacing_m))
    return GridInfo(corner, ix % STEP_X, iy % STEP_Y, (north - ix * spacing_m) / spacing_m,
                    (east - iy * spacing_m) / spacing_m, degrees, (gx, gy))


def piece_bit(x: int, y: int) -> int:
    """grid_bitnum: the piece holding point (x, y) of a block."""
    return (y // PIECE) + PIECES_Y * (x // PIECE)


@dataclass
class Block:
    corner: tuple[int, int]
    spacing: int
    heights: np.ndarray = field(default_factory=lambda: np.zeros((SIZE_X, SIZE_Y), dtype=np.int16))
    pieces: int = 0            # bitmap of the pieces arrived
    used: float = 0.0          # when last looked up (least recently used is given up)
    degrees: tuple[int, int] = (0, 0)    # (GridInfo's: where the block is kept on disk)
    grid_idx: tuple[int, int] = (0, 0)
    dirty: bool = False        # pieces arrived that the disk does not have yet

    def has(self, x: int, y: int) -> bool:
        return bool(self.pieces >> piece_bit(x, y) & 1)


class GcsTerrain:
    """The terrain model (uavmath.terrain's interface: height_amsl, tiles_loaded, describe) of
    what the ground stations sent, and what to ask them for."""

    def __init__(self, spacing_m: int = 100, store=None) -> None:
        """`store` (terrain_disk.TerrainStore): where blocks are kept between runs; None: nowhere."""
        self.spacing = int(spacing_m)
        self.blocks: list[Block] = []
        self.store = store
        self._uses = 0                # counts every look at a block: its order is the blocks' use order

    def set_spacing(self, spacing_m: int) -> None:
        """TERRAIN_SPACING changed: blocks of another spacing are of no use (ArduPilot ignores them)."""
        if int(spacing_m) != self.spacing:
            for b in self.blocks:
                self._save(b)
            self.spacing = int(spacing_m)
            self.blocks = [b for b in self.blocks if b.spacing == self.spacing]

    def _block(self, corner: tuple[int, int], info: GridInfo | None = None) -> Block | None:
        """The block held with this corner; with `info` (the place's), made when not held: read
        from the store if it has it, else empty (the least recently used given up for it)."""
        self._uses += 1
        for b in self.blocks:
            if b.corner == corner and b.spacing == self.spacing:
                b.used = self._uses
                return b
        if info is None:
            return None
        if len(self.blocks) >= BLOCKS_HELD:
            old = min(self.blocks, key=lambda b: b.used)
            self._save(old)
            self.blocks.remove(old)
        b = Block(corner, self.spacing, used=self._uses, degrees=info.degrees, grid_idx=info.grid_idx)
        if self.store is not None:
            kept = self.store.read(b)
            if kept is not None:
                b.pieces, b.heights = kept
        self.blocks.append(b)
        return b

    def _save(self, b: Block) -> None:
        try:
            if b.dirty and self.store is not None:
                self.store.write(b)
        finally:
            b.dirty = False

    def flush(self, most: int = 1) -> None:
        """Write up to `most` blocks with new pieces to the store (AP_Terrain writes one at a time,
        from its IO thread, as they change)."""
        for b in [b for b in self.blocks if b.dirty][:most]:
            self._save(b)

    def height_amsl(self, lat_deg: float, lon_deg: float) -> float:
        """The height (m AMSL) at a point, bilinear in its block; TerrainError where not all
        four points around it have arrived."""
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):   # (a peer's TERRAIN_CHECK may say anything)
            raise TerrainError(f"no terrain at {lat_deg:.6f},{lon_deg:.6f}: not a place on the earth")
        info = grid_info(int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), self.spacing)
        b = self._block(info.corner, info)   # (a lookup makes the block wanted, as find_grid_cache)
        x, y = info.idx_x, info.idx_y
        if not (b.has(x, y) and b.has(x, y + 1) and b.has(x + 1, y) and b.has(x + 1, y + 1)):
            raise TerrainError(f"no terrain data yet at {lat_deg:.6f},{lon_deg:.6f} (asked of the ground station)")
        h = b.heights
        west = (1.0 - info.frac_x) * float(h[x, y]) + info.frac_x * float(h[x + 1, y])
        east = (1.0 - info.frac_x) * float(h[x, y + 1]) + info.frac_x * float(h[x + 1, y + 1])
        return (1.0 - info.frac_y) * west + info.frac_y * east

    def request(self, now_s: float, lat_deg: float, lon_deg: float,
                last_asked_s: float | None = None) -> tuple[int, int, int, int] | None:
        """The TERRAIN_REQUEST (corner lat, lon in 1e-7 deg, spacing, mask of missing pieces) a
        link sends now with the aircraft at (lat, lon), or None: all held, or that link (the
        caller keeps when: AP_Terrain's last_request_time_ms per channel) asked < 2 s ago."""
        if last_asked_s is not None and now_s - last_asked_s < REQUEST_INTERVAL_S:
            return None
        lat, lon = int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7))
        places = [grid_info(lat, lon, self.spacing)]
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                n, e = dx * SIZE_X * NEIGHBOUR_REACH * self.spacing, dy * SIZE_Y * NEIGHBOUR_REACH * self.spacing
                places.append(grid_info(*offset(lat, lon, n, e), self.spacing))
        wanted = [(p.corner, p) for p in places] + [(b.corner, None) for b in self.blocks if b.spacing == self.spacing]
        for corner, info in wanted:
            b = self._block(corner, info)
            if b is not None and b.pieces != ALL_PIECES:
                return corner[0], corner[1], self.spacing, ALL_PIECES & ~b.pieces
        return None

    def take(self, lat_e7: int, lon_e7: int, spacing: int, gridbit: int, data) -> bool:
        """A TERRAIN_DATA: its 16 heights into the block asked for; False (ignored, as
        handle_terrain_data) for a block not held, another spacing, or a gridbit beyond 55."""
        if spacing != self.spacing or not 0 <= gridbit < PIECES_X * PIECES_Y:
            return False
        b = self._block((lat_e7, lon_e7))
        if b is None:
            return False
        x0, y0 = (gridbit // PIECES_Y) * PIECE, (gridbit % PIECES_Y) * PIECE
        b.heights[x0:x0 + PIECE, y0:y0 + PIECE] = np.asarray(data, dtype=np.int16).reshape(PIECE, PIECE)
        b.pieces |= 1 << gridbit
        b.dirty = True
        return True

    def statistics(self) -> tuple[int, int]:
        """(pending, loaded) pieces over the blocks held, as get_statistics for TERRAIN_REPORT."""
        loaded = sum(bin(b.pieces).count("1") for b in self.blocks if b.spacing == self.spacing)
        held = sum(1 for b in self.blocks if b.spacing == self.spacing)
        return held * PIECES_X * PIECES_Y - loaded, loaded

    @property
    def tiles_loaded(self) -> int:
        return self.statistics()[1]

    def describe(self) -> str:
        pending, loaded = self.statistics()
        return f"terrain from the ground station ({loaded} of {loaded + pending} grids of {self.spacing} m)"
