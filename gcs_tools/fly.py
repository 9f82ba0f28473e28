"""`uav-gcs fly FILE`: start the stack (or use --connect), upload, arm, AUTO, follow the flight
from telemetry, and report; `--check EXPECT` compares the report with an expectations file.

The report is computed only from what a ground station receives (MAVLink telemetry), so it means
the same against any autopilot that speaks this protocol.
"""
from __future__ import annotations

import math
import tempfile
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.mission import NAV_COMMANDS
from autopilot.navigator import SKIPPED_NAV, owed_nav
from autopilot.terrain_prefetch import needs_terrain
from autopilot.vehicle import LANDED_TEXT, failsafe_kind
from uavlink.param_types import float32
from uavlink.sim_params import sim_name
from uavmath.geodesy import Home, geodetic_to_ned

from . import legs as legs_mod
from . import missionfile
from .client import Client, ClientError
from harness.takeoff_first import TAKEOFF_LIMIT_S, TAKEOFF_SHORT_M, needs_takeoff_first, takeoff_note
from harness.stack import Stack, free_port, terrain_args

NAV = NAV_COMMANDS
# The NAV items a report counts as waypoints: those the vehicle flies (ArduPlane skips VTOL
# items and the like on a plain plane, and reports nothing reached for them).
FLOWN_NAV = NAV_COMMANDS - SKIPPED_NAV
# How a flight ends well: disarmed after a landing, the mission complete (ArduPlane then flies
# RTL), or the mission's NAV_RETURN_TO_LAUNCH handing over to RTL mode.
GOOD_ENDS = ("disarmed", "mission complete", "mission RTL")


@dataclass
class Report:
    mission: str
    completed: bool = False
    crashed: bool = False
    landed: bool = False
    waypoints_total: int = 0
    waypoints_reached: int = 0
    reached_sequence: list[int] = field(default_factory=list)
    xtrack_rms_m: float = math.nan
    xtrack_max_m: float = math.nan
    # per waypoint leg from the flown track (gcs_tools/legs.py), and the three figures over them
    legs: list[dict] = field(default_factory=list)
    capture_worst_m: float | None = None
    legs_uncaptured: int = 0
    xtrack_mid_rms_m: float | None = None
    overshoot_worst_m: float | None = None
    alt_err_rms_m: float = math.nan
    airspeed_err_rms_mps: float = math.nan
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    battery_used_mAh: float = 0.0
    battery_remaining_pct: float = math.nan
    landed_distance_from_home_m: float | None = None
    end_reason: str = ""
    telemetry_lost_frames: int = 0   # sequence gaps seen on the link (none on a healthy loopback)
    notes: list[str] = field(default_factory=list)  # what `fly` did beyond upload, AUTO and arm
    statustext: list[str] = field(default_factory=list)
    # one per CAMERA_FEEDBACK received: {img_idx, t_s (the vehicle's time_usec, s), lat, lon, alt (m AMSL)}
    geotags: list[dict] = field(default_factory=list)
    geotag_count: int = 0
    # the vehicle's estimate against the simulator's truth (ATTITUDE and GLOBAL_POSITION_INT against
    # SIMSTATE, ArduPilot SITL's, sent with them), armed and off the ground: 0 on AHRS_EKF_TYPE 10;
    # and WIND against the steady wind the flight was given (--wind, or SIM_WIND_SPD/DIR), from
    # WIND_SETTLE_S after the launch (the EKF learns the wind in flight), gusts not taken out
    estimation: dict = field(default_factory=dict)
    # t, n, e, alt above home, the last NAV_CONTROLLER_OUTPUT xtrack_error (None: none yet), the
    # mission item being flown (None: not armed yet, or not known): gcs_tools/legs.py reads them
    track: list[tuple[float, float, float, float, float | None, int | None]] = field(default_factory=list, repr=False)

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("track")
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


def load_expectations(path: str | Path) -> dict:
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{path}: cannot read expectations: {e}") from None
    for key in doc:
        if key not in ("description", "conditions", "params", "sim", "expect"):
            raise ValueError(f"{path}: unknown table or key {key!r} "
                             "(expected description, [conditions], [params], [sim], [expect])")
    for table in ("params", "sim"):
        for name, value in doc.get(table, {}).items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{path}: [{table}] {name} = {value!r} is not a number")
    for key, value in doc.get("expect", {}).items():
        if key not in EXPECT_KEYS:
            raise ValueError(f"{path}: [expect] {key!r} is not an expectation (known: {', '.join(EXPECT_KEYS)})")
        if key in (*_AT_MOST, *_AT_LEAST, CAPTURE_KEY) and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ValueError(f"{path}: [expect] {key} = {value!r} is not a number")
    for key in doc.get("conditions", {}):
        if key not in CONDITION_KEYS:
            raise ValueError(f"{path}: [conditions] {key!r} is not a condition (known: {', '.join(CONDITION_KEYS)})")
    return doc


WIND_SETTLE_S = 30.0   # s after the launch before the wind estimate is judged


def steady_wind_ne(wind, params: dict | None) -> tuple[float, float] | None:
    """The air's steady motion north and east (m/s) a flight was given: SIM_WIND_SPD/DIR when set,
    else --wind's speed and direction (both the direction the wind comes from); None when unknown
    (a vehicle flown elsewhere, --connect)."""
    from sitl.wind import WindModel
    params = params or {}
    if "SIM_WIND_SPD" in params or "SIM_WIND_DIR" in params:
        speed, from_deg = params.get("SIM_WIND_SPD", 0.0), params.get("SIM_WIND_DIR", 180.0)
    elif wind is not None:
        speed, from_deg = wind[0], wind[1]
    else:
        speed, from_deg = 0.0, 0.0
    return WindModel.steady_from(speed, from_deg)[:2]


def fly(path: str | Path, speedup: str = "max", wind=None, seed: int | None = None, connect: str | None = None,
        max_sim_s: float = 1800.0, max_wall_s: float = 900.0, progress=None,
        signing_key: bytes | None = None, params: dict[str, float] | None = None,
        plan: missionfile.Plan | None = None, sysid: int | None = None,
        sim_args: list[str] | None = None) -> Report:
    """Fly the mission file and report. `params` are set on the vehicle first (PARAM_SET, as
    ArduPilot's autotest sets them before a flight); one the vehicle refuses stops the flight.
    `plan`: fly this plan (the file's, moved: a fleet's vehicle) instead of loading `path`.
    `sysid`: the started vehicle's system id (SYSID_THISMAV), or which of several to talk to.
    `sim_args`: more options for the started simulator (a fleet's --clock)."""
    plan = plan if plan is not None else missionfile.load(path)  # refused before anything starts
    extra_sim_args = list(sim_args or [])
    report = Report(mission=str(path))
    report.waypoints_total = len(owed_nav(plan.mission))
    home, note = flight_home(plan)
    lat, lon, alt = home.lat_deg, home.lon_deg, home.alt_m
    if note:
        report.notes.append(note)
        if progress is not None:
            progress(note)
    stack = None
    tmp = None
    if connect is None:
        gcs_port, hil_port = free_port(), free_port()
        sim_args = [f"--home={lat},{lon},{alt}"]  # '=': a negative latitude is not an option
        if wind is not None:
            sim_args += ["--wind=" + ",".join(f"{v:g}" for v in wind)]
        if seed is not None:
            sim_args += ["--seed", str(seed)]
        sim_args += extra_sim_args
        tmp = tempfile.TemporaryDirectory()
        stack = Stack(speedup, [f"udpin:127.0.0.1:{gcs_port}"], sim_args, tmp.name, hil_port=hil_port, quiet=True,
                      sysid=sysid)
        connect = f"udpout:127.0.0.1:{gcs_port}"
    t_wall0 = time.monotonic()
    try:
        # Generous waits: a stack just started on a loaded machine takes seconds to import and bind.
        c = Client(connect, signing_key=signing_key, connect_timeout=60.0, sysid=sysid)
        if stack is not None:   # the ground station answers terrain requests from the simulator's world
            c.terrain = world_terrain(home, sim_args)
        c.wait_ready(60.0)
        for name, value in (params or {}).items():
            try:
                got = c.set_param(name, value)
            except ClientError:  # ArduPilot answers nothing for a name it does not have
                raise RuntimeError(f"parameter {name}: no answer (not a parameter of this vehicle)") from None
            if got != float32(value):   # the wire carries float32: 0.04182 comes back as 0.0418199...
                why = "; ".join(c.statustexts[-2:]) or "no PARAM_VALUE with the new value"
                raise RuntimeError(f"parameter {name} = {value:g} refused ({why})")
        for kind, items in ((mavlink.MAV_MISSION_TYPE_FENCE, plan.fence), (mavlink.MAV_MISSION_TYPE_RALLY, plan.rally),
                            (mavlink.MAV_MISSION_TYPE_MISSION, plan.mission)):
            if items or kind == mavlink.MAV_MISSION_TYPE_MISSION:
                result = c.upload(items, kind)
                if result != mavlink.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"upload refused: {mavlink.enums['MAV_MISSION_RESULT'][result].name}")
        for msg_id in (mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                       mavlink.MAVLINK_MSG_ID_VFR_HUD, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
                       mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_SIMSTATE):
            c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 100_000)  # 10 Hz of simulator time
        # Off on this connection, what the report does not read: at --speedup max the streams run
        # hundreds of times faster than at 1x, and these would be most of them.
        for name in UNREAD_STREAMS:
            c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(mavlink, f"MAVLINK_MSG_ID_{name}"), -1)
        if needs_terrain(plan.mission) and not c.last_heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            c.wait_ready_to_arm(120.0)   # the terrain still arriving (if it never does, the arm says why)
        if needs_takeoff_first(plan.mission):
            _take_off_first(c, report, progress)
        if c.set_mode(M.AUTO) != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError("AUTO refused: " + "; ".join(c.statustexts[-3:]))
        if not c.last_heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED and c.arm() != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError("arming refused: " + "; ".join(c.statustexts[-3:]))
        _follow(c, report, home, plan, max_sim_s, t_wall0 + max_wall_s, progress,
                steady_wind_ne(wind, params) if stack is not None else None)
        c.close()
    finally:
        report.wall_time_s = time.monotonic() - t_wall0
        if stack is not None:
            stack.stop()
            tmp.cleanup()
    return report


NAMED_HOME_REACH_M = 50_000.0   # a named SITL location this near the mission's first point is its field


def flight_home(plan) -> tuple[Home, str | None]:
    """Where the started simulator puts the aircraft: the file's home, unless that is 0,0 (no home
    written: ArduPilot ignores row 0 and takes home from its GPS, and its autotest files written so
    start at the SITL location they were made at). Then the named location (sitl/data/locations.txt,
    ArduPilot's) nearest the mission's first point, within 50 km; else that point, at 0 m AMSL.
    The second value says which, when it is not the file's."""
    lat, lon, alt = plan.home or (0.0, 0.0, 0.0)
    if lat != 0.0 or lon != 0.0:
        return Home(lat, lon, alt), None
    first = next(((it.lat_deg, it.lon_deg) for it in plan.mission[1:] if it.placed), None)
    if first is None:
        return Home(lat, lon, alt), None
    from sitl.locations import read_locations
    from uavmath.geodesy import geodetic_to_ned
    def reach(loc) -> float:
        n, e, _ = geodetic_to_ned(loc.home, first[0], first[1], loc.home.alt_m)
        return math.hypot(n, e)
    name, loc = min(read_locations().items(), key=lambda kv: reach(kv[1]))
    if reach(loc) <= NAMED_HOME_REACH_M:
        return loc.home, f"home is 0,0 in the file: starting at {name}, the SITL location nearest the mission"
    return Home(first[0], first[1], 0.0), "home is 0,0 in the file: starting under the mission's first point, at 0 m"


def world_terrain(home: Home, sim_args: list[str]):
    """The terrain the started simulator flies over: its --terrain tiles, else level ground at
    home's altitude (what `fly`, as ground station, answers TERRAIN_REQUEST from)."""
    from uavmath.terrain import Flat, SrtmTerrain
    given = terrain_args(sim_args)
    return SrtmTerrain(given[1]) if given else Flat(home.alt_m)


def _take_off_first(c: Client, report: Report, progress) -> None:
    """A mission with no NAV_TAKEOFF first would sit on the ground, armed at zero throttle, as
    ArduPlane does (and this wing is hand-launched): take off first as ArduPilot's autotest does,
    in TAKEOFF mode to TKOFF_ALT, and say so."""
    alt = c.params().get("TKOFF_ALT", 50.0)
    if c.set_mode(M.TAKEOFF) != mavlink.MAV_RESULT_ACCEPTED or c.arm() != mavlink.MAV_RESULT_ACCEPTED:
        raise RuntimeError("TAKEOFF refused: " + "; ".join(c.statustexts[-3:]))
    up = c.wait("GLOBAL_POSITION_INT", TAKEOFF_LIMIT_S, cond=lambda m: m.relative_alt / 1000.0 >= alt - TAKEOFF_SHORT_M)
    if up is None:
        raise RuntimeError(f"TAKEOFF did not climb to {alt:g} m: " + "; ".join(c.statustexts[-3:]))
    note = takeoff_note(alt)
    report.notes.append(note)
    if progress is not None:
        progress(note)


UNREAD_STREAMS = ("LOCAL_POSITION_NED", "GPS_RAW_INT", "SERVO_OUTPUT_RAW",
                  "EXTENDED_SYS_STATE", "SYSTEM_TIME", "SYS_STATUS", "HOME_POSITION")


FOLLOWED = ("HEARTBEAT", "NAV_CONTROLLER_OUTPUT", "GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED", "MISSION_CURRENT",
            "BATTERY_STATUS", "STATUSTEXT", "VFR_HUD", "ATTITUDE", "SIMSTATE", "WIND")


class _Follower:
    """Builds the report from telemetry, one handler per message type; `done` says why it ended."""

    def __init__(self, r: Report, home: Home, plan, max_sim_s: float, armed: bool, progress,
                 steady_wind: tuple[float, float] | None = None) -> None:
        self.r, self.home, self.max_sim_s, self.progress = r, home, max_sim_s, progress
        self.steady_wind = steady_wind   # m/s north, east: what WIND is judged against (None: unknown)
        self.airborne_at: float | None = None   # simulator time of the first sample off the ground
        self.wind_err: list[float] = []          # m/s, horizontal
        self.armed_seen = armed  # (the HEARTBEAT showing the arming may have come with the arm's ACK)
        self.current: int | None = 0
        self.mission = plan.mission
        self.item_cmd = {it.seq: it.command for it in plan.mission}
        self.nav_pos = nav_positions(plan, home)
        self.rtl_item: int | None = None     # the NAV_RETURN_TO_LAUNCH item the mission reached
        self.handed_over: int | None = None  # ... and RTL mode took over from it
        self.xt: list[float] = []
        self.ae: list[float] = []
        self.se: list[float] = []
        self.last_pos = None
        self.attitude = self.position = None        # the newest ATTITUDE and GLOBAL_POSITION_INT
        self.att_err: list[float] = []               # deg, the larger of roll's and pitch's
        self.pos_err: list[float] = []               # m, horizontal
        self.path_xt: float | None = None
        self.t0_sim = None
        self.last_print = 0.0
        self.done = ""

    def frames_lost(self, n: int) -> None:
        # A MISSION_CURRENT may have been among them: which leg the samples belong to is unknown
        # until the next one.
        self.r.telemetry_lost_frames += n
        self.current = None

    def texts(self, new: list[str]) -> None:
        for text in new:
            self.r.statustext.append(text)
            if "crash" in text.lower():
                self.r.crashed = True
            self._note_rtl_item(text)
        if any(t.startswith("Mission complete") for t in new):
            self.done = "mission complete"
        if self.r.crashed:
            self.done = "crashed"

    def _note_rtl_item(self, text: str) -> None:
        """ "Mission: 4 RTL": the mission reached its NAV_RETURN_TO_LAUNCH (RTL mode follows)."""
        words = text.split()
        if len(words) == 3 and words[0] == "Mission:" and words[2] == "RTL" and words[1].isdigit():
            seq = int(words[1])
            if self.item_cmd.get(seq) == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self.rtl_item = seq

    def on_HEARTBEAT(self, msg) -> None:
        if msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            self.armed_seen = True
            if self.rtl_item is not None and msg.custom_mode == M.RTL:
                # ArduPlane's RTL item switches modes and reports nothing reached: the mission
                # ends there, its work done.
                self.handed_over = self.rtl_item
                self.done = "mission RTL"
        elif self.armed_seen:
            self.r.landed = any(t.startswith(LANDED_TEXT) for t in self.r.statustext)
            self.done = "disarmed"

    def on_MISSION_ITEM_REACHED(self, msg) -> None:
        self.r.reached_sequence.append(msg.seq)
        self.current = None  # the next item is unknown until MISSION_CURRENT says: no samples meanwhile

    def on_MISSION_CURRENT(self, msg) -> None:
        self.current = msg.seq

    def on_NAV_CONTROLLER_OUTPUT(self, msg) -> None:
        self.path_xt = msg.xtrack_error
        if self.item_cmd.get(self.current) == mavlink.MAV_CMD_NAV_WAYPOINT and self.armed_seen:
            self.xt.append(abs(msg.xtrack_error))
            self.ae.append(msg.alt_error)
            self.se.append(msg.aspd_error)

    def on_ATTITUDE(self, msg) -> None:
        self.attitude = msg

    def on_SIMSTATE(self, s) -> None:
        """The truth, sent in the same tick as the ATTITUDE and GLOBAL_POSITION_INT before it (all
        three at one interval: one deferred-message bucket)."""
        a, p = self.attitude, self.position
        if a is None or not self._airborne():
            return
        self.att_err.append(math.degrees(max(abs(math.remainder(a.roll - s.roll, 2 * math.pi)),
                                             abs(math.remainder(a.pitch - s.pitch, 2 * math.pi)))))
        n, e, _ = geodetic_to_ned(self.home, p.lat / 1e7, p.lon / 1e7, 0.0)
        tn, te, _ = geodetic_to_ned(self.home, s.lat / 1e7, s.lng / 1e7, 0.0)
        self.pos_err.append(math.hypot(n - tn, e - te))

    def _airborne(self) -> bool:
        """Armed and over 2 m above home: where the estimate is judged."""
        return self.armed_seen and self.position is not None and self.position.relative_alt > 2000

    def on_WIND(self, w) -> None:
        """WIND's direction is where the wind comes from (deg), its speed horizontal."""
        p = self.position
        if self.steady_wind is None or not self._airborne():
            return
        t = p.time_boot_ms / 1000.0
        self.airborne_at = t if self.airborne_at is None else self.airborne_at
        if t - self.airborne_at < WIND_SETTLE_S:
            return
        d = math.radians(w.direction)
        n, e = -w.speed * math.cos(d), -w.speed * math.sin(d)
        self.wind_err.append(math.hypot(n - self.steady_wind[0], e - self.steady_wind[1]))

    def on_BATTERY_STATUS(self, msg) -> None:
        self.r.battery_used_mAh = float(msg.current_consumed)
        self.r.battery_remaining_pct = float(msg.battery_remaining)

    def on_GLOBAL_POSITION_INT(self, msg) -> None:
        r = self.r
        t = msg.time_boot_ms / 1000.0
        self.t0_sim = t if self.t0_sim is None else self.t0_sim
        r.sim_time_s = t - self.t0_sim
        n, e, _ = geodetic_to_ned(self.home, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0)
        self.last_pos = (n, e)
        self.position = msg
        r.track.append((t, n, e, msg.relative_alt / 1000.0, self.path_xt, self.current if self.armed_seen else None))
        if self.progress is not None and time.monotonic() - self.last_print > 1.0:
            self.last_print = time.monotonic()
            self.progress(f"t={r.sim_time_s:6.0f} s  item {self.current!s:>4}  reached {len(set(r.reached_sequence))}/"
                          f"{r.waypoints_total}  alt {msg.relative_alt / 1000.0:5.1f} m  "
                          f"battery {r.battery_remaining_pct:.0f} %")
        if r.sim_time_s > self.max_sim_s:
            self.done = f"simulated time limit {self.max_sim_s:.0f} s"

    def finish(self) -> None:
        r = self.r
        nav_seqs = owed_nav(self.mission, self.handed_over)
        r.waypoints_total = len(nav_seqs)
        done = set(r.reached_sequence) | ({self.handed_over} if self.handed_over is not None else set())
        r.waypoints_reached = len(done & nav_seqs)
        failsafe = any(failsafe_kind(t) for t in r.statustext)
        r.completed = (not r.crashed and not failsafe and r.waypoints_reached == r.waypoints_total
                       and r.end_reason in GOOD_ENDS)
        if self.xt:
            r.xtrack_rms_m = _rms(self.xt)
            r.xtrack_max_m = max(self.xt)
            r.alt_err_rms_m = _rms(self.ae)
            r.airspeed_err_rms_mps = _rms(self.se)
        if r.landed and self.last_pos is not None:
            r.landed_distance_from_home_m = math.hypot(*self.last_pos)
        if self.att_err and self.pos_err:
            r.estimation = dict(attitude_err_rms_deg=_rms(self.att_err), attitude_err_max_deg=max(self.att_err),
                                position_err_rms_m=_rms(self.pos_err), position_err_max_m=max(self.pos_err))
        if self.wind_err:
            r.estimation.update(wind_err_rms_mps=_rms(self.wind_err), wind_err_max_mps=max(self.wind_err))
        waypoints = {s for s, cmd in self.item_cmd.items() if cmd == mavlink.MAV_CMD_NAV_WAYPOINT}
        legs = legs_mod.legs_flown(r.track, self.nav_pos, waypoints)
        r.legs = [leg.as_dict() for leg in legs]
        summary = legs_mod.summarise(legs)
        r.capture_worst_m, r.legs_uncaptured = summary.capture_worst_m, summary.legs_uncaptured
        r.xtrack_mid_rms_m, r.overshoot_worst_m = summary.xtrack_mid_rms_m, summary.overshoot_worst_m


def nav_positions(plan, home: Home) -> dict[int, tuple[float, float] | None]:
    """Each flown NAV item's (north, east) from home, None for one whose next leg does not start
    at its position: a NAV_TAKEOFF (the leg after it starts where the climb ended, ArduPlane's
    prev_WP_loc = current_loc) or an item at 0, 0."""
    out: dict[int, tuple[float, float] | None] = {}
    for it in plan.mission[1:]:
        if it.command in FLOWN_NAV:
            located = not (it.lat_deg == 0 and it.lon_deg == 0) and it.command != mavlink.MAV_CMD_NAV_TAKEOFF
            out[it.seq] = geodetic_to_ned(home, it.lat_deg, it.lon_deg, home.alt_m)[:2] if located else None
    return out


def _rms(values: list[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values))


def _follow(c: Client, r: Report, home: Home, plan, max_sim_s: float, wall_deadline: float, progress,
            steady_wind: tuple[float, float] | None = None) -> None:
    f = _Follower(r, home, plan, max_sim_s, bool(c.last_heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
                  progress, steady_wind)
    seen_text, lost = 0, c.m.mav_loss
    while not f.done and time.monotonic() < wall_deadline:
        msg = c.wait(list(FOLLOWED), 5.0)
        if c.m.mav_loss != lost:
            f.frames_lost(c.m.mav_loss - lost)
            lost = c.m.mav_loss
        f.texts(c.statustexts[seen_text:])
        seen_text = len(c.statustexts)
        if msg is None:
            r.end_reason = "telemetry stopped"
            return
        handler = getattr(f, "on_" + msg.get_type(), None)
        if handler is not None:
            handler(msg)
    r.end_reason = f.done or "wall-time limit"
    # what was already sent when the flight ended (MISSION_ITEM_REACHED follows its STATUSTEXT)
    drain_until = time.monotonic() + 1.0
    while time.monotonic() < drain_until:
        msg = c.wait(["MISSION_ITEM_REACHED", "BATTERY_STATUS"], 0.3)
        if msg is None:
            break
        getattr(f, "on_" + msg.get_type())(msg)
    f.finish()
    r.geotags = geotags(c.camera_feedback)
    r.geotag_count = len(r.geotags)


def geotags(feedback) -> list[dict]:
    """The CAMERA_FEEDBACK messages as geotags, one per image (a repeated one counted once)."""
    seen, out = set(), []
    for m in feedback:
        if m.img_idx in seen:
            continue
        seen.add(m.img_idx)
        out.append({"img_idx": m.img_idx, "t_s": m.time_usec / 1e6, "lat": m.lat / 1e7, "lon": m.lng / 1e7,
                    "alt": float(m.alt_msl)})
    return out


@dataclass(frozen=True)
class Outcome:
    """One expectation judged against a report: what was expected, what was measured."""
    key: str
    passed: bool
    text: str   # the failure, or what was measured when it passed


_AT_MOST = {"xtrack_max_m": "xtrack_max_m", "xtrack_rms_m": "xtrack_rms_m", "alt_err_rms_m": "alt_err_rms_m",
            "sim_time_max_s": "sim_time_s", "battery_remaining_max_pct": "battery_remaining_pct",
            "landed_within_m_of_home": "landed_distance_from_home_m",
            # per-leg figures (gcs_tools/legs.py): the mean of the legs' middle-80 % RMS, the worst overshoot
            "xtrack_mid_rms_m_max": "xtrack_mid_rms_m", "overshoot_m_max": "overshoot_worst_m"}
_AT_LEAST = {"battery_remaining_min_pct": "battery_remaining_pct"}
_EQUAL = ("completed", "landed", "crashed")
# every waypoint leg captured, the latest capture within this many metres of the leg's start
CAPTURE_KEY = "capture_m_max"
EXPECT_KEYS = (*_EQUAL, "waypoints", "reached_sequence", *_AT_MOST, *_AT_LEAST, CAPTURE_KEY, "statustext")


def _fig(v) -> str:
    return f"{v:.2f}" if isinstance(v, float) else str(v)


def evaluate(report: Report, expect_doc: dict) -> list[Outcome]:
    """Every expectation of the [expect] table, in the file's order (an aircraft that is not
    expected to crash must not: `crashed = false` is implied)."""
    exp = dict(expect_doc.get("expect", {}))
    exp.setdefault("crashed", False)
    d = report.as_dict()
    out = []
    for key, want in exp.items():
        if key in _EQUAL:
            out.append(Outcome(key, d[key] == want, f"{key}: expected {want}, got {d[key]}"))
        elif key == "waypoints" and want == "all":
            out.append(Outcome(key, report.waypoints_reached == report.waypoints_total,
                               f"waypoints: reached {report.waypoints_reached} of {report.waypoints_total}"))
        elif key == "waypoints":
            missing = sorted(set(want) - set(report.reached_sequence))
            out.append(Outcome(key, not missing, f"waypoints not reached: {missing}" if missing
                               else f"waypoints {sorted(want)} all reached"))
        elif key == "reached_sequence":
            out.append(Outcome(key, report.reached_sequence == want,
                               f"reached sequence {report.reached_sequence}, expected {want}"))
        elif key in _AT_MOST:
            v = d[_AT_MOST[key]]
            ok = v is not None and v <= want
            out.append(Outcome(key, ok, f"{_AT_MOST[key]} = {_fig(v)} {'within' if ok else 'exceeds'} {want}"))
        elif key == CAPTURE_KEY:
            v, never = report.capture_worst_m, report.legs_uncaptured
            ok = v is not None and never == 0 and v <= want
            text = (f"{never} of {len(report.legs)} legs never captured (within {legs_mod.CAPTURE_BAND_M:g} m)"
                    if never or v is None else f"capture_worst_m = {_fig(v)} {'within' if ok else 'exceeds'} {want}")
            out.append(Outcome(key, ok, text))
        elif key in _AT_LEAST:
            v = d[_AT_LEAST[key]]
            ok = v is not None and v >= want
            out.append(Outcome(key, ok, f"{_AT_LEAST[key]} = {_fig(v)} {'at least' if ok else 'below'} {want}"))
        elif key == "statustext":
            missing = [t for t in want if not any(t in seen for seen in report.statustext)]
            out.append(Outcome(key, not missing, f"no STATUSTEXT containing {missing[0]!r}" if missing
                               else f"STATUSTEXTs seen: {want}"))
    return out


def vehicle_params(doc: dict) -> dict[str, float]:
    """What an expectations file sets on the vehicle before the flight: [params], then [sim] (the
    simulated world's SIM_ parameters, which the vehicle relays to its simulator)."""
    return {**doc.get("params", {}), **{sim_name(k): v for k, v in doc.get("sim", {}).items()}}


def check(report: Report, expect_doc: dict) -> list[str]:
    """Failures of the report against the [expect] table (empty: it passed)."""
    return [o.text for o in evaluate(report, expect_doc) if not o.passed]


CONDITION_KEYS = ("wind", "seed", "max_sim_s")


def fly_expecting(mission: Path, doc: dict, speedup: str = "max", progress=None,
                  extra_params: dict[str, float] | None = None) -> Report:
    """Fly the mission under an expectations document's [conditions] and [params] (a fleet's
    vehicle: gcs_tools.fleet_fly.expecting); `extra_params` go over the file's."""
    cond = doc.get("conditions", {})
    return fly(mission, speedup, wind=cond.get("wind"), seed=cond.get("seed"),
               max_sim_s=cond.get("max_sim_s", 1800.0), progress=progress,
               params={**vehicle_params(doc), **(extra_params or {})})


def fly_with_expectations(mission: Path, expect: Path | None = None, speedup: str = "max", progress=None,
                          extra_params: dict[str, float] | None = None):
    doc = load_expectations(expect) if expect else {}
    report = fly_expecting(mission, doc, speedup, progress, extra_params)
    return report, check(report, doc) if doc else []


def expectations_for(mission: Path) -> Path | None:
    p = mission.with_suffix(".expect.toml")
    return p if p.exists() else None


def plot_report(report: Report, out: str | Path, plan: missionfile.Plan | None = None) -> str:
    from analysis.plotting import pyplot
    plt = pyplot()
    plan = plan if plan is not None else missionfile.load(report.mission)
    h = plan.home
    home = Home(*h)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5.5))
    a1.plot([p[2] for p in report.track], [p[1] for p in report.track], "-", lw=1.2, label="flown")
    wps = [geodetic_to_ned(home, it.lat_deg, it.lon_deg, home.alt_m) for it in plan.mission[1:]
           if it.command in NAV and not (it.lat_deg == 0 and it.lon_deg == 0)]
    a1.plot([w[1] for w in wps], [w[0] for w in wps], "o--", color="tab:red", ms=5, lw=0.8, label="mission")
    a1.plot([0], [0], "k^", label="home")
    a1.set_aspect("equal", adjustable="datalim")
    a1.set_xlabel("east (m)")
    a1.set_ylabel("north (m)")
    a1.legend()
    a1.grid(alpha=0.3)
    a1.set_title(Path(report.mission).name)
    a2.plot([p[0] - report.track[0][0] for p in report.track], [p[3] for p in report.track])
    a2.set_xlabel("simulated time (s)")
    a2.set_ylabel("altitude above home (m)")
    a2.grid(alpha=0.3)
    a2.set_title("completed" if report.completed else f"NOT completed: {report.end_reason}")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return str(out)
