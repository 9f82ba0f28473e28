"""Mission files users already have, read the way the tools that wrote them read them, and written
back so that they read again the same.

Read by `parse` (which format is decided by the content, not the file name):

- QGC WPL 110 (`.waypoints`, `.txt`) as ArduPilot, Mission Planner and MAVProxy write it: LF or
  CRLF line ends, columns split by tabs or spaces, `#` comment lines and blank lines skipped. Row 0
  is home whatever command it holds: ArduPilot, pymavlink and QGroundControl take only its
  position. A file whose rows are all fence items, or all rally points, is MAVProxy's `fence save`
  or `rally save`: a fence or rally plan, with no home row.
- QGroundControl JSON: the `.plan` (fileType "Plan", version 1: mission, geoFence, rallyPoints)
  and the older `.mission` (fileType "Mission" or none; version 1 or 2). Items in each form
  QGroundControl loads (7 `params`; 4 `params` and a `coordinate`; `param1`..`param4` and a
  `coordinate`), `null` read as NaN; surveys and corridor scans expanded from the mission items
  QGroundControl stored with them, which are what it uploads; DO_JUMP targets turned from
  doJumpIds into sequence numbers as QGroundControl does.
- MAVProxy's older fence file (`lat lon` a line: the return point, the polygon, its first vertex
  again) and rally file (`RALLY lat lon alt break_alt land_dir flags` a line).

Written by `format_waypoints` (any one plan: mission, fence or rally) and `format_plan_json`.

A file that cannot be read is refused with MissionFileError naming the file, the line or the key,
and what was expected. `parse` does not ask whether the vehicle would accept the plan; `load` does
(autopilot.mission.validate_plan).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterator, NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import (CIRCLE_COMMANDS, DEFAULT_MAX_ITEMS, FENCE, KIND_NAMES, MISSION, POLYGON_COMMANDS,
                               RALLY, MissionItem, command_name, validate_plan)

C = mavlink

Terrain = Callable[[float, float], float]  # (lat deg, lon deg) -> ground altitude AMSL, m


class MissionFileError(ValueError):
    """A file that is not a mission file this reader knows: the message names the file, the line
    or the key, and what was expected."""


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


def load(path: str | Path, require_mission: bool = True) -> Plan:
    """Read, parse and validate as the vehicle would: refused with the first problems named. A file
    with no mission (a fence or rally file, or a WPL header alone) is refused unless
    `require_mission` is False: flying it, or uploading its empty mission over the vehicle's, is
    not what its user means."""
    plan = parse(path)
    if require_mission and not plan.mission:
        held = [f"{len(items)} {name} items" for name, items in (("fence", plan.fence), ("rally", plan.rally)) if items]
        raise MissionFileError(f"{path}: no mission in this file ({', '.join(held) or 'nothing'}): "
                               "expected a mission, home first")
    for name, problems in plan_problems(plan).items():
        if problems:
            raise MissionFileError(f"{path}: {name}: " + "; ".join(str(p) for p in problems[:5]))
    return plan


def parse(path: str | Path, terrain: Terrain | None = None) -> Plan:
    """Read and parse, refusing only what is not a mission file; the plan is not validated.
    `terrain` is for QGroundControl's "calculated above terrain" items (see parse_plan_json)."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as e:
        raise MissionFileError(f"{path}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise MissionFileError(f"{path}: byte {e.start}: not UTF-8 text") from None
    return parse_text(text, str(path), terrain)


def parse_text(text: str, source: str, terrain: Terrain | None = None) -> Plan:
    """Parse the text of a mission, fence or rally file of any format this module reads; `source`
    names it in errors."""
    if text.lstrip().startswith("{"):
        return parse_plan_json(text, source, terrain)
    first = next(_content_lines(text), None)
    if first is None:
        raise MissionFileError(f"{source}: empty file: expected a mission, fence or rally file")
    lineno, line = first
    if line.startswith("QGC WPL"):
        return parse_waypoints(text, source)
    if line.split()[0].upper() == "RALLY":
        return parse_mavproxy_rally(text, source)
    if _is_point_line(line):
        return parse_mavproxy_fence(text, source)
    raise MissionFileError(
        f"{source}: line {lineno}: expected 'QGC WPL 110', a QGroundControl .plan or .mission (JSON), a MAVProxy "
        f"fence file ('lat lon' lines) or rally file ('RALLY lat lon alt ...' lines); got {line[:60]!r}")


def plan_problems(plan: Plan) -> dict:
    """validate_plan's problems for each of the three plans, by name, with the vehicle's room."""
    return {name: validate_plan(items, kind, DEFAULT_MAX_ITEMS[kind]) for kind, items, name in (
        (MISSION, plan.mission, "mission"), (FENCE, plan.fence, "fence"), (RALLY, plan.rally, "rally"))}


# --- text lines ----------------------------------------------------------------------------------

def _lines(text: str) -> list[str]:
    """The lines of a file, whatever its line ends: LF, CRLF (Windows tools) or a lone CR."""
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _content_lines(text: str, skip_first: bool = False) -> Iterator[tuple[int, str]]:
    """(line number, stripped text) of each line that is neither blank nor a `#` comment."""
    for lineno, line in enumerate(_lines(text), start=1):
        stripped = line.strip()
        if (skip_first and lineno == 1) or not stripped or stripped.startswith("#"):
            continue
        yield lineno, stripped


def _is_point_line(line: str) -> bool:
    cols = line.split()
    return len(cols) == 2 and all(_is_float(c) for c in cols)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _column_number(text: str, source: str, lineno: int, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise MissionFileError(f"{source}: line {lineno}: {what}: expected a number, got {text!r}") from None


def _column_integer(text: str, source: str, lineno: int, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise MissionFileError(f"{source}: line {lineno}: {what}: expected an integer, got {text!r}") from None


# --- QGC WPL 110 ---------------------------------------------------------------------------------

WPL_HEADER = "QGC WPL 110"
_WPL_COLUMNS = ("seq", "current", "frame", "command", "param1", "param2", "param3", "param4",
                "latitude", "longitude", "altitude", "autocontinue")
_WPL_INTEGER_COLUMNS = frozenset({0, 1, 2, 3, 11})
_FENCE_COMMAND_IDS = POLYGON_COMMANDS | CIRCLE_COMMANDS | {C.MAV_CMD_NAV_FENCE_RETURN_POINT}


class _WplRow(NamedTuple):
    lineno: int
    seq: int
    frame: int
    command: int
    params: tuple[float, ...]  # param1..param7 (7 = altitude)
    autocontinue: bool

    def item(self, kind: int) -> MissionItem:
        return MissionItem(self.seq, self.command, self.frame, *self.params, autocontinue=self.autocontinue,
                           mission_type=kind)

    def as_home(self) -> MissionItem:
        # Row 0 is home whatever it holds (Mission Planner writes it with command 0 at times):
        # ArduPilot and QGroundControl keep its position only.
        return MissionItem(0, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL, lat_deg=self.params[4],
                           lon_deg=self.params[5], alt_m=self.params[6])


def parse_waypoints(text: str, source: str) -> Plan:
    """A QGC WPL 110 file: a mission (row 0 home), or MAVProxy's fence or rally save."""
    _check_wpl_header(_lines(text)[0], source)
    rows = [_wpl_row(line, lineno, source) for lineno, line in _content_lines(text, skip_first=True)]
    # Numbered by their order in the file, whatever their first column says, as MAVProxy's loader
    # (mavwp, which ArduPilot's autotest uses) and QGroundControl renumber them.
    rows = [row._replace(seq=k) for k, row in enumerate(rows)]
    kind = _wpl_plan_kind(rows, source)
    if kind == FENCE:
        return Plan(fence=[row.item(FENCE) for row in rows])
    if kind == RALLY:
        return Plan(rally=[row.item(RALLY) for row in rows])
    if not rows:
        return Plan()  # the header alone: an empty mission (ArduPilot's tests clear with one)
    return Plan(mission=[rows[0].as_home()] + [row.item(MISSION) for row in rows[1:]])


def _check_wpl_header(line: str, source: str) -> None:
    if line.split() == WPL_HEADER.split():
        return
    if line.strip().startswith("QGC WPL"):
        raise MissionFileError(f"{source}: line 1: {line.strip()!r}: only {WPL_HEADER!r} is read "
                               "(version 110, whose row 0 is home)")
    raise MissionFileError(f"{source}: line 1: expected {WPL_HEADER!r} as the first line, "
                           f"got {line.strip()[:60]!r}")


def _wpl_row(line: str, lineno: int, source: str) -> _WplRow:
    cols = line.split()  # tabs (what everyone writes) or spaces (hand edits), as pymavlink reads it
    if len(cols) != len(_WPL_COLUMNS):
        raise MissionFileError(f"{source}: line {lineno}: expected {len(_WPL_COLUMNS)} columns "
                               f"({' '.join(_WPL_COLUMNS)}), found {len(cols)}")
    values = [(_column_integer if k in _WPL_INTEGER_COLUMNS else _column_number)(
        text, source, lineno, f"column {k + 1} ({_WPL_COLUMNS[k]})") for k, text in enumerate(cols)]
    seq, _current, frame, command = values[:4]
    return _WplRow(lineno, seq, frame, command, tuple(values[4:11]), bool(values[11]))


def _command_kind(command: int) -> int:
    if command in _FENCE_COMMAND_IDS:
        return FENCE
    return RALLY if command == C.MAV_CMD_NAV_RALLY_POINT else MISSION


def _wpl_plan_kind(rows: list[_WplRow], source: str) -> int:
    """MISSION, unless the first row is a fence item or a rally point: then every row must be one
    (MAVProxy saves fences and rally points this way, from seq 0, with no home row)."""
    kind = _command_kind(rows[0].command) if rows else MISSION
    if kind == MISSION:
        return MISSION
    name = KIND_NAMES[kind]
    for row in rows[1:]:
        if _command_kind(row.command) != kind:
            raise MissionFileError(
                f"{source}: line {row.lineno}: command {command_name(row.command)}: expected a {name} item "
                f"(row 0 is one, so this is a {name} file, which holds {name} items only)")
    return kind


def format_waypoints(items: list[MissionItem]) -> str:
    """QGC WPL 110 of one plan: a mission (its seq 0 is home), or a fence or rally plan as MAVProxy
    saves them."""
    out = [WPL_HEADER]
    for it in items:
        vals = [it.seq, 1 if it.seq == 0 else 0, it.frame, it.command, it.param1, it.param2, it.param3,
                it.param4, it.lat_deg, it.lon_deg, it.alt_m, int(it.autocontinue)]
        out.append("\t".join(_wpl_number(v) if isinstance(v, float) else str(v) for v in vals))
    return "\n".join(out) + "\n"


def _wpl_number(v: float) -> str:
    """8 decimals as Mission Planner writes them, or every digit where 8 would change the value, so
    that the file reads back to the same numbers."""
    fixed = f"{v:.8f}"
    return fixed if float(fixed) == v else repr(v)


# --- MAVProxy's older fence and rally files ------------------------------------------------------

def parse_mavproxy_fence(text: str, source: str) -> Plan:
    """`lat lon` lines (MAVProxy's `fence save` before the mission-item protocol, and ArduPilot's
    test fences): the return point, then the polygon's vertices, then its first vertex again."""
    points = []
    for lineno, line in _content_lines(text):
        cols = line.split()
        if len(cols) != 2:
            raise MissionFileError(f"{source}: line {lineno}: expected 'lat lon', found {len(cols)} fields")
        lat, lon = (_column_number(c, source, lineno, name) for c, name in zip(cols, ("lat", "lon")))
        points.append((lineno, (lat, lon)))
    if len(points) < 5:
        raise MissionFileError(f"{source}: {len(points)} points: expected at least 5 (the return point, "
                               "3 or more vertices, then the first vertex again to close the polygon)")
    (first_line, first_vertex), (last_line, last) = points[1], points[-1]
    if last != first_vertex:
        raise MissionFileError(f"{source}: line {last_line}: {last[0]:g} {last[1]:g}: expected the first vertex "
                               f"{first_vertex[0]:g} {first_vertex[1]:g} (line {first_line}) again, "
                               "closing the polygon")
    (ret_lat, ret_lon) = points[0][1]
    vertices = [p for _, p in points[1:-1]]
    fence = [MissionItem(0, C.MAV_CMD_NAV_FENCE_RETURN_POINT, C.MAV_FRAME_GLOBAL, lat_deg=ret_lat, lon_deg=ret_lon,
                         mission_type=FENCE)]
    fence += _polygon_items(vertices, True, start=1)
    return Plan(fence=fence)


def parse_mavproxy_rally(text: str, source: str) -> Plan:
    """`RALLY lat lon alt break_alt land_dir flags` lines, altitude above home. MAV_CMD_NAV_RALLY_POINT
    has no field for break_alt, land_dir or flags (the older RALLY_POINT message had): they are read,
    so that a malformed one is refused, and dropped, as pymavlink's mission-item loader does."""
    rally = []
    for lineno, line in _content_lines(text):
        cols = line.split()
        if len(cols) != 7 or cols[0].upper() != "RALLY":
            raise MissionFileError(f"{source}: line {lineno}: expected 'RALLY lat lon alt break_alt land_dir flags' "
                                   f"(7 fields), got {line[:60]!r}")
        names = ("lat", "lon", "alt", "break_alt", "land_dir")
        lat, lon, alt, _break, _land = (_column_number(c, source, lineno, f"field {k + 2} ({n})")
                                        for k, (c, n) in enumerate(zip(cols[1:6], names)))
        _column_integer(cols[6], source, lineno, "field 7 (flags)")
        rally.append(MissionItem(len(rally), C.MAV_CMD_NAV_RALLY_POINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 lat_deg=lat, lon_deg=lon, alt_m=alt, mission_type=RALLY))
    return Plan(rally=rally)


def _polygon_items(vertices: list[tuple[float, float]], inclusion: bool, start: int) -> list[MissionItem]:
    cmd = (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if inclusion
           else C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
    return [MissionItem(start + k, cmd, C.MAV_FRAME_GLOBAL, float(len(vertices)), lat_deg=lat, lon_deg=lon,
                        mission_type=FENCE) for k, (lat, lon) in enumerate(vertices)]


# --- QGroundControl JSON: .plan and .mission -----------------------------------------------------

# QGroundControl's AltitudeMode "calculated above terrain": the item flies at an AMSL altitude
# (frame 0) that QGroundControl works out from its terrain data and the "Altitude" above it, and
# puts in param7 only then (a file holds null there until it has).
ALTITUDE_MODE_CALC_ABOVE_TERRAIN = 3
# Complex items QGroundControl saves with their mission items ("TransectStyleComplexItem"/"Items")
# and uploads as saved, by the versions that do; the others it regenerates from their geometry on
# every load.
_EXPANDED_COMPLEX_ITEMS = {"survey": ("survey", (4, 5)), "CorridorScan": ("corridor scan", (1, 2))}
_GENERATED_COMPLEX_ITEMS = {"StructureScan": "a structure scan", "fwLandingPattern": "a fixed-wing landing pattern",
                            "vtolLandingPattern": "a VTOL landing pattern"}


@dataclass(frozen=True)
class _Json:
    """Where in which file: the one place errors are worded."""
    source: str

    def error(self, at: str, what: str) -> MissionFileError:
        return MissionFileError(f"{self.source}: key {at or '(top level)'}: {what}")


def _key(at: str, name: str) -> str:
    return f"{at}.{name}" if at else name


def _field(obj: dict, name: str, at: str, j: _Json, expected: str):
    if name not in obj:
        raise j.error(_key(at, name), f"missing, expected {expected}")
    return obj[name]


def _object(value, at: str, j: _Json) -> dict:
    if not isinstance(value, dict):
        raise j.error(at, f"expected an object, got {_json_type(value)}")
    return value


def _array(value, at: str, j: _Json) -> list:
    if not isinstance(value, list):
        raise j.error(at, f"expected an array, got {_json_type(value)}")
    return value


def _number(value, at: str, j: _Json, null_ok: bool = True) -> float:
    """A JSON number; null is NaN (QGroundControl writes NaN as null) where NaN can mean something."""
    if value is None and null_ok:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise j.error(at, f"expected a number{' or null' if null_ok else ''}, got {_json_type(value)}")
    return float(value)


def _integer(value, at: str, j: _Json) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (
            isinstance(value, float) and not value.is_integer()):
        raise j.error(at, f"expected an integer, got {_json_type(value)}")
    return int(value)


def _string(value, at: str, j: _Json) -> str:
    if not isinstance(value, str):
        raise j.error(at, f"expected a string, got {_json_type(value)}")
    return value


def _boolean(value, at: str, j: _Json) -> bool:
    if not isinstance(value, bool):
        raise j.error(at, f"expected true or false, got {_json_type(value)}")
    return value


def _json_type(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value[:40]!r}"
    return {list: "an array", dict: "an object"}.get(type(value), type(value).__name__)


def _coordinate(value, at: str, j: _Json, altitude: bool) -> tuple[float, ...]:
    """[lat, lon] or [lat, lon, alt], null as NaN (QGroundControl's geo-coordinate arrays)."""
    want = 3 if altitude else 2
    arr = _array(value, at, j)
    if not (len(arr) == want or (not altitude and len(arr) == 3)):
        raise j.error(at, f"expected [lat, lon{', alt' if altitude else ''}], found {len(arr)} values")
    return tuple(_number(v, f"{at}[{k}]", j) for k, v in enumerate(arr))


def parse_plan_json(text: str, source: str, terrain: Terrain | None = None) -> Plan:
    """A QGroundControl .plan, or an older .mission. `terrain(lat, lon)` gives the ground's altitude
    AMSL for "calculated above terrain" items, which QGroundControl works out from its elevation data
    before upload; by default the ground is level with the planned home, as the simulator's is."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise MissionFileError(f"{source}: line {e.lineno}: not valid JSON: {e.msg} (column {e.colno})") from None
    j = _Json(source)
    doc = _object(doc, "", j)
    file_type = doc.get("fileType", "Mission")  # QGroundControl's first .mission files had no fileType
    if file_type == "Plan":
        return _plan_file(doc, j, terrain)
    if file_type == "Mission":
        return Plan(mission=_mission_file(doc, j, terrain))
    raise j.error("fileType", f"{file_type!r}: expected \"Plan\" (a .plan) or \"Mission\" (an older .mission)")


def _plan_file(doc: dict, j: _Json, terrain: Terrain | None) -> Plan:
    version = _field(doc, "version", "", j, "1")
    if version != 1:
        raise j.error("version", f"{version!r}: expected 1 (the only .plan version QGroundControl writes)")
    mission = _object(_field(doc, "mission", "", j, "the mission object"), "mission", j)
    mission_version = _field(mission, "version", "mission", j, "2")
    if mission_version != 2:
        raise j.error("mission.version", f"{mission_version!r}: expected 2 (the mission layout of every .plan)")
    return Plan(mission=_mission_v2(mission, "mission", j, terrain),
                fence=_geofence(doc.get("geoFence"), "geoFence", j),
                rally=_rally_points(doc.get("rallyPoints"), "rallyPoints", j))


def _mission_file(doc: dict, j: _Json, terrain: Terrain | None) -> list[MissionItem]:
    """A .mission: version 2 is a .plan's mission object on its own; version 1 ("1.0") is
    QGroundControl's first JSON mission format."""
    version = _field(doc, "version", "", j, "1 or 2")
    if version == 2:
        return _mission_v2(doc, "", j, terrain)
    if version in (1, "1.0", "1"):
        return _mission_v1(doc, j)
    raise j.error("version", f"{version!r}: expected 2, or 1 (\"1.0\", QGroundControl's first .mission format)")


def _mission_v2(m: dict, at: str, j: _Json, terrain: Terrain | None) -> list[MissionItem]:
    home = _coordinate(_field(m, "plannedHomePosition", at, j, "[lat, lon, alt]"),
                       _key(at, "plannedHomePosition"), j, altitude=True)
    ground = terrain or (lambda _lat, _lon: home[2])
    items_at = _key(at, "items")
    loaded: list[_Loaded] = []
    for k, raw in enumerate(_array(_field(m, "items", at, j, "an array of mission items"), items_at, j)):
        loaded += _visual_item(raw, f"{items_at}[{k}]", j, ground)
    return _resolve_do_jumps(_home_item(home), loaded, j)


def _mission_v1(m: dict, j: _Json) -> list[MissionItem]:
    """QGroundControl's first .mission format: home is a mission item object, items carry their seq
    as "id", so a DO_JUMP's param1 is already a seq; surveys went in "complexItems", with no items."""
    home_item = _object(_field(m, "plannedHomePosition", "", j, "a mission item"), "plannedHomePosition", j)
    home = _coordinate(_field(home_item, "coordinate", "plannedHomePosition", j, "[lat, lon, alt]"),
                       "plannedHomePosition.coordinate", j, altitude=True)
    if _array(m.get("complexItems", []), "complexItems", j):
        raise j.error("complexItems", "surveys in this format store no mission items to upload; expected an "
                                      "empty array (open the file in QGroundControl and save it as a .plan)")
    items = [_home_item(home)]
    for k, raw in enumerate(_array(_field(m, "items", "", j, "an array of mission items"), "items", j)):
        at = f"items[{k}]"
        items.append(_simple_item(_object(raw, at, j), at, j, None, nested=True).item(len(items)))
    return items


def _home_item(home: tuple[float, ...]) -> MissionItem:
    return MissionItem(0, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL, lat_deg=home[0], lon_deg=home[1],
                       alt_m=home[2])


class _Loaded(NamedTuple):
    """One mission item as read, before it has its seq."""
    at: str
    command: int
    frame: int
    params: tuple[float, ...]  # param1..param7
    autocontinue: bool
    jump_id: int | None  # a top-level SimpleItem's doJumpId: what a .plan's DO_JUMP names

    def item(self, seq: int) -> MissionItem:
        return MissionItem(seq, self.command, self.frame, *self.params, autocontinue=self.autocontinue)


def _visual_item(raw, at: str, j: _Json, ground: Terrain) -> list[_Loaded]:
    """A SimpleItem (one mission item) or a ComplexItem (the mission items it expands to)."""
    obj = _object(raw, at, j)
    kind = _string(_field(obj, "type", at, j, '"SimpleItem" or "ComplexItem"'), _key(at, "type"), j)
    if kind in ("SimpleItem", "missionItem"):  # "missionItem": the oldest item form's name
        return [_simple_item(obj, at, j, ground, nested=False)]
    if kind == "ComplexItem":
        return _complex_item(obj, at, j)
    raise j.error(_key(at, "type"), f"{kind!r}: expected \"SimpleItem\" or \"ComplexItem\"")


def _simple_item(obj: dict, at: str, j: _Json, ground: Terrain | None, nested: bool) -> _Loaded:
    """One mission item. A `nested` one (inside a complex item, or in the first .mission format) is
    read as QGroundControl's MissionItem reads it: its params only, no altitude mode, no doJumpId."""
    command = _integer(_field(obj, "command", at, j, "an integer (MAV_CMD)"), _key(at, "command"), j)
    frame = _integer(_field(obj, "frame", at, j, "an integer (MAV_FRAME)"), _key(at, "frame"), j)
    autocontinue = _boolean(obj.get("autoContinue", True), _key(at, "autoContinue"), j)
    params = _item_params(obj, at, j)
    jump_id = None
    if not nested:
        params = _calculated_above_terrain(obj, params, at, j, ground)
        if "doJumpId" in obj:
            jump_id = _integer(obj["doJumpId"], _key(at, "doJumpId"), j)
    return _Loaded(at, command, frame, params, autocontinue, jump_id)


def _item_params(obj: dict, at: str, j: _Json) -> tuple[float, ...]:
    """param1..param7 from any of the three forms QGroundControl loads: "params" [7]; "params" [4]
    and "coordinate" [lat, lon, alt]; "param1".."param4" and "coordinate"."""
    if "params" in obj:
        params = _array(obj["params"], _key(at, "params"), j)
        want = 4 if "coordinate" in obj else 7
        if len(params) != want:
            expected = ("4 numbers beside the 'coordinate'" if want == 4
                        else "7 numbers (or 4 and a 'coordinate' [lat, lon, alt])")
            raise j.error(_key(at, "params"), f"expected {expected}, found {len(params)}")
        first = tuple(_number(v, f"{_key(at, 'params')}[{k}]", j) for k, v in enumerate(params))
    else:
        first = tuple(_number(_field(obj, f"param{i}", at, j, "a number ('params' is absent)"),
                              _key(at, f"param{i}"), j) for i in (1, 2, 3, 4))
    if len(first) == 7:
        return first
    coordinate = _field(obj, "coordinate", at, j, "[lat, lon, alt] beside 4 params")
    return first + _coordinate(coordinate, _key(at, "coordinate"), j, altitude=True)


def _calculated_above_terrain(obj: dict, params: tuple[float, ...], at: str, j: _Json,
                              ground: Terrain) -> tuple[float, ...]:
    """An item QGroundControl flies at "Altitude" above the terrain under it, AMSL (its frame stays
    0): param7 as QGroundControl sets it before upload, the ground's altitude plus "Altitude"."""
    if obj.get("AltitudeMode") != ALTITUDE_MODE_CALC_ABOVE_TERRAIN:
        return params
    height = _number(_field(obj, "Altitude", at, j, "a number (metres above the terrain)"),
                     _key(at, "Altitude"), j, null_ok=False)
    return params[:6] + (ground(params[4], params[5]) + height,)


def _complex_item(obj: dict, at: str, j: _Json) -> list[_Loaded]:
    """A survey or corridor scan: the mission items QGroundControl saved with it, which it uploads
    unchanged as long as the item is not edited."""
    where = _key(at, "complexItemType")
    kind = _string(_field(obj, "complexItemType", at, j, '"survey" or "CorridorScan"'), where, j)
    if kind in _GENERATED_COMPLEX_ITEMS:
        raise j.error(where, f"{kind!r}: {_GENERATED_COMPLEX_ITEMS[kind]} is not stored as mission items "
                             "(QGroundControl regenerates them each time); expected \"survey\" or \"CorridorScan\", "
                             "or simple items")
    if kind not in _EXPANDED_COMPLEX_ITEMS:
        raise j.error(where, f"{kind!r}: expected \"survey\" or \"CorridorScan\"")
    name, versions = _EXPANDED_COMPLEX_ITEMS[kind]
    version = _field(obj, "version", at, j, " or ".join(map(str, versions)))
    transect_at = _key(at, "TransectStyleComplexItem")
    if "TransectStyleComplexItem" not in obj:
        raise j.error(transect_at, f"missing: this {name} (version {version!r}) stores no mission items; expected a "
                                   f"{name} saved by a QGroundControl that stores them (open the file in a current "
                                   "QGroundControl and save it)")
    if version not in versions:
        raise j.error(_key(at, "version"), f"{version!r}: expected {' or '.join(map(str, versions))} "
                                           f"(the {name} versions QGroundControl reads)")
    transect = _object(obj["TransectStyleComplexItem"], transect_at, j)
    items_at = _key(transect_at, "Items")
    raw = _array(_field(transect, "Items", transect_at, j, "the survey's mission items"), items_at, j)
    if not raw:
        raise j.error(items_at, "empty: expected the survey's mission items (QGroundControl would regenerate them)")
    return [_simple_item(_object(it, f"{items_at}[{k}]", j), f"{items_at}[{k}]", j, None, nested=True)
            for k, it in enumerate(raw)]


def _resolve_do_jumps(home: MissionItem, loaded: list[_Loaded], j: _Json) -> list[MissionItem]:
    """Sequence the items after home; a top-level DO_JUMP's param1 names a doJumpId, which becomes the
    seq of the SimpleItem that has it (QGroundControl's _loadJsonMissionFileV2 does the same)."""
    seq_of = {}
    for seq, it in enumerate(loaded, start=1):
        if it.jump_id is not None:
            seq_of.setdefault(it.jump_id, seq)
    items = [home]
    for seq, it in enumerate(loaded, start=1):
        item = it.item(seq)
        if it.command == C.MAV_CMD_DO_JUMP and it.jump_id is not None:
            target = it.params[0]
            if not (math.isfinite(target) and target == int(target) and int(target) in seq_of):
                raise j.error(f"{_key(it.at, 'params')}[0]", f"DO_JUMP to doJumpId {target:g}: expected the "
                                                           "doJumpId of a simple item in this mission")
            item = replace(item, param1=float(seq_of[int(target)]))
        items.append(item)
    return items


def _geofence(value, at: str, j: _Json) -> list[MissionItem]:
    """geoFence version 2: "polygons", "circles" and an optional "breachReturn" [lat, lon, alt];
    version 1 (the first .plan files): one inclusion "polygon" and a "breachReturn" [lat, lon].
    (Today's QGroundControl skips a version 1 fence; the versions that wrote it uploaded it.)"""
    if value is None:
        return []
    gf = _object(value, at, j)
    version = gf.get("version", 1)
    if version == 1:
        fence = _breach_return(gf, at, j, altitude=False)
        points = [_coordinate(p, f"{_key(at, 'polygon')}[{k}]", j, altitude=False)[:2]
                  for k, p in enumerate(_array(gf.get("polygon", []), _key(at, "polygon"), j))]
        if points:
            _check_polygon_size(points, _key(at, "polygon"), j)
            fence += _polygon_items(points, True, start=len(fence))
        return fence
    if version != 2:
        raise j.error(_key(at, "version"), f"{version!r}: expected 2 (or 1)")
    fence = _breach_return(gf, at, j, altitude=True)
    polygons_at, circles_at = _key(at, "polygons"), _key(at, "circles")
    for k, poly in enumerate(_array(_field(gf, "polygons", at, j, "an array of polygons"), polygons_at, j)):
        fence += _fence_polygon(poly, f"{polygons_at}[{k}]", j, start=len(fence))
    for k, circle in enumerate(_array(_field(gf, "circles", at, j, "an array of circles"), circles_at, j)):
        fence.append(_fence_circle(circle, f"{circles_at}[{k}]", j, seq=len(fence)))
    return fence


def _breach_return(gf: dict, at: str, j: _Json, altitude: bool) -> list[MissionItem]:
    if "breachReturn" not in gf:
        return []
    point = _coordinate(gf["breachReturn"], _key(at, "breachReturn"), j, altitude=altitude)
    alt = point[2] if len(point) == 3 else 0.0
    return [MissionItem(0, C.MAV_CMD_NAV_FENCE_RETURN_POINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                        lat_deg=point[0], lon_deg=point[1], alt_m=alt, mission_type=FENCE)]


def _check_polygon_size(points: list, at: str, j: _Json) -> None:
    if len(points) < 3:
        raise j.error(at, f"expected at least 3 [lat, lon] points, found {len(points)}")


def _fence_polygon(value, at: str, j: _Json, start: int) -> list[MissionItem]:
    poly = _object(value, at, j)
    inclusion = _boolean(_field(poly, "inclusion", at, j, "true or false"), _key(at, "inclusion"), j)
    where = _key(at, "polygon")
    points = [_coordinate(p, f"{where}[{k}]", j, altitude=False)[:2]
              for k, p in enumerate(_array(_field(poly, "polygon", at, j, "[[lat, lon], ...]"), where, j))]
    _check_polygon_size(points, where, j)
    return _polygon_items(points, inclusion, start)


def _fence_circle(value, at: str, j: _Json, seq: int) -> MissionItem:
    circ = _object(value, at, j)
    inclusion = _boolean(_field(circ, "inclusion", at, j, "true or false"), _key(at, "inclusion"), j)
    where = _key(at, "circle")
    c = _object(_field(circ, "circle", at, j, "{center: [lat, lon], radius}"), where, j)
    center = _field(c, "center", where, j, "[lat, lon]")
    lat, lon = _coordinate(center, _key(where, "center"), j, altitude=False)[:2]
    radius = _number(_field(c, "radius", where, j, "a number (metres)"), _key(where, "radius"), j, null_ok=False)
    cmd = C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if inclusion else C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    return MissionItem(seq, cmd, C.MAV_FRAME_GLOBAL, radius, lat_deg=lat, lon_deg=lon, mission_type=FENCE)


def _rally_points(value, at: str, j: _Json) -> list[MissionItem]:
    """rallyPoints "points": [lat, lon, alt above home] each (versions 1 and 2 alike)."""
    if value is None:
        return []
    rp = _object(value, at, j)
    version = rp.get("version", 1)
    if version not in (1, 2):
        raise j.error(_key(at, "version"), f"{version!r}: expected 2 (or 1)")
    where = _key(at, "points")
    rally = []
    for k, p in enumerate(_array(rp.get("points", []), where, j)):
        lat, lon, alt = _coordinate(p, f"{where}[{k}]", j, altitude=True)
        rally.append(MissionItem(k, C.MAV_CMD_NAV_RALLY_POINT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 lat_deg=lat, lon_deg=lon, alt_m=alt, mission_type=RALLY))
    return rally


# --- QGroundControl .plan writer -----------------------------------------------------------------

def format_plan_json(plan: Plan) -> str:
    """A QGroundControl .plan (version 1; mission version 2, geoFence and rallyPoints version 2).
    Every mission item is a SimpleItem whose doJumpId is its seq, so DO_JUMP targets read back
    unchanged; NaN is written as null. A fence's inclusion groups (param2) have no place in a .plan."""
    home = list(plan.home or (0.0, 0.0, 0.0))  # a .plan always has one; an empty mission reads back as home alone
    mission = {"version": 2, "firmwareType": C.MAV_AUTOPILOT_ARDUPILOTMEGA, "vehicleType": C.MAV_TYPE_FIXED_WING,
               "cruiseSpeed": 18, "hoverSpeed": 0, "plannedHomePosition": _json_numbers(home),
               "items": [_simple_item_json(it) for it in plan.mission[1:]]}
    rally = {"version": 2, "points": [_json_numbers([r.lat_deg, r.lon_deg, r.alt_m]) for r in plan.rally]}
    doc = {"fileType": "Plan", "groundStation": "uav-sitl", "version": 1, "mission": mission,
           "geoFence": _geofence_json(plan.fence), "rallyPoints": rally}
    return json.dumps(doc, indent=2) + "\n"


def _json_numbers(values: list[float]) -> list[float | None]:
    return [None if math.isnan(v) else v for v in values]


def _simple_item_json(it: MissionItem) -> dict:
    return {"type": "SimpleItem", "autoContinue": it.autocontinue, "command": it.command, "doJumpId": it.seq,
            "frame": it.frame, "params": _json_numbers([it.param(i) for i in range(1, 8)])}


def _geofence_json(fence: list[MissionItem]) -> dict:
    """geoFence version 2: the return point as breachReturn, each run of vertices as a polygon."""
    polygons, circles, vertices = [], [], []
    doc: dict = {"version": 2, "polygons": polygons, "circles": circles}
    for it in fence:
        if it.command == C.MAV_CMD_NAV_FENCE_RETURN_POINT:
            doc["breachReturn"] = _json_numbers([it.lat_deg, it.lon_deg, it.alt_m])
        elif it.command in CIRCLE_COMMANDS:
            circles.append({"circle": {"center": [it.lat_deg, it.lon_deg], "radius": it.param1, "version": 1},
                            "inclusion": it.command == C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, "version": 1})
        elif it.command in POLYGON_COMMANDS:
            vertices.append([it.lat_deg, it.lon_deg])
            if len(vertices) == int(it.param1):
                polygons.append({"polygon": vertices, "version": 1,
                                 "inclusion": it.command == C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION})
                vertices = []
    return doc
