"""Mission files users already have: QGC WPL 110 `.waypoints` (line 0 is home) and
QGroundControl `.plan` JSON (mission, geofence, rally points). A malformed file is refused before
anything is sent, with the line or key that is wrong."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import FENCE, MISSION, RALLY, MissionItem, validate_plan

C = mavlink


class MissionFileError(ValueError):
    pass


@dataclass
class Plan:
    mission: list[MissionItem] = field(default_factory=list)
    fence: list[MissionItem] = field(default_factory=list)
    rally: list[MissionItem] = field(default_factory=list)

    @property
    def home(self) -> tuple[float, float, float] | None:
        if not self.mission:
            return None
        h = self.mission[0]
        return h.lat_deg, h.lon_deg, h.alt_m


def load(path: str | Path) -> Plan:
    """Read, parse and validate as the vehicle would: refused with the first problems named."""
    plan = parse(path)
    for name, problems in plan_problems(plan).items():
        if problems:
            raise MissionFileError(f"{path}: {name}: " + "; ".join(str(p) for p in problems[:5]))
    return plan


def parse(path: str | Path) -> Plan:
    """Read and parse, refusing only what is not a mission file; the plan is not validated."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise MissionFileError(f"{path}: cannot read: {e}") from None
    if text.lstrip().startswith("QGC WPL"):
        return parse_waypoints(text, str(path))
    if text.lstrip().startswith("{"):
        return parse_plan_json(text, str(path))
    raise MissionFileError(f"{path}: line 1: neither 'QGC WPL 110' nor a QGroundControl .plan (JSON)")


def plan_problems(plan: Plan) -> dict:
    """validate_plan's problems for each of the three plans, by name."""
    return {name: validate_plan(items, kind, 700) for kind, items, name in (
        (MISSION, plan.mission, "mission"), (FENCE, plan.fence, "fence"), (RALLY, plan.rally, "rally"))}


def parse_waypoints(text: str, source: str) -> Plan:
    lines = text.splitlines()
    head = lines[0].split()
    if head[:3] != ["QGC", "WPL", "110"]:
        raise MissionFileError(f"{source}: line 1: expected 'QGC WPL 110', got {lines[0]!r}")
    items = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cols = line.split("\t") if "\t" in line else line.split()
        if len(cols) != 12:
            raise MissionFileError(f"{source}: line {lineno}: expected 12 columns, found {len(cols)}")
        try:
            seq, _cur, frame, cmd = (int(c) for c in cols[:4])
            p = [float(c) for c in cols[4:11]]
            auto = int(cols[11])
        except ValueError as e:
            raise MissionFileError(f"{source}: line {lineno}: {e}") from None
        if seq != len(items):
            raise MissionFileError(f"{source}: line {lineno}: index {seq}, expected {len(items)}")
        items.append(MissionItem(seq, cmd, frame, *p[:4], p[4], p[5], p[6], bool(auto)))
    if not items:
        raise MissionFileError(f"{source}: no items (line 2 must be home)")
    return Plan(mission=items)


def format_waypoints(items: list[MissionItem]) -> str:
    out = ["QGC WPL 110"]
    for it in items:
        vals = [it.seq, 1 if it.seq == 0 else 0, it.frame, it.command, it.param1, it.param2, it.param3,
                it.param4, it.lat_deg, it.lon_deg, it.alt_m, int(it.autocontinue)]
        out.append("\t".join(f"{v:.8f}" if isinstance(v, float) else str(v) for v in vals))
    return "\n".join(out) + "\n"


def _num(x, where: str) -> float:
    if x is None:
        return math.nan
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise MissionFileError(f"{where}: expected a number, got {x!r}")
    return float(x)


def parse_plan_json(text: str, source: str) -> Plan:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise MissionFileError(f"{source}: line {e.lineno}: not valid JSON: {e.msg}") from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise MissionFileError(f"{source}: key 'fileType' must be \"Plan\"")
    m = doc.get("mission")
    if not isinstance(m, dict):
        raise MissionFileError(f"{source}: key 'mission' is missing")
    home = m.get("plannedHomePosition")
    if not (isinstance(home, list) and len(home) == 3):
        raise MissionFileError(f"{source}: key 'mission.plannedHomePosition' must be [lat, lon, alt]")
    hlat, hlon, halt = (_num(v, f"{source}: mission.plannedHomePosition") for v in home)
    items = [MissionItem(0, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL, lat_deg=hlat, lon_deg=hlon, alt_m=halt)]
    raw = m.get("items", [])
    if not isinstance(raw, list):
        raise MissionFileError(f"{source}: key 'mission.items' must be a list")
    jump_ids: dict[int, int] = {}
    pending_jumps = []
    for k, it in enumerate(raw):
        where = f"{source}: mission.items[{k}]"
        if not isinstance(it, dict):
            raise MissionFileError(f"{where}: expected an object")
        if it.get("type") != "SimpleItem":
            raise MissionFileError(f"{where}: type {it.get('type')!r} is not supported (only SimpleItem; "
                                   "convert surveys to waypoints in QGroundControl)")
        params = it.get("params")
        if not (isinstance(params, list) and len(params) == 7):
            raise MissionFileError(f"{where}.params: expected 7 numbers")
        p = [_num(v, f"{where}.params[{i}]") for i, v in enumerate(params)]
        for key in ("command", "frame"):
            if not isinstance(it.get(key), int):
                raise MissionFileError(f"{where}.{key}: expected an integer")
        seq = len(items)
        if isinstance(it.get("doJumpId"), int):
            jump_ids[it["doJumpId"]] = seq
        items.append(MissionItem(seq, it["command"], it["frame"], *p[:4], p[4], p[5], p[6],
                                 bool(it.get("autoContinue", True))))
        if it["command"] == C.MAV_CMD_DO_JUMP:
            pending_jumps.append((seq, where))
    for seq, where in pending_jumps:  # .plan DO_JUMPs name a doJumpId; on the vehicle it is a seq
        target = items[seq].param1
        if int(target) not in jump_ids:
            raise MissionFileError(f"{where}.params[0]: DO_JUMP to doJumpId {target:g}, which no item has")
        old = items[seq]
        items[seq] = MissionItem(**{**old.__dict__, "param1": float(jump_ids[int(target)])})
    fence: list[MissionItem] = []
    gf = doc.get("geoFence", {}) or {}
    for k, poly in enumerate(gf.get("polygons", [])):
        where = f"{source}: geoFence.polygons[{k}]"
        pts = poly.get("polygon") if isinstance(poly, dict) else None
        if not (isinstance(pts, list) and len(pts) >= 3):
            raise MissionFileError(f"{where}.polygon: expected at least 3 [lat, lon] points")
        cmd = (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if poly.get("inclusion", True)
               else C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        for j, pt in enumerate(pts):
            if not (isinstance(pt, list) and len(pt) == 2):
                raise MissionFileError(f"{where}.polygon[{j}]: expected [lat, lon]")
            lat, lon = (_num(v, f"{where}.polygon[{j}]") for v in pt)
            fence.append(MissionItem(len(fence), cmd, C.MAV_FRAME_GLOBAL, float(len(pts)),
                                     lat_deg=lat, lon_deg=lon, mission_type=FENCE))
    for k, circ in enumerate(gf.get("circles", [])):
        where = f"{source}: geoFence.circles[{k}]"
        c = circ.get("circle") if isinstance(circ, dict) else None
        if not (isinstance(c, dict) and isinstance(c.get("center"), list) and len(c["center"]) == 2):
            raise MissionFileError(f"{where}.circle: expected {{center: [lat, lon], radius}}")
        lat, lon = (_num(v, f"{where}.circle.center") for v in c["center"])
        cmd = (C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if circ.get("inclusion", True)
               else C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
        fence.append(MissionItem(len(fence), cmd, C.MAV_FRAME_GLOBAL, _num(c.get("radius"), f"{where}.circle.radius"),
                                 lat_deg=lat, lon_deg=lon, mission_type=FENCE))
    rally: list[MissionItem] = []
    for k, pt in enumerate((doc.get("rallyPoints", {}) or {}).get("points", [])):
        if not (isinstance(pt, list) and len(pt) == 3):
            raise MissionFileError(f"{source}: rallyPoints.points[{k}]: expected [lat, lon, alt]")
        lat, lon, alt = (_num(v, f"{source}: rallyPoints.points[{k}]") for v in pt)
        rally.append(MissionItem(len(rally), C.MAV_CMD_NAV_RALLY_POINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 lat_deg=lat, lon_deg=lon, alt_m=alt, mission_type=RALLY))
    return Plan(items, fence, rally)


def format_plan_json(plan: Plan) -> str:
    hlat, hlon, halt = plan.home or (0.0, 0.0, 0.0)
    items = []
    for it in plan.mission[1:]:
        p = [it.param1, it.param2, it.param3, it.param4, it.lat_deg, it.lon_deg, it.alt_m]
        items.append({"type": "SimpleItem", "autoContinue": it.autocontinue, "command": it.command,
                      "doJumpId": it.seq, "frame": it.frame,
                      "params": [None if math.isnan(v) else v for v in p]})
    polygons, circles, cur = [], [], []
    for it in plan.fence:
        if it.command in (C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            circles.append({"circle": {"center": [it.lat_deg, it.lon_deg], "radius": it.param1},
                            "inclusion": it.command == C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, "version": 1})
        elif it.command in (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            cur.append([it.lat_deg, it.lon_deg])
            if len(cur) == int(it.param1):
                polygons.append({"polygon": cur, "version": 1,
                                 "inclusion": it.command == C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION})
                cur = []
    doc = {"fileType": "Plan", "groundStation": "uav-sitl", "version": 1,
           "mission": {"version": 2, "firmwareType": C.MAV_AUTOPILOT_ARDUPILOTMEGA, "vehicleType": C.MAV_TYPE_FIXED_WING,
                       "cruiseSpeed": 18, "hoverSpeed": 0, "plannedHomePosition": [hlat, hlon, halt], "items": items},
           "geoFence": {"version": 2, "polygons": polygons, "circles": circles},
           "rallyPoints": {"version": 2, "points": [[r.lat_deg, r.lon_deg, r.alt_m] for r in plan.rally]}}
    return json.dumps(doc, indent=2) + "\n"
