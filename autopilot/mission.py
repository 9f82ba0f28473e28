"""Mission, fence and rally plans: the item type, its validation, and the store an upload lands in.

Pure core: no I/O, no clocks. SI inside (degrees for latitude/longitude, metres, seconds); the
MAVLink 1e7 integers exist only in the two edge helpers `MissionItem.from_mavlink` and
`MissionItem.to_mission_item_int`.

Validation answers with the MAVLink mission protocol's MAV_MISSION_RESULT codes so the MAVLink
edge can put them straight into MISSION_ACK, plus a reason naming the item seq and field for a
STATUSTEXT or a log.

Conventions:
- ArduPilot's: mission seq 0 is home, a MAV_CMD_NAV_WAYPOINT carrying the home position. It is
  validated like any waypoint and stored like any item; which home the vehicle uses is decided
  elsewhere.
- Frames are stored canonically: the *_INT frames become their plain forms (MAVLink has deprecated
  the *_INT frame values; MISSION_ITEM_INT carries the plain ones).
- A mission item's param1..4 must be numbers, as AP_Mission's sanity check has them: NaN only where
  it gives NaN a meaning ("use the system default": a waypoint's yaw). In fence and rally items a
  field the command leaves empty is not looked at. Infinity is refused everywhere: it never means
  anything in this protocol, and refusing it keeps every stored plan serialisable as strict JSON.
- Location commands take AP_Mission's frames: global (absolute), MAV_FRAME_MISSION (absolute,
  as AP_Mission reads it), relative to home, and above terrain (against the terrain data given
  with --terrain; without any, level ground at home's altitude).
"""
from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, fields
from typing import Callable, Iterable, Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavmath.geodesy import Home, geodetic_to_ned

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
KINDS = (MISSION, FENCE, RALLY)
KIND_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}

# Sane altitude band for any item, metres (Dead Sea shore to well above this aircraft's ceiling).
ALT_MIN_M = -500.0
ALT_MAX_M = 10000.0
# ArduPilot stores DO_JUMP's repeat count as int16.
MAX_JUMP_REPEAT = 32767
# Defaults for PlanStore(max_items=...): what this SITL reserves, not a protocol limit.
DEFAULT_MAX_ITEMS = {MISSION: 700, FENCE: 100, RALLY: 20}
# A fence polygon smaller than this cannot be meant (repeated or collinear vertices).
MIN_POLYGON_AREA_M2 = 1.0

_FRAME_CANONICAL = {
    mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
GLOBAL_FRAMES = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT})
# A mission's location commands, as AP_Mission takes them: MAV_FRAME_MISSION is an absolute altitude,
# the terrain frame a height above the terrain (without terrain data, level ground at home's
# altitude: the height above home).
LOCATION_FRAMES = GLOBAL_FRAMES | {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_MISSION}
RELATIVE_FRAMES = frozenset({mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT})
# Items without a position: MAV_FRAME_MISSION, and the location frames because QGC sends those.
NO_POSITION_FRAMES = LOCATION_FRAMES


def _enum_name(enum: str, value: int) -> str:
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name if entry is not None else f"{enum} {value}"


def command_name(command: int) -> str:
    return _enum_name("MAV_CMD", command)


def mission_type_name(command: int) -> str:
    """AP_Mission's short name of a mission command ("WP", "LoitTurns"), "?" for any other."""
    spec = MISSION_COMMANDS.get(command)
    return spec.name if spec is not None else "?"


def frame_name(frame: int) -> str:
    return _enum_name("MAV_FRAME", frame)


def result_name(result: int) -> str:
    return _enum_name("MAV_MISSION_RESULT", result)


def _real(name: str, value) -> float:
    # bool is an int in Python, but True as a latitude is a bug, not a number.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"MissionItem.{name} must be a real number, got {value!r}")
    return float(value)


def _integer(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"MissionItem.{name} must be an integer, got {value!r}")
    return int(value)


# Commands whose x and y are integers (camera settings), not 1e7 degrees: a float MISSION_ITEM
# carries them as they are (AP_Mission's mavlink_to_mission_cmd), stored as x * 1e-7 "degrees".
_INTEGER_XY = (mavlink.MAV_CMD_DO_DIGICAM_CONTROL, mavlink.MAV_CMD_DO_DIGICAM_CONFIGURE)


@dataclass(frozen=True)
class MissionItem:
    """One item of a mission, fence or rally plan. Constructible with any values of the right
    type (so the edge can answer a bad one with the matching MAV_MISSION_RESULT); whether it makes
    sense is `validate_item`'s question."""

    seq: int
    command: int  # MAV_CMD
    frame: int  # MAV_FRAME, canonical (no *_INT forms)
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0  # param5 / x
    lon_deg: float = 0.0  # param6 / y
    alt_m: float = 0.0  # param7 / z, in the item's frame (AMSL or above home)
    autocontinue: bool = True
    mission_type: int = MISSION  # MAV_MISSION_TYPE

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("seq", "command", "frame", "mission_type"):
                v = _integer(f.name, v)
            elif f.name == "autocontinue":
                if not isinstance(v, (bool, numbers.Integral)):
                    raise TypeError(f"MissionItem.autocontinue must be a bool, got {v!r}")
                v = bool(v)
            else:
                v = _real(f.name, v)
            object.__setattr__(self, f.name, v)
        object.__setattr__(self, "frame", _FRAME_CANONICAL.get(self.frame, self.frame))

    def param(self, i: int) -> float:
        """MAVLink's param1..param7 numbering (5 = x/lat, 6 = y/lon, 7 = z/alt)."""
        return (self.param1, self.param2, self.param3, self.param4,
                self.lat_deg, self.lon_deg, self.alt_m)[i - 1]

    def position_ned(self, home: Home, terrain_rise: float = 0.0) -> tuple[float, float, float]:
        """This item's position in home's local NED frame (its altitude is read in its frame;
        `terrain_rise` as in height_above)."""
        if self.frame not in LOCATION_FRAMES:
            raise ValueError(f"seq {self.seq}: frame {frame_name(self.frame)} carries no global position")
        return geodetic_to_ned(home, self.lat_deg, self.lon_deg,
                               home.alt_m + self.height_above(home, terrain_rise))

    @property
    def placed(self) -> bool:
        """Whether it has a position: AP_Mission reads latitude and longitude 0 as "here"."""
        return bool(self.lat_deg or self.lon_deg)

    def height_above(self, home: Home, terrain_rise: float = 0.0) -> float:
        """This item's altitude above home (m), read in its frame: relative to home, or above the
        terrain, else AMSL (MAV_FRAME_GLOBAL, and MAV_FRAME_MISSION, which AP_Mission takes as
        absolute). `terrain_rise`: how far the terrain under the item is above the terrain at home
        (Location::get_alt_cm's terrain conversion); 0 without terrain data, level ground."""
        if self.frame == mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT:
            return self.alt_m + terrain_rise
        return self.alt_m if self.frame in RELATIVE_FRAMES else self.alt_m - home.alt_m

    # --- the MAVLink edge ------------------------------------------------------------------

    @classmethod
    def from_mavlink(cls, msg) -> "MissionItem":
        """From a pymavlink MISSION_ITEM_INT (x, y in 1e7 degrees) or MISSION_ITEM (float degrees).
        The `current` field is not part of a stored item and is ignored."""
        kind = msg.get_type()
        if kind == "MISSION_ITEM_INT":
            lat, lon = msg.x / 1e7, msg.y / 1e7
        elif kind == "MISSION_ITEM" and msg.command in _INTEGER_XY:
            lat, lon = msg.x / 1e7, msg.y / 1e7  # (AP_Mission keeps the camera commands' integers)
        elif kind == "MISSION_ITEM":
            lat, lon = float(msg.x), float(msg.y)
        else:
            raise TypeError(f"expected MISSION_ITEM_INT or MISSION_ITEM, got {kind}")
        return cls(
            seq=msg.seq, command=msg.command, frame=msg.frame,
            param1=msg.param1, param2=msg.param2, param3=msg.param3, param4=msg.param4,
            lat_deg=lat, lon_deg=lon, alt_m=float(msg.z), autocontinue=bool(msg.autocontinue),
            # MAVLink 1 messages have no mission_type; its default is the mission.
            mission_type=getattr(msg, "mission_type", MISSION),
        )

    def to_mission_item_int(self, target_system: int, target_component: int, mav, current: bool = False):
        """The pymavlink MISSION_ITEM_INT for this item (`mav` is a pymavlink MAVLink object)."""
        x = self._e7("lat_deg", self.lat_deg)
        y = self._e7("lon_deg", self.lon_deg)
        return mav.mission_item_int_encode(
            target_system, target_component, self.seq, self.frame, self.command, int(current),
            int(self.autocontinue), self.param1, self.param2, self.param3, self.param4,
            x, y, self.alt_m, self.mission_type)

    def to_mission_item(self, target_system: int, target_component: int, mav):
        """The deprecated float MISSION_ITEM, converted from the MISSION_ITEM_INT as AP_Mission
        converts it (x, y times 1e-7, except the camera commands, which keep their integers)."""
        x, y = self._e7("lat_deg", self.lat_deg), self._e7("lon_deg", self.lon_deg)
        if self.command not in _INTEGER_XY:
            x, y = x * 1e-7, y * 1e-7
        return mav.mission_item_encode(
            target_system, target_component, self.seq, self.frame, self.command, 0,
            int(self.autocontinue), self.param1, self.param2, self.param3, self.param4,
            x, y, self.alt_m, self.mission_type)

    def _e7(self, name: str, value: float) -> int:
        if not math.isfinite(value):
            if _position_use(self)[0]:
                raise ValueError(f"seq {self.seq}: {name} {value!r} cannot be sent as a 1e7 integer")
            return 0  # an unused x/y: MAVLink's integer placeholder
        v = round(value * 1e7)
        if not -2**31 <= v < 2**31:
            raise ValueError(f"seq {self.seq}: {name} {value!r} deg does not fit MISSION_ITEM_INT")
        return v


@dataclass(frozen=True)
class Problem:
    """Why a plan is refused: the item seq (None for the plan as a whole), the MAV_MISSION_RESULT
    for MISSION_ACK, and a reason that names the seq and the field."""

    seq: int | None
    result: int
    reason: str

    def __str__(self) -> str:
        return f"{result_name(self.result)}: {self.reason}"


# --- what each command means -------------------------------------------------------------

FLOAT32_MAX = 3.4028234663852886e38
Rule = Callable[[float], "str | None"]  # None when the value is acceptable, else what it must be


def _any(v: float) -> str | None:
    return None


def _ge(lo: float) -> Rule:
    return lambda v: None if v >= lo else f"must be >= {lo:g}"


def _gt(lo: float) -> Rule:
    return lambda v: None if v > lo else f"must be > {lo:g}"


def _between(lo: float, hi: float) -> Rule:
    return lambda v: None if lo <= v <= hi else f"must be in [{lo:g}, {hi:g}]"


def _one_of(*values: float) -> Rule:
    return lambda v: None if v in values else "must be one of " + ", ".join(f"{x:g}" for x in values)


def _int_between(lo: int, hi: int) -> Rule:
    return lambda v: None if v == int(v) and lo <= v <= hi else f"must be an integer in [{lo}, {hi}]"


def _vertex_count(v: float) -> str | None:
    return None if v == int(v) and v >= 3 else "must be an integer >= 3"


def _group(v: float) -> str | None:
    return None if v == int(v) and 0 <= v <= 255 else "must be an integer in [0, 255]"


@dataclass(frozen=True)
class _P:
    label: str
    rule: Rule = _any
    nan_ok: bool = False  # AP_Mission allows NaN here (MAVLink's "use the default")


# Position use: "required" (global frame; lat/lon/alt defined), "latlon" (global frame; alt is
# reserved), "optional" (global frame: checked like required; MAV_FRAME_MISSION: none), "none".
@dataclass(frozen=True)
class _Cmd:
    position: str
    params: Mapping[int, _P]
    name: str = "?"  # AP_Mission's short type name, as "Mission: 3 WP" says it


_RADIUS = _P("loiter radius m (sign = direction, 0 = default)")
_YAW = _P("yaw deg", nan_ok=True)
_XTRACK = _P("exit xtrack")


def _cmd(position: str, name: str, **params: _P) -> _Cmd:
    """A command row: its position use, AP_Mission's name, and params as p1=..., p2=... ."""
    return _Cmd(position, {int(k[1:]): v for k, v in params.items()}, name)


def _labels(position: str, name: str, *labels: str) -> _Cmd:
    """A command whose parameters AP_Mission stores without judging them (only NaN and infinity
    are refused): each documented by its label."""
    return _Cmd(position, {i: _P(label) for i, label in enumerate(labels, start=1) if label}, name)


C = mavlink
# Every command ArduPlane takes into a mission (AP_Mission::mavlink_int_to_mission_cmd), with
# AP_Mission's name for it. Where the value rules go beyond ArduPilot's (which refuses only NaN and
# infinity) they refuse what cannot mean anything, and say so. Which of them this vehicle flies, and
# how it passes over the others, is the navigator's (autopilot/navigator.py).
MISSION_COMMANDS: dict[int, _Cmd] = {
    # --- navigation (those with a location are "required") ---
    C.MAV_CMD_NAV_WAYPOINT: _cmd("required", "WP", p1=_P("hold time s", _ge(0)),
                                 p2=_P("acceptance radius m", _ge(0)), p3=_P("pass radius m"), p4=_YAW),
    C.MAV_CMD_NAV_TAKEOFF: _cmd("required", "Takeoff", p1=_P("minimum pitch deg", _between(-90, 90)), p4=_YAW),
    C.MAV_CMD_NAV_LOITER_UNLIM: _cmd("required", "LoitUnlim", p3=_RADIUS, p4=_YAW),
    C.MAV_CMD_NAV_LOITER_TURNS: _cmd("required", "LoitTurns", p1=_P("turns", _gt(0)), p3=_RADIUS, p4=_XTRACK),
    C.MAV_CMD_NAV_LOITER_TIME: _cmd("required", "LoitTime", p1=_P("loiter time s", _ge(0)), p3=_RADIUS,
                                    p4=_XTRACK),
    # LOITER_TO_ALT is the odd one: its radius is param2, and param1 is "heading required".
    C.MAV_CMD_NAV_LOITER_TO_ALT: _cmd("required", "LoitAltitude", p1=_P("heading required", _one_of(0, 1)),
                                      p2=_RADIUS, p4=_XTRACK),
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH: _cmd("none", "RTL"),
    C.MAV_CMD_NAV_LAND: _cmd("required", "Land", p1=_P("abort altitude m", _ge(0)),
                             p2=_P("precision land mode", _one_of(0, 1, 2)), p4=_YAW),
    C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT: _labels("required", "ContinueAndChangeAlt",
                                                   "0 either way, 1 climb, 2 descend"),
    C.MAV_CMD_NAV_ALTITUDE_WAIT: _labels("none", "AltitudeWait", "altitude m AMSL", "descent rate m/s",
                                         "servo wiggle time s"),
    C.MAV_CMD_NAV_GUIDED_ENABLE: _labels("optional", "GuidedEnable", "enable"),
    C.MAV_CMD_NAV_DELAY: _labels("none", "Delay", "delay s (-1: until the time in p2..p4)", "hour UTC",
                                 "minute UTC", "second UTC"),
    C.MAV_CMD_NAV_VTOL_TAKEOFF: _cmd("required", "VTOLTakeoff", p4=_YAW),
    C.MAV_CMD_NAV_VTOL_LAND: _cmd("required", "VTOLLand", p1=_P("options"), p3=_P("approach altitude m", nan_ok=True),
                                  p4=_YAW),
    C.MAV_CMD_NAV_PAYLOAD_PLACE: _labels("required", "PayloadPlace", "maximum descent m"),
    C.MAV_CMD_NAV_SET_YAW_SPEED: _labels("none", "SetYawSpd", "yaw deg", "speed m/s", "relative"),
    C.MAV_CMD_NAV_ATTITUDE_TIME: _labels("none", "NavAttitudeTime", "time s", "roll deg", "pitch deg", "yaw deg"),
    # --- conditions ---
    C.MAV_CMD_CONDITION_DELAY: _cmd("none", "CondDelay", p1=_P("delay s", _ge(0))),
    C.MAV_CMD_CONDITION_DISTANCE: _cmd("none", "CondDist", p1=_P("distance m", _ge(0))),
    C.MAV_CMD_CONDITION_YAW: _labels("none", "CondYaw", "angle deg", "rate deg/s", "direction", "relative"),
    # --- DO commands ---
    C.MAV_CMD_DO_JUMP: _cmd("none", "Jump", p1=_P("target seq", _int_between(0, 2**31 - 1)),
                            p2=_P("repeat count (-1 = forever)", _int_between(-1, MAX_JUMP_REPEAT))),
    C.MAV_CMD_JUMP_TAG: _cmd("none", "Tag", p1=_P("tag", _int_between(0, 65535))),
    C.MAV_CMD_DO_JUMP_TAG: _cmd("none", "JumpToTag", p1=_P("tag", _int_between(0, 65535)),
                                p2=_P("repeat count (-1 = forever)", _int_between(-1, MAX_JUMP_REPEAT))),
    # ArduPlane takes any DO_CHANGE_SPEED at upload; what it then ignores is the vehicle's rule.
    C.MAV_CMD_DO_CHANGE_SPEED: _labels("none", "ChangeSpeed", "speed type (0 airspeed, 1 groundspeed)",
                                       "speed m/s (-2: cruise)", "throttle %"),
    # Position use depends on param1 (1 = use the current location): see _position_use.
    C.MAV_CMD_DO_SET_HOME: _cmd("required", "SetHome", p1=_P("use current location", _one_of(0, 1))),
    C.MAV_CMD_DO_LAND_START: _cmd("optional", "LandStart"),
    C.MAV_CMD_DO_GO_AROUND: _labels("optional", "Go Around", "altitude m"),
    C.MAV_CMD_DO_SET_RELAY: _labels("none", "SetRelay", "relay", "state"),
    C.MAV_CMD_DO_REPEAT_RELAY: _labels("none", "RepeatRelay", "relay", "count", "period s"),
    C.MAV_CMD_DO_SET_SERVO: _labels("none", "SetServo", "channel", "PWM us"),
    C.MAV_CMD_DO_REPEAT_SERVO: _labels("none", "RepeatServo", "channel", "PWM us", "count", "period s"),
    C.MAV_CMD_DO_SET_REVERSE: _labels("none", "SetReverse", "reverse"),
    C.MAV_CMD_DO_SET_ROI: _labels("optional", "SetROI", "ROI mode", "waypoint", "ROI index"),
    C.MAV_CMD_DO_SET_ROI_LOCATION: _labels("optional", "SetROILocation", "gimbal"),
    C.MAV_CMD_DO_SET_ROI_NONE: _labels("none", "SetROINone", "gimbal"),
    # DIGICAM's x and y are camera settings, not a position (AP_Mission passes them through).
    C.MAV_CMD_DO_DIGICAM_CONFIGURE: _labels("none", "DigiCamCfg", "mode", "shutter", "aperture", "ISO"),
    C.MAV_CMD_DO_DIGICAM_CONTROL: _labels("none", "DigiCamCtrl", "session", "zoom", "zoom step", "focus lock"),
    C.MAV_CMD_DO_MOUNT_CONTROL: _labels("none", "MountControl", "pitch deg", "roll deg", "yaw deg"),
    C.MAV_CMD_DO_SET_CAM_TRIGG_DIST: _labels("none", "SetCamTrigDst", "distance m", "", "trigger once"),
    C.MAV_CMD_DO_FENCE_ENABLE: _labels("none", "FenceEnable", "0 disable, 1 enable, 2 disable the floor"),
    C.MAV_CMD_DO_PARACHUTE: _labels("none", "Parachute", "action"),
    C.MAV_CMD_DO_INVERTED_FLIGHT: _labels("none", "InvertedFlight", "inverted"),
    C.MAV_CMD_DO_GRIPPER: _labels("none", "Gripper", "gripper", "action"),
    C.MAV_CMD_DO_AUTOTUNE_ENABLE: _labels("none", "AutoTuneEnable", "enable"),
    C.MAV_CMD_DO_SET_RESUME_REPEAT_DIST: _labels("none", "SetRepeatDist", "distance m"),
    C.MAV_CMD_DO_SPRAYER: _labels("none", "Sprayer", "enable"),
    C.MAV_CMD_DO_SEND_SCRIPT_MESSAGE: _labels("none", "Scripting", "id", "p1", "p2", "p3"),
    C.MAV_CMD_DO_AUX_FUNCTION: _labels("none", "AuxFunction", "function", "switch position"),
    C.MAV_CMD_DO_GUIDED_LIMITS: _labels("none", "GuidedLimits", "time s", "minimum altitude m",
                                        "maximum altitude m", "horizontal limit m"),
    C.MAV_CMD_DO_ENGINE_CONTROL: _labels("none", "EngineControl", "start", "cold start", "height delay m"),
    C.MAV_CMD_DO_VTOL_TRANSITION: _labels("none", "VTOLTransition", "state"),
    C.MAV_CMD_DO_PAUSE_CONTINUE: _labels("none", "PauseContinue", "continue"),
    C.MAV_CMD_DO_WINCH: _labels("none", "Winch", "winch", "action", "length m", "rate m/s"),
    C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: _labels("none", "GimbalPitchYaw", "pitch deg", "yaw deg",
                                                  "pitch rate deg/s", "yaw rate deg/s"),
    # The camera items QGroundControl's surveys carry, as AP_Mission's camera commands take them.
    C.MAV_CMD_IMAGE_START_CAPTURE: _labels("none", "ImageStartCapture", "camera", "interval s", "images",
                                           "sequence number"),
    C.MAV_CMD_IMAGE_STOP_CAPTURE: _labels("none", "ImageStopCapture", "camera"),
    C.MAV_CMD_VIDEO_START_CAPTURE: _labels("none", "VideoStartCapture", "stream"),
    C.MAV_CMD_VIDEO_STOP_CAPTURE: _labels("none", "VideoStopCapture", "stream"),
    C.MAV_CMD_SET_CAMERA_ZOOM: _labels("none", "SetCameraZoom", "zoom type", "zoom value"),
    C.MAV_CMD_SET_CAMERA_FOCUS: _labels("none", "SetCameraFocus", "focus type", "focus value"),
}

# What ArduPlane refuses although other ArduPilot vehicles take it, with its reason.
REFUSED_COMMANDS = {
    C.MAV_CMD_NAV_SPLINE_WAYPOINT: "ArduPlane does not fly spline waypoints",
    C.MAV_CMD_NAV_SCRIPT_TIME: "this vehicle runs no scripts (a build without scripting refuses it)",
}

POLYGON_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                              mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION})
CIRCLE_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                             mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION})
INCLUSION_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION})

_GROUP = _P("inclusion group", _group)
_VERTICES = _P("vertex count", _vertex_count)
FENCE_COMMANDS: dict[int, _Cmd] = {
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: _Cmd("latlon", {1: _VERTICES, 2: _GROUP}),
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: _Cmd("latlon", {1: _VERTICES}),
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: _Cmd("latlon", {1: _P("radius m", _gt(0)), 2: _GROUP}),
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: _Cmd("latlon", {1: _P("radius m", _gt(0))}),
    mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT: _Cmd("required", {}),
}

RALLY_COMMANDS: dict[int, _Cmd] = {mavlink.MAV_CMD_NAV_RALLY_POINT: _Cmd("required", {})}

_COMMANDS = {MISSION: MISSION_COMMANDS, FENCE: FENCE_COMMANDS, RALLY: RALLY_COMMANDS}
# The items the navigator flies, each as a task; it executes the others as it meets them.
NAV_COMMANDS = frozenset(c for c in MISSION_COMMANDS if command_name(c).startswith("MAV_CMD_NAV_"))

_PARAM_RESULT = {
    1: mavlink.MAV_MISSION_INVALID_PARAM1, 2: mavlink.MAV_MISSION_INVALID_PARAM2,
    3: mavlink.MAV_MISSION_INVALID_PARAM3, 4: mavlink.MAV_MISSION_INVALID_PARAM4,
    5: mavlink.MAV_MISSION_INVALID_PARAM5_X, 6: mavlink.MAV_MISSION_INVALID_PARAM6_Y,
    7: mavlink.MAV_MISSION_INVALID_PARAM7,
}
_POSITION_LABEL = {5: "x (latitude deg)", 6: "y (longitude deg)", 7: "z (altitude m)"}


def _position_use(item: MissionItem) -> tuple[bool, bool, frozenset[int]]:
    """(uses lat/lon, uses alt, accepted frames) for a supported command."""
    spec = _COMMANDS.get(item.mission_type, {}).get(item.command)
    position = spec.position if spec is not None else "none"
    if item.command == mavlink.MAV_CMD_DO_SET_HOME and item.param1 == 1:
        position = "none"
    if position == "required":
        return True, True, (LOCATION_FRAMES if item.mission_type == MISSION else GLOBAL_FRAMES)
    if position == "latlon":
        return True, False, GLOBAL_FRAMES
    if position == "optional":
        used = item.frame in GLOBAL_FRAMES
        return used, used, NO_POSITION_FRAMES
    return False, False, NO_POSITION_FRAMES


def _nan_allowed(p: _P | None, kind: int) -> bool:
    """A mission item may carry NaN in param1..4 only where AP_Mission gives NaN a meaning (the
    default yaw); fence and rally items, where the field is the command's (MAVLink's rule)."""
    if kind == MISSION:
        return p is not None and p.nan_ok
    return p is None or p.nan_ok


def validate_item(item: MissionItem, kind: int) -> tuple[int, str] | None:
    """The first thing wrong with `item` as part of a plan of `kind` (a MAV_MISSION_TYPE), as
    (MAV_MISSION_RESULT, reason), or None. Checks needing the whole plan are validate_plan's."""
    where = f"seq {item.seq}"
    if kind not in _COMMANDS:
        return (mavlink.MAV_MISSION_UNSUPPORTED,
                f"{where}: mission type {kind} is not a plan this autopilot stores")
    if item.mission_type != kind:
        return (mavlink.MAV_MISSION_ERROR,
                f"{where}: mission_type {item.mission_type} in a {KIND_NAMES[kind]} plan "
                f"(mission_type {kind})")
    spec = _COMMANDS[kind].get(item.command)
    cmd = command_name(item.command)
    if spec is None:
        why = REFUSED_COMMANDS.get(item.command) if kind == MISSION else None
        return (mavlink.MAV_MISSION_UNSUPPORTED,
                f"{where}: command {cmd} is not supported in a {KIND_NAMES[kind]} plan" + (f": {why}" if why else ""))
    where = f"{where} {cmd}"
    if kind == MISSION and item.seq == 0 and item.command != mavlink.MAV_CMD_NAV_WAYPOINT:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"{where}: seq 0 is home and must be a MAV_CMD_NAV_WAYPOINT"
    uses_latlon, uses_alt, frames = _position_use(item)
    if item.frame not in frames:
        return (mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
                f"{where}: frame {frame_name(item.frame)} not supported (use "
                + " or ".join(sorted(frame_name(f) for f in frames)) + ")")

    for i in (1, 2, 3, 4):
        v = item.param(i)
        p = spec.params.get(i)
        label = f"param{i}" + (f" ({p.label})" if p else "")
        if math.isinf(v):
            return _PARAM_RESULT[i], f"{where}: {label} is {v}"
        if abs(v) > FLOAT32_MAX:  # could never be sent back: the wire carries float32
            return _PARAM_RESULT[i], f"{where}: {label} is {v:g}, beyond MAVLink's float32 range"
        if math.isnan(v):
            if _nan_allowed(p, kind):
                continue
            return _PARAM_RESULT[i], f"{where}: {label} is NaN"
        if p is None:
            continue
        complaint = p.rule(v)
        if complaint:
            return _PARAM_RESULT[i], f"{where}: {label} is {v:g}, {complaint}"

    if item.command == mavlink.MAV_CMD_DO_JUMP:
        if item.param1 == item.seq:
            return mavlink.MAV_MISSION_INVALID_PARAM1, f"{where}: param1 (target seq) jumps to itself"
        if item.param1 == 0:
            # ArduPilot ignores a jump to 0: it is home, not a mission item.
            return mavlink.MAV_MISSION_INVALID_PARAM1, f"{where}: param1 (target seq) is 0, which is home"

    for i, used, lo, hi in ((5, uses_latlon, -90.0, 90.0), (6, uses_latlon, -180.0, 180.0),
                            (7, uses_alt, ALT_MIN_M, ALT_MAX_M)):
        v = item.param(i)
        label = f"param{i}/{_POSITION_LABEL[i]}"
        if math.isinf(v):
            return _PARAM_RESULT[i], f"{where}: {label} is {v}"
        if abs(v) > FLOAT32_MAX:
            return _PARAM_RESULT[i], f"{where}: {label} is {v:g}, beyond MAVLink's float32 range"
        if used and not lo <= v <= hi:  # also catches NaN
            return _PARAM_RESULT[i], f"{where}: {label} is {v:g}, must be in [{lo:g}, {hi:g}]"
    return None


def validate_plan(items: Iterable[MissionItem], kind: int, max_items: int) -> list[Problem]:
    """Every problem with `items` as a whole plan of `kind`, at most one per seq, in seq order;
    empty when the plan can be stored. Too many items is reported alone (NO_SPACE, seq None): the
    protocol refuses that at MISSION_COUNT, before any item is looked at."""
    items = list(items)
    for it in items:
        if not isinstance(it, MissionItem):
            raise TypeError(f"plan items must be MissionItem, got {type(it).__name__}")
    if kind not in _COMMANDS:
        return [Problem(None, mavlink.MAV_MISSION_UNSUPPORTED,
                        f"mission type {kind} is not a plan this autopilot stores")]
    if len(items) > max_items:
        return [Problem(None, mavlink.MAV_MISSION_NO_SPACE,
                        f"{len(items)} {KIND_NAMES.get(kind, 'plan')} items, room for {max_items}")]
    problems: dict[int, Problem] = {}

    def add(seq: int, result: int, reason: str) -> None:
        problems.setdefault(seq, Problem(seq, result, reason))

    for i, it in enumerate(items):
        if it.seq != i:
            add(i, mavlink.MAV_MISSION_INVALID_SEQUENCE, f"seq {i}: item at position {i} has seq {it.seq}")
            continue
        bad = validate_item(it, kind)
        if bad:
            add(i, *bad)
    if kind == MISSION:
        _check_jumps(items, add)
    elif kind == FENCE:
        _check_fence(items, add, problems)
    return [problems[s] for s in sorted(problems)]


def _check_jumps(items: list[MissionItem], add) -> None:
    for it in items:
        if it.command != mavlink.MAV_CMD_DO_JUMP or not math.isfinite(it.param1):
            continue
        target = it.param1
        where = f"seq {it.seq} {command_name(it.command)}"
        if target == int(target) and not 0 <= target < len(items):
            add(it.seq, mavlink.MAV_MISSION_INVALID_PARAM1,
                f"{where}: param1 (target seq) {target:g} is not in this plan (seq 0..{len(items) - 1})")
        elif (it.param2 == -1 and 0 < target < it.seq
              and not any(o.command in NAV_COMMANDS for o in items[int(target):it.seq])):
            # A forever loop with nothing to fly spins the mission state machine without end.
            add(it.seq, mavlink.MAV_MISSION_INVALID_PARAM1,
                f"{where}: loops forever over seq {target:g}..{it.seq} which contain no NAV command")


def _check_fence(items: list[MissionItem], add, problems: dict) -> None:
    returns = [it.seq for it in items if it.command == mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT]
    for seq in returns[1:]:
        add(seq, mavlink.MAV_MISSION_INVALID,
            f"seq {seq}: a second fence return point (the first is seq {returns[0]})")
    i = 0
    while i < len(items):
        first = items[i]
        if (first.command not in POLYGON_COMMANDS or not math.isfinite(first.param1)
                or _vertex_count(first.param1)):
            i += 1  # not a polygon start, or its count is already reported
            continue
        count = int(first.param1)
        cmd = command_name(first.command)
        j = i + 1
        while j < i + count:
            if j >= len(items) or items[j].command != first.command:
                found = "the plan ends" if j >= len(items) else f"seq {j} is {command_name(items[j].command)}"
                add(i, mavlink.MAV_MISSION_INVALID_PARAM1,
                    f"seq {i} {cmd}: param1 (vertex count) says {count} vertices "
                    f"but only {j - i} follow ({found})")
                break
            o = items[j]
            if o.param1 != first.param1:
                add(j, mavlink.MAV_MISSION_INVALID_PARAM1,
                    f"seq {j} {cmd}: param1 (vertex count) is {o.param1:g}, "
                    f"the polygon starting at seq {i} says {count}")
                break
            if first.command in INCLUSION_COMMANDS and o.param2 != first.param2:
                add(j, mavlink.MAV_MISSION_INVALID_PARAM2,
                    f"seq {j} {cmd}: param2 (inclusion group) is {o.param2:g}, "
                    f"the polygon starting at seq {i} says {first.param2:g}")
                break
            j += 1
        else:
            if not any(s in problems for s in range(i, i + count)):
                reason = _polygon_shape_problem(items[i:i + count])
                if reason:
                    add(i, mavlink.MAV_MISSION_INVALID, f"seq {i}..{i + count - 1} {cmd}: {reason}")
        i = j


def _polygon_shape_problem(vertices: list[MissionItem]) -> str | None:
    """Why these vertices do not make a simple polygon (MAVLink requires one), or None."""
    try:
        origin = Home(vertices[0].lat_deg, vertices[0].lon_deg, 0.0)
    except ValueError:
        return None  # at a pole: no local plane to judge in, the ray casting still works
    pts = [geodetic_to_ned(origin, v.lat_deg, v.lon_deg, 0.0)[:2] for v in vertices]
    seqs = [v.seq for v in vertices]
    n = len(pts)
    for a in range(n):
        for b in range(a + 1, n):
            if b == a + 1 or (a == 0 and b == n - 1):
                continue  # neighbouring edges share a vertex
            if _segments_touch(pts[a], pts[(a + 1) % n], pts[b], pts[(b + 1) % n]):
                return (f"polygon intersects itself: edge seq {seqs[a]}-{seqs[(a + 1) % n]} "
                        f"meets edge seq {seqs[b]}-{seqs[(b + 1) % n]}")
    # After the crossing test: a symmetric bow tie also has zero signed area, and crossing is the
    # clearer diagnosis.
    area2 = sum(pts[k][0] * pts[(k + 1) % n][1] - pts[(k + 1) % n][0] * pts[k][1] for k in range(n))
    if abs(area2) / 2.0 < MIN_POLYGON_AREA_M2:
        return f"polygon has (nearly) zero area ({abs(area2) / 2.0:.3g} m^2)"
    return None


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _segments_touch(p1, p2, p3, p4) -> bool:
    d1, d2 = _cross(p3, p4, p1), _cross(p3, p4, p2)
    d3, d4 = _cross(p1, p2, p3), _cross(p1, p2, p4)
    if ((d1 > 0) != (d2 > 0)) and d1 != 0 and d2 != 0 and ((d3 > 0) != (d4 > 0)) and d3 != 0 and d4 != 0:
        return True

    def on(a, b, p):
        return min(a[0], b[0]) <= p[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= p[1] <= max(a[1], b[1])

    return ((d1 == 0 and on(p3, p4, p1)) or (d2 == 0 and on(p3, p4, p2))
            or (d3 == 0 and on(p1, p2, p3)) or (d4 == 0 and on(p1, p2, p4)))


# --- the store ---------------------------------------------------------------------------

_JSON_FORMAT = "uav-sitl plans"
_JSON_FORMAT_VERSION = 1
_ITEM_FIELDS = tuple(f.name for f in fields(MissionItem))
_INT_FIELDS = ("seq", "command", "frame", "mission_type")


class PlanStore:
    """The three plans (mission, fence, rally), each a tuple of MissionItem, and a version per
    kind for MISSION_CURRENT / MISSION_ACK opaque ids.

    - replace() is all or nothing: a plan with any problem leaves the stored one untouched.
    - version(kind) increases on every accepted write (replace or clear), even one that stores
      equal content: a GCS only compares ids for equality, and an extra bump costs it one
      download, while a missed bump would leave it a stale cache.
    - clear(MISSION) keeps nothing, home included: the home position is the vehicle's state,
      owned elsewhere; the MAVLink edge answers a download of an empty mission with a
      synthesised seq 0 from the current home, as ArduPilot does.
    """

    def __init__(self, max_items: Mapping[int, int] | None = None) -> None:
        caps = dict(DEFAULT_MAX_ITEMS)
        for kind, cap in (max_items or {}).items():
            if kind not in KINDS:
                raise ValueError(f"max_items: unknown mission type {kind!r}")
            if isinstance(cap, bool) or not isinstance(cap, numbers.Integral) or cap < 0:
                raise ValueError(f"max_items[{KIND_NAMES[kind]}] must be an integer >= 0, got {cap!r}")
            caps[kind] = int(cap)
        self._max = caps
        self._plans: dict[int, tuple[MissionItem, ...]] = {k: () for k in KINDS}
        self._versions: dict[int, int] = {k: 0 for k in KINDS}

    @staticmethod
    def _kind(kind: int) -> int:
        if kind not in KINDS:
            raise ValueError(f"unknown mission type {kind!r} (expected one of {sorted(KIND_NAMES)})")
        return kind

    def max_items(self, kind: int) -> int:
        return self._max[self._kind(kind)]

    def get(self, kind: int) -> tuple[MissionItem, ...]:
        return self._plans[self._kind(kind)]

    def version(self, kind: int) -> int:
        return self._versions[self._kind(kind)]

    def replace(self, kind: int, items: Iterable[MissionItem]) -> list[Problem]:
        """Store `items` as the plan of `kind` if validate_plan finds no problem; return the problems."""
        items = tuple(items)
        if kind not in KINDS:
            return validate_plan(items, kind, len(items))  # the UNSUPPORTED answer, nothing stored
        problems = validate_plan(items, kind, self._max[kind])
        if not problems:
            self._plans[kind] = items
            self._versions[kind] += 1
        return problems

    def clear(self, kind: int) -> None:
        """Empty one plan, or all three for MAV_MISSION_TYPE_ALL (MISSION_CLEAR_ALL's meaning)."""
        for k in (KINDS if kind == mavlink.MAV_MISSION_TYPE_ALL else (self._kind(kind),)):
            self._plans[k] = ()
            self._versions[k] += 1

    # --- persistence (the file itself is written elsewhere) ---

    def to_json(self) -> str:
        """Strict JSON (NaN stored as null); versions are kept so opaque ids never repeat across
        restarts with different content."""
        def item(it: MissionItem) -> dict:
            d = {}
            for name in _ITEM_FIELDS:
                v = getattr(it, name)
                d[name] = None if isinstance(v, float) and math.isnan(v) else v
            return d

        doc = {
            "format": _JSON_FORMAT,
            "format_version": _JSON_FORMAT_VERSION,
            "plans": {KIND_NAMES[k]: {"version": self._versions[k],
                                      "items": [item(it) for it in self._plans[k]]}
                      for k in KINDS},
        }
        return json.dumps(doc, indent=1, allow_nan=False)

    @classmethod
    def from_json(cls, text: str, source_name: str,
                  max_items: Mapping[int, int] | None = None) -> "PlanStore":
        """The store `to_json` wrote. A corrupt or hand-edited document that does not hold three
        valid plans is refused with ValueError naming `source_name`, where, and what."""
        def fail(msg: str):
            raise ValueError(f"{source_name}: {msg}")

        def no_constants(name: str):
            fail(f"{name} is not JSON (write null for an unset value)")

        def unique(pairs):
            d = {}
            for k, v in pairs:
                if k in d:
                    fail(f"duplicate key {k!r}")
                d[k] = v
            return d

        try:
            doc = json.loads(text, parse_constant=no_constants, object_pairs_hook=unique)
        except json.JSONDecodeError as e:
            fail(f"not valid JSON: {e}")
        if not isinstance(doc, dict) or doc.get("format") != _JSON_FORMAT:
            fail(f"not a plan store document (no \"format\": \"{_JSON_FORMAT}\")")
        if doc.get("format_version") != _JSON_FORMAT_VERSION:
            fail(f"format_version {doc.get('format_version')!r} is not {_JSON_FORMAT_VERSION}")
        plans = doc.get("plans")
        if not isinstance(plans, dict) or set(plans) != set(KIND_NAMES.values()):
            fail(f"\"plans\" must hold exactly {sorted(KIND_NAMES.values())}")

        store = cls(max_items)
        for kind in KINDS:
            name = KIND_NAMES[kind]
            plan = plans[name]
            if not isinstance(plan, dict) or set(plan) != {"version", "items"}:
                fail(f"plans.{name} must hold exactly \"version\" and \"items\"")
            version = plan["version"]
            if isinstance(version, bool) or not isinstance(version, int) or version < 0:
                fail(f"plans.{name}.version must be an integer >= 0, got {version!r}")
            if not isinstance(plan["items"], list):
                fail(f"plans.{name}.items must be a list")
            items = [cls._item_from_json(raw, f"plans.{name}.items[{i}]", fail)
                     for i, raw in enumerate(plan["items"])]
            problems = validate_plan(items, kind, store._max[kind])
            if problems:
                fail(f"{name} plan refused: " + "; ".join(str(p) for p in problems))
            store._plans[kind] = tuple(items)
            store._versions[kind] = version
        return store

    @staticmethod
    def _item_from_json(raw, where: str, fail) -> MissionItem:
        if not isinstance(raw, dict):
            fail(f"{where} must be an object")
        missing = [k for k in _ITEM_FIELDS if k not in raw]
        extra = sorted(set(raw) - set(_ITEM_FIELDS))
        if missing or extra:
            fail(f"{where}: " + ", ".join(
                ([f"missing {missing}"] if missing else []) + ([f"unknown {extra}"] if extra else [])))
        values = {}
        for k in _ITEM_FIELDS:
            v = raw[k]
            if k == "autocontinue":
                ok = isinstance(v, bool)
            elif k in _INT_FIELDS:
                ok = isinstance(v, int) and not isinstance(v, bool)
            else:
                ok = v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))
                v = math.nan if v is None else v
            if not ok:
                fail(f"{where}.{k} has the wrong type: {raw[k]!r}")
            values[k] = v
        return MissionItem(**values)
