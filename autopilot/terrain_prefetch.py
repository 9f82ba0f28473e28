"""Terrain fetched ahead for the mission and the rally points, and the arming check on it, as
AP_Terrain does (TerrainMission.cpp's update_mission_data and update_rally_data, AP_Terrain's
pre_arm_checks, AP_Arming::terrain_checks).

ArduPlane looks the terrain up around every NAV_WAYPOINT (and spline waypoint) that has a
position: four points ten grid spacings away at 45, 135, 225 and 315 degrees, then the waypoint
itself, and at every rally point; with terrain asked of the ground station each lookup makes its
block wanted, so the next TERRAIN_REQUESTs ask for it. It moves on only once nothing is pending,
at most 20 points a call, and starts again when the mission, the rally points or the spacing
change. While that is not done, or grids are pending, or the terrain under the aircraft or at home
is unknown, a mission that needs terrain (one with items in the terrain frame) may not arm:
"waiting for terrain data". With TERRAIN_ENABLE 0 it may not arm either: "terrain disabled".
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .terrain_grid import offset

WAITING = "waiting for terrain data"
DISABLED = "terrain disabled"
POINTS_PER_UPDATE = 20          # update_mission_data: "don't do more than 20 waypoints at a time"
AROUND_SPACINGS = 10            # the four points around a waypoint, in grid spacings
PREFETCHED = (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT)


def needs_terrain(items) -> bool:
    """AP_Mission::contains_terrain_alt_items: any item whose altitude is above the terrain."""
    return any(it.frame == mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT for it in items)


def mission_points(items, spacing_m: float) -> list[tuple[float, float]]:
    """The places update_mission_data looks up, in its order (lat, lon degrees)."""
    out = []
    for it in items[1:]:                       # (index 0 is home)
        if it.command not in PREFETCHED or not it.placed:
            continue
        e7 = (int(round(it.lat_deg * 1e7)), int(round(it.lon_deg * 1e7)))
        d = AROUND_SPACINGS * spacing_m
        for k in range(4):                     # location_update(loc, 45 + 90 k, 10 spacings)
            b = math.radians(45.0 + 90.0 * k)
            la, lo = offset(*e7, d * math.cos(b), d * math.sin(b))
            out.append((la * 1e-7, lo * 1e-7))
        out.append((it.lat_deg, it.lon_deg))
    return out


class TerrainPrefetch:
    """Where the look-ahead over the mission and the rally points has got to."""

    def __init__(self) -> None:
        self._key = None           # (mission version, rally version, spacing) last started on
        self._mission: list = []   # what is left to look up: (lat, lon) in order
        self._rally: list = []

    def done_for(self, key) -> bool:
        """Every look-up made for this mission, these rally points and this spacing (`key`, as
        update takes it: a plan changed since the last update is not done)."""
        return self._key == key and not self._mission and not self._rally

    def update(self, key, mission, rally, spacing_m: float, terrain_at, pending: int) -> None:
        """Go on with the look-ups (`terrain_at(lat, lon)`: a height or None). `key` changes when
        the mission, the rally points or the spacing do: then it starts again."""
        if key != self._key:
            self._key = key
            self._mission = mission_points(mission, spacing_m)
            self._rally = [(it.lat_deg, it.lon_deg) for it in rally]
        if pending:                # "wait till we have fully filled the current set of grids"
            return
        for todo, most in ((self._mission, POINTS_PER_UPDATE), (self._rally, math.inf)):
            n = 0
            while todo and n < most and terrain_at(*todo[0]) is not None:  # (None: again next time)
                todo.pop(0)
                n += 1
