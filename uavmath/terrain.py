"""Terrain models: the ground's height above mean sea level at a latitude and longitude.

`Flat(altitude)` is level ground (what both programs fly over when no terrain is given).
`SrtmTerrain(directory)` reads SRTM `.hgt` tiles from a directory: one tile per 1 x 1 degree cell,
named after its south-west corner (S36E149.hgt covers 36..35 S, 149..150 E), big-endian int16
metres, rows from north to south, 1201 x 1201 samples (SRTM3, 3 arc seconds) or 3601 x 3601
(SRTM1, 1 arc second), edges shared with the neighbours, -32768 where the survey has no value.
Heights between samples are bilinear. Tiles are memory-mapped when first asked for, so a directory
holding a continent costs only the pages flown over.

Both programs use the same model, each as ArduPilot does (AP_Terrain, SIM_Aircraft's
ground_height_difference): what matters is the terrain's rise from home, so a home altitude that
disagrees with the tiles by a few metres moves nothing.

Reading the directory is the one I/O here, done as the model is made (names and sizes checked at
once: a bad tile is refused naming its file) and as a tile is first used; a lookup is arithmetic.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

VOID = -32768  # SRTM's "no value" sample
# Samples per side: SRTM3 (3 arc seconds), SRTM1 (1 arc second).
TILE_SIDES = {1201 * 1201 * 2: 1201, 3601 * 3601 * 2: 3601}
_NAME = re.compile(r"^([NS])(\d{2})([EW])(\d{3})\.hgt$", re.IGNORECASE)


class TerrainError(ValueError):
    """A terrain directory or tile that cannot be used, or a place no tile covers; the message
    names the file (or the tile's name) and what is wrong."""


class Flat:
    """Level ground at one altitude (m AMSL)."""

    def __init__(self, altitude_m: float) -> None:
        if not math.isfinite(altitude_m):
            raise TerrainError(f"flat terrain altitude {altitude_m!r} m is not finite")
        self.altitude_m = float(altitude_m)

    def height_amsl(self, lat_deg: float, lon_deg: float) -> float:
        return self.altitude_m

    @property
    def tiles_loaded(self) -> int:
        return 0

    def describe(self) -> str:
        return f"level ground at {self.altitude_m:g} m"


def tile_name(lat_deg: float, lon_deg: float) -> str:
    """The .hgt file covering (lat, lon): its south-west corner's whole degrees (S36E149.hgt)."""
    la, lo = math.floor(lat_deg), math.floor(lon_deg)
    return f"{'N' if la >= 0 else 'S'}{abs(la):02d}{'E' if lo >= 0 else 'W'}{abs(lo):03d}.hgt"


def _corner(name: str) -> tuple[int, int] | None:
    m = _NAME.match(name)
    if m is None:
        return None
    ns, la, ew, lo = m.groups()
    return (int(la) * (1 if ns.upper() == "N" else -1), int(lo) * (1 if ew.upper() == "E" else -1))


class SrtmTerrain:
    """SRTM1/SRTM3 .hgt tiles from a directory (see the module docstring)."""

    def __init__(self, directory: str | Path) -> None:
        d = Path(directory)
        if not d.is_dir():
            raise TerrainError(f"terrain directory {str(d)!r} does not exist or is not a directory")
        self.directory = d
        self._paths: dict[tuple[int, int], Path] = {}
        self._sides: dict[tuple[int, int], int] = {}
        for p in sorted(d.iterdir()):
            corner = _corner(p.name)
            if corner is None or not p.is_file():
                continue
            la, lo = corner
            if not (-90 <= la < 90 and -180 <= lo < 180):
                raise TerrainError(f"{p}: no such 1-degree tile (its corner {la}, {lo} is off the globe)")
            size = p.stat().st_size
            if size not in TILE_SIDES:
                raise TerrainError(f"{p}: {size} bytes is not an SRTM tile ({1201 * 1201 * 2} bytes for "
                                   f"SRTM3 1201x1201, {3601 * 3601 * 2} for SRTM1 3601x3601)")
            if corner in self._paths:
                raise TerrainError(f"{p}: a second file for tile {tile_name(la, lo)} "
                                   f"(also {self._paths[corner].name})")
            self._paths[corner] = p
            self._sides[corner] = TILE_SIDES[size]
        if not self._paths:
            raise TerrainError(f"terrain directory {str(d)!r} holds no SRTM .hgt tiles (names like S36E149.hgt)")
        self._tiles: dict[tuple[int, int], np.ndarray] = {}

    @property
    def tiles_loaded(self) -> int:
        """How many tiles have been opened (memory-mapped) so far."""
        return len(self._tiles)

    def describe(self) -> str:
        return f"{len(self._paths)} SRTM tile(s) in {self.directory}"

    def covers(self, lat_deg: float, lon_deg: float) -> bool:
        return (math.floor(lat_deg), math.floor(lon_deg)) in self._paths

    def _tile(self, corner: tuple[int, int], lat_deg: float, lon_deg: float) -> np.ndarray:
        tile = self._tiles.get(corner)
        if tile is None:
            path = self._paths.get(corner)
            if path is None:
                raise TerrainError(f"no terrain tile {tile_name(lat_deg, lon_deg)} in {self.directory} "
                                   f"for {lat_deg:.6f}, {lon_deg:.6f}")
            n = self._sides[corner]
            # a plain ndarray over the mapping: memmap's subclass costs microseconds per index
            tile = np.asarray(np.memmap(path, dtype=">i2", mode="r", shape=(n, n)))
            self._tiles[corner] = tile
        return tile

    def height_amsl(self, lat_deg: float, lon_deg: float) -> float:
        """The ground's height (m AMSL) at (lat, lon), bilinear between the tile's samples."""
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            raise TerrainError(f"terrain asked at a non-finite position {lat_deg!r}, {lon_deg!r}")
        la, lo = math.floor(lat_deg), math.floor(lon_deg)
        if (la, lo) not in self._paths:  # on a shared edge, the tile south or west has it too
            for c in ((la - 1, lo), (la, lo - 1), (la - 1, lo - 1)):
                if c in self._paths and c[0] + 1 >= lat_deg and c[1] + 1 >= lon_deg:
                    la, lo = c
                    break
        tile = self._tile((la, lo), lat_deg, lon_deg)
        last = tile.shape[0] - 1
        # Row 0 is the tile's north edge, column 0 its west edge; a point on the far edge uses
        # the last cell (its weight lands wholly on the edge samples).
        y = (la + 1 - lat_deg) * last
        x = (lon_deg - lo) * last
        i, j = min(int(y), last - 1), min(int(x), last - 1)
        fy, fx = y - i, x - j
        h00, h01 = tile.item(i, j), tile.item(i, j + 1)
        h10, h11 = tile.item(i + 1, j), tile.item(i + 1, j + 1)
        if VOID in (h00, h01, h10, h11):
            return self._around_void(tile, i, j, fy, fx, lat_deg, lon_deg)
        return ((h00 * (1.0 - fx) + h01 * fx) * (1.0 - fy)
                + (h10 * (1.0 - fx) + h11 * fx) * fy)

    def _around_void(self, tile, i: int, j: int, fy: float, fx: float, lat_deg: float, lon_deg: float) -> float:
        """Bilinear over the cell's surveyed corners only (their weights renormalised): a void
        sample is a hole in the survey, not a pit at -32768 m."""
        total = weight = 0.0
        surveyed = []
        for di, dj, w in ((0, 0, (1 - fy) * (1 - fx)), (0, 1, (1 - fy) * fx),
                          (1, 0, fy * (1 - fx)), (1, 1, fy * fx)):
            h = tile.item(i + di, j + dj)
            if h != VOID:
                total += w * h
                weight += w
                surveyed.append(h)
        if not surveyed:
            raise TerrainError(f"{self._paths[(math.floor(lat_deg), math.floor(lon_deg))]}: no surveyed "
                               f"height near {lat_deg:.6f}, {lon_deg:.6f} (void samples)")
        # On a void sample itself the surveyed corners weigh nothing: their mean, then.
        return total / weight if weight > 0.0 else sum(surveyed) / len(surveyed)


def load_terrain(directory: str | Path | None, home_alt_m: float) -> SrtmTerrain | Flat:
    """The terrain a program flies over: the tiles in `directory`, else level ground at home's
    altitude."""
    return Flat(home_alt_m) if directory is None else SrtmTerrain(directory)


TerrainModel = SrtmTerrain | Flat  # what the programs take: tiles, or level ground
