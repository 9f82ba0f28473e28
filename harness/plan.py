"""Building missions in code: items from local offsets about home (tests, benchmarks, comparisons)."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import FENCE, MISSION_COMMANDS, RALLY, MissionItem
from uavmath.geodesy import Home, ned_to_geodetic

REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT


def _has_position(step: tuple) -> bool:
    """A command whose position AP_Mission ignores never has one; one whose position is optional
    (DO_LAND_START, DO_SET_ROI, ...) has one when the step gives north, east and altitude."""
    spec = MISSION_COMMANDS.get(step[0])
    position = spec.position if spec is not None else "required"
    return position == "required" or (position == "optional" and len(step) >= 4)


def mission(home: Home, *steps: tuple) -> tuple[MissionItem, ...]:
    """Seq 0 is home; each step is (command, north_m, east_m, alt_above_home_m, p1, p2, p3, p4),
    trailing fields optional. Commands without a position (by autopilot.mission.MISSION_COMMANDS)
    take (command, p1, p2, p3, p4)."""
    items = [MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL,
                         lat_deg=home.lat_deg, lon_deg=home.lon_deg, alt_m=home.alt_m)]
    for seq, step in enumerate(steps, start=1):
        cmd = step[0]
        if not _has_position(step):
            p = list(step[1:]) + [0.0] * (4 - len(step[1:]))
            items.append(MissionItem(seq, cmd, mavlink.MAV_FRAME_MISSION, *p[:4]))
            continue
        n, e, alt = step[1:4]
        p = list(step[4:]) + [0.0] * (4 - len(step[4:]))
        lat, lon, _ = ned_to_geodetic(home, n, e, 0.0)
        items.append(MissionItem(seq, cmd, REL, *p[:4], lat, lon, alt))
    return tuple(items)


def square(home: Home, side: float = 300.0, alt: float = 60.0, laps: int = 1, land: bool = True):
    """Hand-launch, `laps` laps of a square (DO_JUMP), and a landing back at home."""
    c = mavlink
    steps = [(c.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0),
             (c.MAV_CMD_NAV_WAYPOINT, side, 0, alt), (c.MAV_CMD_NAV_WAYPOINT, side, side, alt),
             (c.MAV_CMD_NAV_WAYPOINT, 0, side, alt), (c.MAV_CMD_NAV_WAYPOINT, 0, 0, alt)]
    if laps > 1:
        steps.append((c.MAV_CMD_DO_JUMP, 2, laps - 1))
    if land:
        steps += [(c.MAV_CMD_NAV_WAYPOINT, side, 0, 30.0), (c.MAV_CMD_NAV_LAND, 0, 0, 0.0)]
    return mission(home, *steps)


def fence_box(home: Home, n0: float, e0: float, n1: float, e1: float) -> list[MissionItem]:
    """An inclusion fence: the rectangle between two corners given as north/east offsets (m)."""
    corners = [(n0, e0), (n1, e0), (n1, e1), (n0, e1)]
    out = []
    for k, (n, e) in enumerate(corners):
        lat, lon, _ = ned_to_geodetic(home, n, e, 0.0)
        out.append(MissionItem(k, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_FRAME_GLOBAL,
                               param1=len(corners), lat_deg=lat, lon_deg=lon, mission_type=FENCE))
    return out


def rally_point(home: Home, n: float, e: float, alt_above_home: float, seq: int = 0) -> MissionItem:
    lat, lon, _ = ned_to_geodetic(home, n, e, 0.0)
    return MissionItem(seq, mavlink.MAV_CMD_NAV_RALLY_POINT, REL, lat_deg=lat, lon_deg=lon,
                       alt_m=alt_above_home, mission_type=RALLY)
