"""Navigation tasks and mission execution: what to fly now, as a path plus targets.

Each NAV item of a mission becomes a task with `update(state) -> NavOutput`. The mission runner
walks the items as ArduPilot's AP_Mission does (seq 0 is home): it starts each item it meets,
saying "Mission: 3 WP" as ArduPlane does, executes DO items, holds them behind CONDITION items,
follows DO_JUMP with its repeat counts, and reports what completed and what was said.
Pure logic: time is in the state, no clock is read. Positions are local NED metres about home,
altitudes metres above home.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavmath.geodesy import Home, ned_to_geodetic
from uavmath.rotations import wrap_pi
from uavmath.vectors import Vec3

from .guidance.manager import DubinsManager, FilletManager, RadiusSwitchManager
from .guidance.paths import Line, Orbit
from .mission import MISSION_COMMANDS, NAV_COMMANDS, MissionItem, mission_type_name
from .params import Params
from .payload import PAYLOAD_COMMANDS

C = mavlink
INFO, NOTICE, WARNING = C.MAV_SEVERITY_INFO, C.MAV_SEVERITY_NOTICE, C.MAV_SEVERITY_WARNING


class NavState(NamedTuple):
    """The autopilot's estimate of the vehicle, SI, NED about home (a NamedTuple: one is built
    every control step)."""
    t: float
    pos: Vec3
    vel: Vec3
    roll: float
    pitch: float
    yaw: float
    p: float
    q: float
    r: float
    airspeed: float

    @property
    def altitude(self) -> float:
        return -self.pos[2]

    @property
    def groundspeed(self) -> float:
        return math.hypot(self.vel[0], self.vel[1])

    @property
    def course(self) -> float:
        return math.atan2(self.vel[1], self.vel[0]) if self.groundspeed > 1.0 else self.yaw

    @property
    def climb_rate(self) -> float:
        return -self.vel[2]

    @property
    def wind(self) -> Vec3:
        """Ground velocity minus air velocity along the nose (sideslip and alpha neglected)."""
        c = math.cos(self.pitch) * self.airspeed
        return (self.vel[0] - c * math.cos(self.yaw), self.vel[1] - c * math.sin(self.yaw), 0.0)


@dataclass
class NavOutput:
    path: Line | Orbit | None = None
    altitude: float | None = None    # m above home; None: the path's own altitude profile
    airspeed: float | None = None    # None: the cruise speed
    pitch: float | None = None       # hold this pitch instead of flying the altitude
    roll: float | None = None        # hold this bank instead of flying the path
    throttle: float | None = None    # hold this throttle instead of flying the airspeed
    climb_pitch_min: float | None = None  # takeoff climb: pitch for airspeed, not below this (rad)
    pitch_min: float | None = None   # the altitude loop's pitch, not below this (rad): the flare's LAND_PITCH_DEG
    launch: bool = False             # ask the thrower (the simulator) to launch now
    done: bool = False
    landed: bool = False             # touchdown detected (LAND)
    target: Vec3 | None = None       # where the task is heading, for telemetry
    status: str = ""


def _dist2(a: Vec3, b: Vec3) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


# Items whose "here" at altitude 0 stays at altitude 0: a takeoff to 0 m means nothing, and a
# landing here touches down here. (ArduPlane's set_next_WP takes altitude 0 with latitude and
# longitude 0 as the current altitude for these too: a difference, kept because its landing would
# then aim to touch down at the height it starts from.)
KEEP_ZERO_ALT = frozenset((mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND))


def land_airspeed(params: Params) -> float:
    """The approach airspeed: TECS_LAND_ARSPD, or below 0 halfway between AIRSPEED_MIN and
    AIRSPEED_CRUISE (AP_TECS), at most AIRSPEED_MAX; TECS lowers its minimum to a landing demand
    below AIRSPEED_MIN, so that is flown as set."""
    v = params["TECS_LAND_ARSPD"]
    if v < 0.0:
        v = 0.5 * (params["AIRSPEED_MIN"] + params["AIRSPEED_CRUISE"])
    return min(v, params["AIRSPEED_MAX"])


def owed_nav(items, handed_over: int | None = None) -> set[int]:
    """The NAV items a flight of `items` is to reach (seqs): those the vehicle flies (not SKIPPED_NAV),
    and, once the mission's RTL item has handed over to RTL mode, none after it (ArduPlane flies
    them only if something jumps there)."""
    seqs = {it.seq for it in items if it.command in NAV_COMMANDS - SKIPPED_NAV and it.seq > 0}
    return seqs if handed_over is None else {s for s in seqs if s <= handed_over}


def holds_altitude(item: MissionItem) -> bool:
    """An item "here" (latitude and longitude 0) at altitude 0: flown at the current altitude."""
    return not item.placed and item.alt_m == 0.0 and item.command not in KEEP_ZERO_ALT


def loiter_radius(item: MissionItem, params: Params) -> tuple[float, int]:
    """The radius (m) and direction (1 clockwise, -1 counter-clockwise) a loiter item is flown at,
    as ArduPlane flies it: AP_Mission keeps LOITER_UNLIM's and LOITER_TURNS' radius (param3) and
    LOITER_TO_ALT's (param2), but no room is left for LOITER_TIME's, which flies WP_LOITER_RAD;
    any radius of 1 m or less is WP_LOITER_RAD too (Plane::update_loiter). The sign gives the
    direction in every case."""
    signed = item.param2 if item.command == mavlink.MAV_CMD_NAV_LOITER_TO_ALT else item.param3
    kept = item.command != mavlink.MAV_CMD_NAV_LOITER_TIME and abs(signed) > 1.0
    return (abs(signed) if kept else params["WP_LOITER_RAD"]), (-1 if signed < 0 else 1)


def on_ground(st: NavState) -> bool:
    """Resting or sliding on the belly near home level."""
    return st.altitude < 0.8 and abs(st.climb_rate) < 0.7


def at_rest(st: NavState) -> bool:
    return on_ground(st) and st.groundspeed < 1.0


class Task:
    name = "task"

    def update(self, st: NavState) -> NavOutput:
        raise NotImplementedError

    def say(self, text: str, severity: int = INFO) -> None:
        """A STATUSTEXT the task's owner passes on (ArduPlane's words for the task's events)."""
        self.__dict__.setdefault("_said", []).append((severity, text))

    def drain_said(self) -> list[tuple[int, str]]:
        said = self.__dict__.pop("_said", [])
        return said


# A fillet is flown where it starts at most this many turn radii before its waypoint (turns up to
# 2 atan 2 = 127 deg); a sharper turn would leave the leg (a survey pass) that much early, so the
# aircraft flies on to the waypoint and turns back onto the next leg there instead.
MAX_FILLET_TANGENT_RADII = 2.0
# Arriving at a leg's start off its course by more than this: turn onto it there (a Dubins path).
TURN_ON_RAD = math.radians(1.0)
# A turn onto the next leg ends this many turn radii before the leg's start, on its line: the bank
# reversals of a bulb turn leave the aircraft off the arc, and the straight run-in lets it settle
# before the leg (a survey pass) begins rather than on it.
RUN_IN_RADII = 1.0
# A leg from where the aircraft was is joined by a Dubins path onto the next leg only when the target
# is more than this off its course: turning onto the direct line would swing out more than
# R (1 - cos 45 deg) = 0.3 R; below it the line from here, the follower converging, is flown.
JOIN_TURN_RAD = math.radians(45.0)
# AUTO entered in flight (no leg flown before): joined from the aircraft's course when faster than this.
JOIN_MIN_GROUNDSPEED = 5.0
# The switches into and out of a path's arcs are made this far ahead of the aircraft (its ground
# velocity times this): the bank takes about this long to build or to level, so the turn starts
# where the arc starts instead of after it, and the roll-out ends on the line, not beyond it.
# (A waypoint flown straight through is reached where it is.)
SWITCH_LEAD_S = 0.8


def _ahead(st: NavState) -> Vec3:
    return (st.pos[0] + st.vel[0] * SWITCH_LEAD_S, st.pos[1] + st.vel[1] * SWITCH_LEAD_S, st.pos[2])


def _course(a: Vec3, b: Vec3) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


def _no_room_for_two_fillets(a, b, radius: float) -> bool:
    return _dist2(a, b) < 2.0 * radius - 1.0  # (1 m: rounding of exact fits)


def is_connector(start, target, following, radius: float) -> bool:
    """A leg shorter than two turn radii with a leg after it: after a waypoint leg, WaypointTask
    flies it as one Dubins turn from the leg before onto the leg after, not as a line. Positions:
    (north, east, ...)."""
    return (following is not None and _dist2(target, following) > 1.0 and _dist2(start, target) >= 1.0
            and _no_room_for_two_fillets(start, target, radius))


class WaypointTask(Task):
    """Fly to `target` from `start`. With NAV_PATH_MGR 1 the turns are planned so that every leg
    is flown on its line (B&M ch. 11: fillets and Dubins paths, half-plane switching):

    - a turn onto a following leg at least two turn radii long is a fillet, where the fillet fits
      and starts at most MAX_FILLET_TANGENT_RADII radii before the waypoint;
    - otherwise the leg is flown to its waypoint (`exit_course` is then its course), and the next
      leg, given that course as `in_course`, turns onto itself at its start by a Dubins path;
    - a leg shorter than two turn radii between two others (a lawnmower's connector between passes
      closer than a turn diameter) is not flown as a line: its Dubins path goes from its start on
      the previous leg's course to its end on the next leg's, the bulb beyond the pass ends that
      arrives on the next pass aligned;
    - so is a leg that starts `from_here`, where the aircraft happened to be (a takeoff's climb
      ended, AUTO entered in flight), with a leg after it and its target more than JOIN_TURN_RAD
      off the aircraft's course: its line means nothing to the mission, arriving on the next leg
      does (ArduPlane flies the line from there, turning onto it).

    With NAV_PATH_MGR 0, the paper's switch within WP_RADIUS."""
    name = "waypoint"

    def __init__(self, params: Params, start: Vec3, target: Vec3, following: Vec3 | None,
                 airspeed: float | None, in_course: float | None = None, from_here: bool = False) -> None:
        self.target = target
        self.airspeed = airspeed
        self._alt_range = sorted((-start[2], -target[2]))
        self._start_alt = -start[2]
        self._turn_on_to: tuple[Vec3, Vec3] | None = None  # a turn onto the next leg: from, to
        self.turn_on: DubinsManager | None = None
        self.exit_course: float | None = None
        if params["NAV_PATH_MGR"] != 1:
            self.manager = RadiusSwitchManager(self._leg_start(start, target), params["WP_RADIUS"])
            return
        radius = params["NAV_TURN_RAD"]
        has_next = following is not None and _dist2(target, following) > 1.0
        # arrived at `start` (a waypoint) on another course, the last leg ended there
        turned = (in_course is not None and not from_here and _dist2(start, target) >= 1.0
                  and abs(wrap_pi(_course(start, target) - in_course)) > TURN_ON_RAD)
        joins = (from_here and in_course is not None and has_next and _dist2(start, target) >= 1.0
                 and abs(wrap_pi(_course(start, target) - in_course)) > JOIN_TURN_RAD)
        if joins or (turned and is_connector(start, target, following, radius)):
            # onto the next leg's line before the target, then straight on to it
            entry = self._run_in(target, _course(target, following), radius)
            self.turn_on = DubinsManager([(*start, in_course), (*entry, _course(target, following))], radius)
            self.manager = FilletManager([entry, target], radius)
            self._turn_on_to = (start, entry)
            return
        if turned:  # onto this leg's line before its start (beyond the waypoint just reached)
            entry = self._run_in(start, _course(start, target), radius)
            self.turn_on = DubinsManager([(*start, in_course), (*entry, _course(start, target))], radius)
        self.manager = None
        if has_next and not _no_room_for_two_fillets(target, following, radius):
            try:
                self.manager = FilletManager([start, target, following], radius,
                                             max_tangent=MAX_FILLET_TANGENT_RADII * radius)
            except ValueError:
                pass  # a reversal, a turn too sharp, or no room for the fillet
        if self.manager is None:
            self.manager = FilletManager(self._leg_start(start, target), radius)
            self.exit_course = _course(start, target) if has_next else None

    def _turn_on_altitude(self, pos: Vec3) -> float:
        """A turn onto this leg at its start is flown at the start's altitude; a turn onto the next
        leg climbs or descends to the target's as it nears where it joins that leg's line (held
        while the turn takes it farther away), never in one step."""
        if self._turn_on_to is None:
            return self._start_alt
        (start, entry) = self._turn_on_to
        whole = _dist2(start, entry)
        done = 1.0 if whole < 1.0 else min(max(1.0 - _dist2(pos, entry) / whole, 0.0), 1.0)
        return -start[2] + (start[2] - entry[2]) * done

    @staticmethod
    def _run_in(point: Vec3, course: float, radius: float) -> Vec3:
        """RUN_IN_RADII turn radii before `point` on the line through it along `course`."""
        d = RUN_IN_RADII * radius
        return (point[0] - d * math.cos(course), point[1] - d * math.sin(course), point[2])

    @staticmethod
    def _leg_start(start: Vec3, target: Vec3) -> list[Vec3]:
        if _dist2(start, target) < 1.0:  # already there: a zero-length leg
            start = (target[0] - 1.0, target[1], target[2])
        return [start, target]

    def update(self, st: NavState) -> NavOutput:
        ahead = _ahead(st)
        if self.turn_on is not None:
            path = self.turn_on.update(st.pos, ahead)
            if not self.turn_on.finished:
                return NavOutput(path=path, altitude=self._turn_on_altitude(st.pos), airspeed=self.airspeed,
                                 done=False, target=self.target)
            self.turn_on = None
        path = self.manager.update(st.pos, ahead)
        done = 1 in self.manager.drain_events() or self.manager.finished
        # On a fillet, the waypoint's altitude; on a line, the line's.
        alt = -path.center[2] if isinstance(path, Orbit) else self._line_altitude(path, st.pos)
        return NavOutput(path=path, altitude=alt, airspeed=self.airspeed, done=done, target=self.target)

    def _line_altitude(self, line: Line, pos: Vec3) -> float:
        """The line's altitude abreast of the aircraft (B&M eq. 10.5: a climb or descent spread
        over the leg), held between the leg's two altitudes: ArduPlane constrains the proportion
        flown to 0..1 (set_target_altitude_proportion), so behind the leg's start (turning back
        onto it after a takeoff that ended past the waypoint) or past its end the target is that
        end's altitude, never an extrapolation into the ground."""
        (rn, re, rd), (qn, qe, qd) = line.origin, line.direction
        qh = math.hypot(qn, qe)
        along = ((pos[0] - rn) * qn + (pos[1] - re) * qe) / qh
        lo, hi = self._alt_range
        return min(max(-rd - along * qd / qh, lo), hi)


# ArduPlane's isHeadingLinedUp: a loiter is left within 10 deg of the bearing to the next
# waypoint, 10 deg more for each full circle flown waiting for it (so a wind that keeps the
# course off never holds the aircraft for ever).
EXIT_HEADING_RAD = math.radians(10.0)
EXIT_NEAR_RADII = 1.05  # a next waypoint this close to the centre can never be pointed at: leave at once


class LoiterTask(Task):
    """Orbit a point: for ever, for some turns, for some time, or until an altitude is reached.

    A loiter that ends (turns, time, altitude) is left as ArduPlane's verify_loiter_heading leaves
    it: once that goal is met, the orbit goes on until the course over the ground points at
    `exit_toward` (the next NAV item's position; None: there is none, leave at once)."""
    name = "loiter"

    def __init__(self, center: Vec3, radius: float, direction: int, kind: str = "unlim",
                 amount: float = 0.0, airspeed: float | None = None, exit_toward: Vec3 | None = None,
                 exit_from_here: bool = False) -> None:
        self.orbit = Orbit(center, radius, direction)
        self.kind, self.amount, self.airspeed = kind, amount, airspeed
        self.exit_toward = exit_toward
        self.exit_from_here = exit_from_here  # param4 "xtrack": the next leg starts at the exit, not the centre
        self._swept = 0.0
        self._angle: float | None = None
        self._since: float | None = None
        self._goal_swept: float | None = None  # the angle swept when the goal was met

    def update(self, st: NavState) -> NavOutput:
        c = self.orbit.center
        on_circle = abs(_dist2(st.pos, c) - self.orbit.radius) < max(10.0, 0.25 * self.orbit.radius)
        angle = math.atan2(st.pos[1] - c[1], st.pos[0] - c[0])
        goal = False
        if on_circle:
            if self._angle is not None:
                self._swept += abs(wrap_pi(angle - self._angle))
            self._angle = angle
            if self._since is None:
                self._since = st.t
        if self.kind == "turns":
            goal = self._swept >= 2 * math.pi * self.amount
        elif self.kind == "time":
            goal = self._since is not None and st.t - self._since >= self.amount
        elif self.kind == "to_alt":
            goal = abs(st.altitude - (-c[2])) < 2.0
        if goal and self._goal_swept is None:  # the goal is met once (ArduPlane's condition_value)
            self._goal_swept = self._swept
        done = self._goal_swept is not None and self._lined_up(st)
        return NavOutput(path=self.orbit, altitude=-c[2], airspeed=self.airspeed, done=done,
                         target=c, status=f"loiter {self.kind}")

    def _lined_up(self, st: NavState) -> bool:
        toward = self.exit_toward
        if toward is None or _dist2(self.orbit.center, toward) < EXIT_NEAR_RADII * self.orbit.radius:
            return True
        circles = math.floor((self._swept - self._goal_swept) / (2 * math.pi))
        bearing = math.atan2(toward[1] - st.pos[1], toward[0] - st.pos[0])
        return abs(wrap_pi(bearing - st.course)) <= EXIT_HEADING_RAD * (1 + circles)


THROWN_AFTER_S = 0.2  # off the ground this long before the motor runs up, when not moving fast
CLIMB_DONE_M = 2.0    # a takeoff's (or a go-around's) climb is done this close below its altitude


# ArduPlane's do_takeoff: a NAV_TAKEOFF whose param1 (minimum pitch) is 0 or less climbs at 4 deg or more.
TAKEOFF_PITCH_MIN_DEFAULT = math.radians(4.0)


def takeoff_pitch_min(item: MissionItem) -> float:
    """The minimum climb pitch a NAV_TAKEOFF asks for (param1, deg), as ArduPlane reads it."""
    return math.radians(item.param1) if item.param1 > 0 else TAKEOFF_PITCH_MIN_DEFAULT


class TakeoffTask(Task):
    """Hand launch: ask for the throw with the motor still (it would slide the wing along the
    ground, and it protects the thrower's hand), run it up once flying, climb wings level at full
    throttle to the target altitude, pitching for airspeed above `pitch_min` as ArduPlane's TECS
    does in its takeoff stage (control.stability.takeoff_pitch)."""
    name = "takeoff"

    def __init__(self, params: Params, altitude: float, heading: float, pitch_min: float) -> None:
        self.altitude = altitude
        self.heading = heading
        self.pitch_min = pitch_min
        self.throttle = params.si("TKOFF_THR_MAX")
        self._airborne = False
        self._off_ground_since: float | None = None

    def update(self, st: NavState) -> NavOutput:
        if not self._airborne:
            # Thrown: moving over the ground (airspeed alone could be the wind), or off the ground
            # for a while (into a headwind the ground speed stays low; a noisy baro's single
            # sample above the threshold is not a throw).
            if on_ground(st):
                self._off_ground_since = None
            elif self._off_ground_since is None:
                self._off_ground_since = st.t
            held_up = (self._off_ground_since is not None
                       and st.t - self._off_ground_since >= THROWN_AFTER_S - 1e-6)  # (sample times)
            if held_up or st.groundspeed > 4.0:
                self._airborne = True
                self.on_airborne(st)
            else:
                return NavOutput(roll=0.0, climb_pitch_min=self.pitch_min, throttle=0.0, launch=True,
                                 altitude=self.altitude, status="takeoff: waiting for the launch")
        done = st.altitude >= self.altitude - CLIMB_DONE_M
        return NavOutput(roll=0.0, climb_pitch_min=self.pitch_min, throttle=self.throttle,
                         altitude=self.altitude, done=done, status="takeoff: climbing")

    def on_airborne(self, st: NavState) -> None:
        """The throw has happened: the motor runs up from here."""


TKOFF_DIST_M = 200.0  # ArduPlane's TKOFF_DIST default: TAKEOFF mode loiters this far ahead


class TakeoffModeTask(TakeoffTask):
    """TAKEOFF mode, as ArduPlane's mode_takeoff: the hand launch and the climb to the altitude,
    then a loiter at WP_LOITER_RAD about the point TKOFF_DIST_M ahead of where the climb began, at
    that altitude (the climb also ends that far out). Entered already flying: loiter where it is
    when above the altitude, else climb to it on the way to the point ahead."""
    name = "takeoff mode"

    def __init__(self, params: Params, altitude: float, st: NavState) -> None:
        super().__init__(params, altitude, st.yaw, params.si("TKOFF_LVL_PITCH"))  # as mode_takeoff
        self.params = params
        self._start: Vec3 | None = None
        self._course = st.course
        self.then: Task | None = None  # the loiter the takeoff ends in
        if not on_ground(st) and st.groundspeed > 3.0:
            if st.altitude >= altitude:
                self.say("Above TKOFF alt - loitering")
                self.then = LoiterTask(st.pos, params["WP_LOITER_RAD"], 1)
            else:
                self.say("Climbing to TKOFF alt then loitering")
                self.then = GotoTask(params, st.pos, self._ahead(st.pos, st.course), params["WP_LOITER_RAD"])

    def _ahead(self, start: Vec3, course: float) -> Vec3:
        return (start[0] + TKOFF_DIST_M * math.cos(course), start[1] + TKOFF_DIST_M * math.sin(course),
                -self.altitude)

    def on_airborne(self, st: NavState) -> None:
        self._start, self._course = st.pos, st.course
        self.say(f"Takeoff to {self.altitude:.0f}m for {TKOFF_DIST_M:.1f}m heading "
                 f"{math.degrees(st.course) % 360.0:.1f} deg")

    def update(self, st: NavState) -> NavOutput:
        if self.then is not None:
            return self.then.update(st)
        out = super().update(st)
        far = self._start is not None and _dist2(st.pos, self._start) >= TKOFF_DIST_M
        if out.done or far:
            self.then = GotoTask(self.params, st.pos, self._ahead(self._start or st.pos, self._course),
                                 self.params["WP_LOITER_RAD"])
        out.done = False  # a mode never completes
        return out


# ArduPlane's do_land: without an abort altitude on the item or a takeoff before it, a go-around
# climbs to 30 m; without a takeoff pitch, it climbs at 10 deg or more.
ABORT_ALT_DEFAULT_M = 30.0
ABORT_PITCH_MIN_DEFAULT = math.radians(10.0)


class AbortLandingTask(Task):
    """A go-around (MAV_CMD_DO_GO_AROUND during a landing), as ArduPlane's ABORT_LANDING stage:
    hold the approach's course, climb at full throttle pitching for airspeed (as the takeoff
    climb) to `altitude`; done there, when the mission runner restarts the landing sequence."""
    name = "abort landing"

    def __init__(self, params: Params, st: NavState, course: float, altitude: float, pitch_min: float) -> None:
        self.altitude = altitude
        self.pitch_min = pitch_min
        self.throttle = params.si("TKOFF_THR_MAX")
        self.line = Line(st.pos, (math.cos(course), math.sin(course), 0.0))

    def update(self, st: NavState) -> NavOutput:
        return NavOutput(path=self.line, altitude=self.altitude, climb_pitch_min=self.pitch_min,
                         throttle=self.throttle, done=st.altitude >= self.altitude - CLIMB_DONE_M,
                         status="land: aborted, climbing")


# A LAND item whose previous position is closer than this has no approach leg to line up on: the
# landing then approaches from due south, wherever the aircraft is (a pre-flight check refuses it).
MIN_APPROACH_M = 30.0


TOUCHDOWN_BAND_M = 1.5      # a flare this near the field (an estimated height's error) ...
TOUCHDOWN_SINK_MPS = 0.2    # ... not sinking faster than this for a second is on the ground


class LandTask(Task):
    """Approach along the line from `start` to the touchdown point on the glide slope; below
    LAND_FLARE_ALT above the touchdown point once on the approach (lined up: course within 20 deg
    of the line, or past half of it), or once past the point (AP_Landing_Slope's stages; no
    rangefinder),
    the flare sinks at TECS_LAND_SINK at the approach speed (a pitch-up flare with the motor off
    would stall this wing: its trimmed stall speed is within 15 % of the approach speed), on down
    to the ground when the touchdown point is above it (ArduPlane's flare keeps sinking below the
    land point's altitude: its item altitude is where the flare is aimed, not the ground); the
    motor stops just above the ground, and touchdown is reported at rest. `field` is the ground's
    height under the touchdown point (m above home, or in the terrain's frame). Says ArduPlane's
    landing words: the glide slope once lined up, and the flare."""
    name = "land"

    def __init__(self, params: Params, start: Vec3, touchdown: Vec3, field: float = 0.0) -> None:
        self.field = field
        self.glide_deg = params["LAND_GLIDE_DEG"]
        self.glide = math.tan(params.si("LAND_GLIDE_DEG"))
        dist = _dist2(start, touchdown)
        if dist < MIN_APPROACH_M:  # no usable previous leg: approach from due south
            start, dist = (touchdown[0] - 1.0, touchdown[1], start[2]), 1.0
        # The approach must be long enough to glide down from the start's height: if it is not,
        # fly out along the approach's extension first, descending, then turn back onto final.
        need = (touchdown[2] - start[2]) / self.glide + 50.0
        un, ue = (touchdown[0] - start[0]) / dist, (touchdown[1] - start[1]) / dist
        self.outbound = None
        if dist < need:
            gate = (touchdown[0] - un * need, touchdown[1] - ue * need, start[2])
            self.outbound = WaypointTask(params, start, gate, None, None)
            self.outbound.manager = RadiusSwitchManager([start, gate], params["WP_RADIUS"])
            start = gate
        self.touchdown = touchdown
        self.line = Line(start, (touchdown[0] - start[0], touchdown[1] - start[1], 0.0))
        self.flare_alt = params["LAND_FLARE_ALT"]
        self.flare_sink = params["TECS_LAND_SINK"]
        self.pitch_min = params.si("LAND_PITCH_DEG")
        self._still_since: float | None = None   # near the field and not sinking since
        self.airspeed = land_airspeed(params)
        self.start_alt = -start[2]
        self._flare_start: tuple[float, float] | None = None  # (time, height)
        self._ground_since: float | None = None
        self._on_final = False
        self._approach = False  # AP_Landing_Slope's SLOPE_STAGE_APPROACH: lined up, the flare may come
        self._length = max(1.0, _dist2(start, touchdown))

    def update(self, st: NavState) -> NavOutput:
        if self.outbound is not None:
            out = self.outbound.update(st)
            if not out.done:
                out.status = "land: flying out to the approach"
                return out
            self.outbound = None
        if not self._on_final:
            self._on_final = True
            self.say(f"Landing glide slope {self.glide_deg:.1f} degrees")
        ground = -self.touchdown[2]
        height = st.altitude - ground
        qn, qe, _ = self.line.direction
        # distance still to go along the approach direction (negative past the touchdown point)
        to_go = (self.touchdown[0] - st.pos[0]) * qn + (self.touchdown[1] - st.pos[1]) * qe
        slope_alt = ground + max(0.0, to_go) * self.glide
        alt = min(self.start_alt, slope_alt) if to_go > 0 else ground
        if not self._approach:  # lined up as the approach speed is (20 deg: a gusty crosswind's course wanders)
            self._approach = (abs(wrap_pi(st.course - self.line.course_rad)) < math.radians(20.0)
                              or to_go < 0.5 * self._length)
        if self._flare_start is None and ((self._approach and height < self.flare_alt) or to_go <= 0.0):
            self._flare_start = (st.t, height)
            self.say(f"Flare {height:.1f}m sink={-st.climb_rate:.2f} speed={st.groundspeed:.1f} "
                     f"dist={_dist2(st.pos, self.touchdown):.1f}")
        landed = False
        if at_rest(st):
            if self._ground_since is None:
                self._ground_since = st.t
            landed = st.t - self._ground_since > 1.0
        else:
            self._ground_since = None
        # Half the wind speed on top of the approach speed (the usual gust margin, at most 4 m/s):
        # a gust that halves the headwind must not leave the wing at its stall speed.
        airspeed = self.airspeed + min(4.0, 0.5 * math.hypot(st.wind[0], st.wind[1]))
        if self._flare_start is not None:
            t0, h0 = self._flare_start
            # sinking on until 1 m below the ground: the ground contact ends it
            above_field = st.altitude - self.field
            target = ground + max(self.field - ground - 1.0, h0 - self.flare_sink * (st.t - t0))
            # The sink is held by pitch, never below LAND_PITCH_DEG (ArduPlane's), so an estimate
            # a metre high on the ground (the EKF's baro height) does not push the nose into it;
            # the motor runs until the field is reached: by height, or, near it, by no longer
            # sinking for a second although the target sinks on (on the ground, whatever the
            # estimate's height says).
            if above_field >= TOUCHDOWN_BAND_M or abs(st.climb_rate) >= TOUCHDOWN_SINK_MPS:
                self._still_since = None
            elif self._still_since is None:
                self._still_since = st.t
            motor_off = (above_field < 0.3 or on_ground(st)
                         or (self._still_since is not None and st.t - self._still_since >= 1.0))
            # A landing never completes (ArduPlane's NAV_LAND never verifies): touchdown is reported
            # and the vehicle disarms after LAND_DISARMDELAY.
            return NavOutput(path=self.line, altitude=target, airspeed=airspeed,
                             throttle=0.0 if motor_off else None, pitch_min=self.pitch_min, landed=landed,
                             target=self.touchdown, status="land: flare")
        # Slow to the approach speed only once lined up: turning at it would stall the wing.
        lined_up = abs(wrap_pi(st.course - self.line.course_rad)) < math.radians(20.0)
        return NavOutput(path=self.line, altitude=alt, airspeed=airspeed if lined_up else None,
                         target=self.touchdown, status="land: approach")


class GotoTask(Task):
    """Fly straight to a point at an altitude, then orbit it (RTL, GUIDED)."""
    name = "goto"

    def __init__(self, params: Params, start: Vec3, point: Vec3, radius: float, airspeed: float | None = None):
        self.point = point
        self.target = point
        self.airspeed = airspeed
        self.leg = WaypointTask(params, start, point, None, airspeed) if _dist2(start, point) > radius else None
        self.loiter = LoiterTask(point, radius, 1, "unlim", airspeed=airspeed)

    def update(self, st: NavState) -> NavOutput:
        if self.leg is not None:
            out = self.leg.update(st)
            if not out.done and _dist2(st.pos, self.point) > self.loiter.orbit.radius:
                out.altitude = -self.point[2]
                return out
            self.leg = None
        return self.loiter.update(st)


class ContinueAndChangeAltTask(Task):
    """NAV_CONTINUE_AND_CHANGE_ALT: hold the course flown and climb or descend to the altitude;
    done at it (mode 1: at or above, 2: at or below, else within 5 m), as ArduPlane's
    verify_continue_and_change_alt. No glide slope: the altitude is the target at once."""
    name = "continue"
    AHEAD_M = 300.0  # the telemetry's target point, as ArduPlane keeps its waypoint ahead

    def __init__(self, start: Vec3, course: float, altitude: float, mode: int) -> None:
        self.line = Line(start, (math.cos(course), math.sin(course), 0.0))
        self.altitude, self.mode = altitude, mode

    def update(self, st: NavState) -> NavOutput:
        alt = st.altitude
        done = (alt >= self.altitude if self.mode == 1 else alt <= self.altitude if self.mode == 2
                else abs(alt - self.altitude) <= 5.0)
        qn, qe, _ = self.line.direction
        ahead = (st.pos[0] + qn * self.AHEAD_M, st.pos[1] + qe * self.AHEAD_M, -self.altitude)
        return NavOutput(path=self.line, altitude=self.altitude, done=done, target=ahead,
                         status="continue and change altitude")


class AltitudeWaitTask(Task):
    """NAV_ALTITUDE_WAIT (a balloon launch's): motor off, wings level, until above the altitude
    ("Reached altitude") or sinking faster than the descent rate ("Reached descent rate 3.2 m/s").
    ArduPlane sets the surfaces to trim; this vehicle holds wings level and zero pitch."""
    name = "altitude wait"

    def __init__(self, altitude: float, descent_rate: float) -> None:
        self.altitude, self.descent_rate = altitude, descent_rate

    def update(self, st: NavState) -> NavOutput:
        sink = -st.climb_rate
        done = False
        if st.altitude > self.altitude:
            self.say("Reached altitude")
            done = True
        elif self.descent_rate > 0 and sink > self.descent_rate:
            self.say(f"Reached descent rate {sink:.1f} m/s")
            done = True
        return NavOutput(roll=0.0, pitch=0.0, throttle=0.0, altitude=self.altitude, done=done,
                         status="altitude wait")


# --- missions ------------------------------------------------------------------------------

LOITER_COMMANDS = frozenset({C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS, C.MAV_CMD_NAV_LOITER_TIME,
                             C.MAV_CMD_NAV_LOITER_TO_ALT})
CONDITION_COMMANDS = frozenset({C.MAV_CMD_CONDITION_DELAY, C.MAV_CMD_CONDITION_DISTANCE})
JUMP_COMMANDS = frozenset({C.MAV_CMD_DO_JUMP, C.MAV_CMD_DO_JUMP_TAG})
# NAV items ArduPlane cannot start on a plane without VTOL motors, an external guidance computer
# or scripting: AP_Mission says "Mission: N <type>" and goes on to the next item at once.
SKIPPED_NAV = frozenset({C.MAV_CMD_NAV_GUIDED_ENABLE, C.MAV_CMD_NAV_VTOL_TAKEOFF, C.MAV_CMD_NAV_VTOL_LAND,
                         C.MAV_CMD_NAV_PAYLOAD_PLACE, C.MAV_CMD_NAV_SET_YAW_SPEED, C.MAV_CMD_NAV_ATTITUDE_TIME})
# DO items AP_Mission runs itself: done at once and silently, no MISSION_ITEM_REACHED. The servo,
# relay, camera and gimbal-manager ones (payload.PAYLOAD_COMMANDS) act: the vehicle runs them
# (autopilot/payload.py) as a ("payload", item) action. This vehicle has no gripper, sprayer,
# parachute, video or script to drive: those are passed over as ArduPlane passes over what it has
# not got (their verify completes them), DO_GRIPPER saying AP_Mission's words.
LIBRARY_DO = frozenset({
    C.MAV_CMD_DO_SET_RELAY, C.MAV_CMD_DO_REPEAT_RELAY, C.MAV_CMD_DO_SET_SERVO, C.MAV_CMD_DO_REPEAT_SERVO,
    C.MAV_CMD_DO_DIGICAM_CONFIGURE, C.MAV_CMD_DO_DIGICAM_CONTROL, C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
    C.MAV_CMD_DO_PARACHUTE, C.MAV_CMD_DO_GRIPPER, C.MAV_CMD_DO_SPRAYER, C.MAV_CMD_DO_SEND_SCRIPT_MESSAGE,
    C.MAV_CMD_DO_AUX_FUNCTION, C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, C.MAV_CMD_IMAGE_START_CAPTURE,
    C.MAV_CMD_IMAGE_STOP_CAPTURE, C.MAV_CMD_VIDEO_START_CAPTURE, C.MAV_CMD_VIDEO_STOP_CAPTURE,
    C.MAV_CMD_SET_CAMERA_ZOOM, C.MAV_CMD_SET_CAMERA_FOCUS, C.MAV_CMD_JUMP_TAG, C.MAV_CMD_DO_SET_RESUME_REPEAT_DIST})
# DO items ArduPlane cannot start: "Skipping invalid cmd #<MAV_CMD>" (the command's id), and on.
SKIPPED_DO = frozenset({C.MAV_CMD_CONDITION_YAW, C.MAV_CMD_DO_SET_REVERSE, C.MAV_CMD_DO_GUIDED_LIMITS,
                        C.MAV_CMD_DO_GO_AROUND, C.MAV_CMD_DO_WINCH, C.MAV_CMD_DO_PAUSE_CONTINUE})
# The others ArduPlane starts and completes at once (DO_CHANGE_SPEED, DO_SET_HOME, DO_LAND_START,
# DO_FENCE_ENABLE, DO_INVERTED_FLIGHT, DO_AUTOTUNE_ENABLE, the ROI and DO_MOUNT_CONTROL items: a
# ("payload", item) action for the gimbal, autopilot/mount.py, which does nothing without one,
# DO_VTOL_TRANSITION, DO_ENGINE_CONTROL); the ones with nothing to act on here are passed over.
# ArduPilot's search for the next NAV item gives up after this many jumps (a loop with nothing to
# fly): the mission then completes.
MAX_JUMPS_PER_SEARCH = 64
# The most terrain look-ups a lookahead makes (it looks every TERRAIN_SPACING, or further apart).
LOOKAHEAD_STEPS = 100
# DO_GRIPPER's action (param2: GRIPPER_ACTIONS) and what AP_Mission says for it.
GRIPPER_WORDS = {float(C.GRIPPER_ACTION_RELEASE): "Gripper Released", float(C.GRIPPER_ACTION_GRAB): "Gripper Grabbed"}
# Plane::exit_mission_callback's words as AUTO's mission ends and RTL takes over.
MISSION_COMPLETE_TEXT = "Mission complete, changing mode to RTL"
_LOITER_DONE_TEXT = {"turns": "Loiter orbits complete", "time": "Loiter time complete",
                     "to_alt": "Loiter to alt complete"}


@dataclass
class MissionEvents:
    """What one mission update did. `actions` are in the order the items asked for them, so the
    vehicle's words interleave with the mission's as ArduPlane's do: ("say", severity, text),
    ("speed", speed type, m/s, throttle %) for DO_CHANGE_SPEED, ("home", Home) for DO_SET_HOME,
    ("fence", 0 disable | 1 enable | 2 disable the floor) for DO_FENCE_ENABLE, ("payload", item)
    for a servo, relay, camera, ROI or mount item (autopilot/payload.py)."""
    reached: list[int] = field(default_factory=list)   # seq of items completed (MISSION_ITEM_REACHED)
    current_changed: bool = False
    actions: list[tuple] = field(default_factory=list)
    finished: bool = False                             # no NAV item left: the mission is complete
    landed: bool = False                               # touchdown at a LAND item
    rtl: bool = False                                  # a NAV_RETURN_TO_LAUNCH item: hand over to RTL

    def say(self, text: str, severity: int = INFO) -> None:
        self.actions.append(("say", severity, text))

    @property
    def messages(self) -> list[tuple[int, str]]:
        """The STATUSTEXTs among the actions, (severity, text)."""
        return [(a[1], a[2]) for a in self.actions if a[0] == "say"]


# (lat deg, lon deg) -> the terrain's height there, m AMSL; None where there is no terrain data.
TerrainLookup = Callable[[float, float], "float | None"]


class MissionRunner:
    """AP_Mission's walk through a stored mission. `announce` = False for a mission the vehicle
    made up itself (a failsafe's landing at home): its seqs are not the user's. `terrain`: the
    vehicle's terrain data, for the terrain frame (None: none, level ground at home's altitude).

    An item in the terrain frame is flown as ArduPlane follows terrain (set_target_altitude_location,
    relative_target_altitude_cm): while there is data under the aircraft its task sees the
    aircraft's height above the terrain under it, and the altitude it asks for gets that terrain's
    rise above home's back; where the item is (its target) is read under the item."""

    def __init__(self, params: Params, items: tuple[MissionItem, ...], home: Home, announce: bool = True,
                 terrain: TerrainLookup | None = None) -> None:
        self.params = params
        self.items = items
        self.home = home
        self.announce = announce
        self.terrain = terrain
        self._terrain_home: tuple[Home, float | None] | None = None  # (home, terrain there)
        self._follow = False               # the current task follows the terrain
        self._rise_here = 0.0              # the terrain's rise under the aircraft, last known
        self.current = 1 if len(items) > 1 else 0
        self.task: Task | None = None
        self.handed_over = False           # at a NAV_RETURN_TO_LAUNCH: RTL mode flies it
        self._jump_runs: dict[int, int] = {}   # DO_JUMP seq -> times jumped
        self._condition: tuple[str, float, float, int] | None = None  # (kind, value, start, seq)
        self._pending_do: list[int] = []
        self._landed = False
        self._takeoff: tuple[float, float] | None = None  # the last NAV_TAKEOFF: (altitude, pitch min)
        self._said_later: list[tuple[int, str]] = []  # said outside a step: passed on at the next
        self.finished = len(items) <= 1
        self._last_pos: Vec3 | None = None
        self._last_leg: tuple[Vec3, Vec3] | None = None  # the last waypoint leg flown (start, end)
        # where and on what course the last leg ended, and whether that place is just where the
        # aircraft was (a takeoff's end) rather than a waypoint
        self._arrival: tuple[Vec3, float, bool] | None = None
        self.resume_repeat_dist = 0.0      # DO_SET_RESUME_REPEAT_DIST, m (kept; resuming does not rewind)
        self.last_tag: int | None = None   # the last JUMP_TAG met

    # --- helpers ---
    def _pos(self, item: MissionItem, st: NavState) -> Vec3:
        """Where a location item is; latitude and longitude 0 mean "here" (as QGC sends takeoff
        and land, and as ArduPilot's Location::sanitize reads them), at the item's altitude. Under
        terrain following, in the terrain's frame (its down is the item's below the terrain)."""
        here = not item.placed
        if holds_altitude(item):
            return self._to_terrain(st.pos) if self._follow else st.pos   # Plane::set_next_WP: "here", as high
        if self._follow and item.frame == C.MAV_FRAME_GLOBAL_TERRAIN_ALT:
            n, e, _ = (st.pos if here else item.position_ned(self.home))
            return (n, e, -item.alt_m)
        rise = 0.0
        if item.frame == C.MAV_FRAME_GLOBAL_TERRAIN_ALT:
            r = self._rise(*st.pos[:2]) if here else self._rise_at(item.lat_deg, item.lon_deg)
            rise = r if r is not None else 0.0
        if here:
            return (st.pos[0], st.pos[1], -item.height_above(self.home, rise))
        p = item.position_ned(self.home, rise)
        return self._to_terrain(p) if self._follow else p

    def _altitude(self, item: MissionItem, st: NavState) -> float:
        """An item's altitude where the aircraft is: above home, or under terrain following
        above the terrain."""
        if item.frame != C.MAV_FRAME_GLOBAL_TERRAIN_ALT:
            return item.height_above(self.home)
        if self._follow:
            return item.alt_m
        r = self._rise(*st.pos[:2])
        return item.height_above(self.home, r if r is not None else 0.0)

    # --- the terrain ---
    def _terrain_at_home(self) -> float | None:
        if self.terrain is None:
            return None
        if self._terrain_home is None or self._terrain_home[0] != self.home or self._terrain_home[1] is None:
            # (asked again while there is none: terrain asked of a ground station arrives later)
            self._terrain_home = (self.home, self.terrain(self.home.lat_deg, self.home.lon_deg))
        return self._terrain_home[1]

    def _rise_at(self, lat: float, lon: float) -> float | None:
        """How far the terrain at (lat, lon) is above the terrain at home (AP_Terrain's
        height_relative_home_equivalent), None without data at either."""
        base = self._terrain_at_home()
        if base is None:
            return None
        h = self.terrain(lat, lon)
        return None if h is None else h - base

    def _rise(self, north: float, east: float) -> float | None:
        if self._terrain_at_home() is None:
            return None
        lat, lon, _ = ned_to_geodetic(self.home, north, east, 0.0)
        return self._rise_at(lat, lon)

    def _to_terrain(self, p: Vec3) -> Vec3:
        """A point about home into the terrain's frame: its down below the terrain under it."""
        r = self._rise(p[0], p[1])
        return (p[0], p[1], p[2] + (self._rise_here if r is None else r))

    def _from_terrain(self, p: Vec3) -> Vec3:
        r = self._rise(p[0], p[1])
        return (p[0], p[1], p[2] - (self._rise_here if r is None else r))

    def _say(self, ev: MissionEvents, text: str, severity: int = INFO) -> None:
        ev.say(text, severity)

    def _announce(self, item: MissionItem, ev: MissionEvents) -> None:
        """AP_Mission's line as each item starts (before the vehicle decides what to do with it)."""
        if self.announce:
            self._say(ev, f"Mission: {item.seq} {mission_type_name(item.command)}")

    def _jumps_now(self, item: MissionItem) -> bool:
        """Whether this DO_JUMP is taken when next met (without counting it)."""
        repeats = int(item.param2)
        return repeats == -1 or self._jump_runs.get(item.seq, 0) < repeats

    def _next_nav(self, seq: int, budget: int = 16) -> MissionItem | None:
        """The NAV item flown after `seq` (following DO_JUMPs without consuming them)."""
        k = seq + 1
        while k < len(self.items) and budget > 0:
            it = self.items[k]
            if it.command in NAV_COMMANDS:
                return it
            if it.command in JUMP_COMMANDS and self._jumps_now(it):
                k = int(it.param1) if it.command == C.MAV_CMD_DO_JUMP else self._tag_index(int(it.param1))
                if not 0 < k < len(self.items):
                    return None  # a jump to nowhere: the mission ends there
            else:
                k += 1
            budget -= 1
        return None

    def set_current(self, seq: int, st: NavState | None = None) -> None:
        self.current = max(1, min(seq, len(self.items) - 1))
        self.resume()
        self.finished = False
        self._condition = None
        self._pending_do = []

    def resume(self) -> None:
        """Fly the current item afresh (AUTO entered again)."""
        self.task = None
        self._arrival = None  # from wherever the aircraft is now: no turn-on at the last waypoint
        self.handed_over = False
        self._landed = False

    def _nearest(self, command: int, st: NavState | None, unplaced_at_next_nav: bool) -> int | None:
        """AP_Mission's search for the item of `command` nearest the aircraft (the first, without
        a state). An item without a position counts at its next NAV item's when
        `unplaced_at_next_nav` (DO_LAND_START), else at lat/lon 0, far from anywhere (DO_GO_AROUND)."""
        best, best_d = None, math.inf
        for it in self.items[1:]:
            if it.command != command:
                continue
            if st is None:
                return it.seq
            at = it if it.placed or not unplaced_at_next_nav else self._next_nav(it.seq)
            if at is None:
                continue
            d = _dist2(self._pos(at, st), st.pos) if at.placed else 1e12
            if d < best_d:
                best, best_d = it.seq, d
        return best

    def landing_sequence_start(self, st: NavState | None) -> int | None:
        """AP_Mission::get_landing_sequence_start: the nearest DO_LAND_START."""
        return self._nearest(mavlink.MAV_CMD_DO_LAND_START, st, unplaced_at_next_nav=True)

    def jump_to_land_start(self, st: NavState | None = None) -> bool:
        seq = self.landing_sequence_start(st)
        if seq is None:
            return False
        self.set_current(seq)
        return True

    def go_around(self, st: NavState, climb_to_m: float = 0.0) -> tuple[bool, str]:
        """MAV_CMD_DO_GO_AROUND as ArduPlane's trigger_land_abort: only while a NAV_LAND is flown
        (a mode other than AUTO is refused by the vehicle); the climb goes to param1 (m above home)
        when given, else the LAND item's abort altitude (its param1), else the last takeoff's,
        else 30 m. Says "Landing aborted, climbing to 40m". A DO_GO_AROUND item in the mission is a
        planned abort: the nearest is flown from instead ("Landing abort sequence start")."""
        item = self.items[self.current] if self.current < len(self.items) else None
        started = isinstance(self.task, LandTask)
        if not (started or (self.task is None and item is not None and item.command == C.MAV_CMD_NAV_LAND)):
            return False, "not landing"
        if not started and self.announce:  # AP_Mission had started it, and said so
            self._said_later.append((INFO, f"Mission: {item.seq} {mission_type_name(item.command)}"))
        # A planned abort first (AP_Mission::jump_to_abort_landing_sequence): the nearest
        # DO_GO_AROUND item, its mission flown from there; else the climb straight ahead.
        abort = self._nearest(C.MAV_CMD_DO_GO_AROUND, st, unplaced_at_next_nav=False)
        if abort is not None:
            self.set_current(abort)
            self._said_later.append((INFO, "Landing abort sequence start"))
            return True, "abort sequence"
        self._said_later.append((WARNING, "Unable to start find a landing abort sequence"))  # (ArduPilot's words)
        if started:
            course = self.task.line.course_rad
        else:
            # the LAND is the current item but not started yet (it starts at the next step):
            # ArduPlane's heading hold is the approach's course, the last target to the land point
            frm, to = self._last_pos or st.pos, self._pos(item, st)
            course = math.atan2(to[1] - frm[1], to[0] - frm[0])
        alt = (climb_to_m if math.isfinite(climb_to_m) and climb_to_m > 0 else
               item.param1 if item.param1 > 0 else self._takeoff[0] if self._takeoff else ABORT_ALT_DEFAULT_M)
        pitch = self._takeoff[1] if self._takeoff else ABORT_PITCH_MIN_DEFAULT
        self.task = AbortLandingTask(self.params, st, course, alt, pitch)
        self._said_later.append((NOTICE, f"Landing aborted, climbing to {int(alt)}m"))
        self._follow = False
        return True, "go around"

    def _restart_landing(self, st: NavState, ev: MissionEvents) -> None:
        """At the abort altitude, as AP_Landing::restart_landing_sequence: a NAV_CONTINUE_AND_
        CHANGE_ALT right after the LAND, else the mission's DO_LAND_START, else the NAV item with a
        position before the LAND (the top of the approach); else the LAND is left behind."""
        here, nxt = self.current, self.items[self.current + 1] if self.current + 1 < len(self.items) else None
        land_start = self.landing_sequence_start(st)
        before = next((it.seq for it in reversed(self.items[1:here]) if it.command in NAV_COMMANDS
                       and it.placed), None)
        if (nxt is not None and nxt.command == C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT and nxt.param1 in (0, 1)):
            self._say(ev, f"Restarted landing sequence. Climbing to {int(nxt.alt_m)}m", NOTICE)
            target = here + 1
        elif land_start is not None:
            self._say(ev, f"Restarted landing via DO_LAND_START: {land_start}", NOTICE)
            target = land_start
        elif before is not None:
            self._say(ev, f"Restarted landing sequence at waypoint {before}", NOTICE)
            target = before
        else:
            self._say(ev, "Unable to restart landing sequence", WARNING)
            target = here + 1
        self.set_current(target)
        self._last_pos = None
        ev.current_changed = True

    # --- stepping ---
    def update(self, st: NavState) -> tuple[NavOutput, MissionEvents]:
        ev = MissionEvents()
        for severity, text in self._said_later:
            ev.say(text, severity)
        self._said_later.clear()
        self._run_pending(st, ev)
        if self.task is None and not self.finished and not self.handed_over:
            self._walk_to_nav(st, ev)
        if self.task is None:
            return NavOutput(path=None, altitude=st.altitude, status="mission finished"), ev
        out = self._follow_terrain(st) if self._follow else self.task.update(st)
        for severity, text in self.task.drain_said():
            ev.say(text, severity)
        if out.landed and not self._landed:
            # ArduPlane never reports a landing reached (it disarms); this vehicle reports the LAND
            # item reached at touchdown, as `uav-gcs soak`, the in-process harness and the Monte
            # Carlo count a mission's items.
            self._landed = True
            ev.landed = True
            ev.reached.append(self.current)
        if out.done and isinstance(self.task, AbortLandingTask):
            self._restart_landing(st, ev)
        elif out.done:
            self._complete_nav(st, out, ev)
        return out, ev

    def _follow_terrain(self, st: NavState) -> NavOutput:
        """The task flown in the terrain's frame; its altitude and target back about home."""
        r = self._rise(*st.pos[:2])
        if r is not None:
            self._rise_here = r  # (off the data, the last rise known: AP_Terrain extrapolates too)
        n, e, d = st.pos
        out = self.task.update(st._replace(pos=(n, e, d + self._rise_here)))
        return dataclasses.replace(
            out, altitude=None if out.altitude is None else out.altitude + self._rise_here + self._lookahead(st, out),
            target=None if out.target is None else self._from_terrain(out.target))

    def _lookahead(self, st: NavState, out: NavOutput) -> float:
        """Plane::lookahead_adjustment with AP_Terrain::lookahead: how much higher to fly now to
        clear the terrain rising ahead, toward the target and at most TERRAIN_LOOKAHD, climbing at
        half TECS_CLMB_MAX over the ground; none once on a loiter's circle (reached_loiter_target),
        less by what is left to descend to the target (m, 0..1000). *Differs*: ArduPlane takes off
        the leg's whole descent (target_altitude.offset_cm) however far along it the aircraft is;
        here what is left of it, and at most LOOKAHEAD_STEPS looks (TERRAIN_SPACING 1 would be 2000)."""
        if out.target is None or out.altitude is None:
            return 0.0
        n, e, _ = st.pos
        if (isinstance(out.path, Orbit) and _dist2(out.path.center, out.target) < 1.0
                and _dist2(st.pos, out.path.center) < 2.0 * out.path.radius):
            return 0.0
        dn, de = out.target[0] - n, out.target[1] - e
        to_target = math.hypot(dn, de)
        distance = min(to_target, self.params["TERRAIN_LOOKAHD"])
        speed = math.hypot(st.vel[0], st.vel[1])
        base = self._rise(n, e) if distance > 0.0 and speed >= 1.0 else None
        if base is None:
            return 0.0
        spacing = max(self.params["TERRAIN_SPACING"], distance / LOOKAHEAD_STEPS)
        ratio = 0.5 * self.params["TECS_CLMB_MAX"] / speed
        un, ue = dn / to_target, de / to_target
        rise, k = 0.0, 1
        while (k - 1) * spacing < distance:     # (AP_Terrain: steps of the grid spacing)
            r = self._rise(n + un * k * spacing, e + ue * k * spacing)
            if r is not None:
                rise = max(rise, r - base - ratio * k * spacing)
            k += 1
        rise += min(0.0, -out.target[2] - out.altitude)   # heading down to the target: less to climb
        return max(0.0, min(1000.0, rise))

    def _walk_to_nav(self, st: NavState, ev: MissionEvents) -> None:
        """From the current item: start DO items and take jumps up to the next NAV item, and start
        it; with none left, the mission is complete."""
        jumps = 0
        while self.current < len(self.items):
            item = self.items[self.current]
            if item.command in JUMP_COMMANDS:
                jumps += 1
                target = self._jump_target(item, ev)
                if target == 0 or jumps > MAX_JUMPS_PER_SEARCH:
                    break
                self.current = target if target is not None else self.current + 1
                continue
            if item.command in NAV_COMMANDS:
                ev.current_changed = True
                if self._start_nav(item, st, ev):
                    return
            elif self._condition is not None:
                self._pending_do.append(item.seq)  # held behind the condition
            else:
                self._run_do(item, st, ev)
            self.current += 1
        self.finished = True
        ev.finished = True

    def _jump_target(self, item: MissionItem, ev: MissionEvents) -> int | None:
        """Where a DO_JUMP (or DO_JUMP_TAG, to its JUMP_TAG) goes: its target seq, None to go on
        past it, 0 when its target is not in the mission (AP_Mission then ends the mission). A
        counted jump says "Mission: 5 Jump 1/2" as it is taken; a forever jump says nothing."""
        target = int(item.param1) if item.command == C.MAV_CMD_DO_JUMP else self._tag_index(int(item.param1))
        if not 0 < target < len(self.items):
            return 0
        repeats = int(item.param2)
        if repeats == -1:
            return target
        runs = self._jump_runs.get(item.seq, 0)
        if runs >= repeats:
            return None
        self._jump_runs[item.seq] = runs + 1
        if self.announce:
            self._say(ev, f"Mission: {item.seq} Jump {runs + 1}/{repeats}")
        return target

    def _tag_index(self, tag: int) -> int:
        """The first JUMP_TAG carrying `tag` (AP_Mission::get_index_of_jump_tag), 0 for none."""
        return next((it.seq for it in self.items[1:] if it.command == C.MAV_CMD_JUMP_TAG and int(it.param1) == tag), 0)

    def _start_nav(self, item: MissionItem, st: NavState, ev: MissionEvents) -> bool:
        """Start a NAV item's task; False when there is none to fly: one ArduPlane cannot start
        here (skipped at once) or one done as it starts (NAV_DELAY, armed)."""
        self._announce(item, ev)
        p, cmd = self.params, item.command
        start = self._last_pos or st.pos
        # ArduPlane follows the terrain for a terrain-frame target when it knows the terrain under
        # the aircraft (and home); else it flies the item's altitude as a height above home.
        self._follow = item.frame == C.MAV_FRAME_GLOBAL_TERRAIN_ALT and self._rise(*st.pos[:2]) is not None
        here = st.pos
        if self._follow:
            start, here = self._to_terrain(start), self._to_terrain(st.pos)
        if cmd == mavlink.MAV_CMD_NAV_WAYPOINT:
            nxt = self._next_nav(self.current)
            following = self._pos(nxt, st) if nxt is not None and nxt.command == mavlink.MAV_CMD_NAV_WAYPOINT else None
            arrival, self._arrival = self._arrival, None
            in_course, from_here = None, False
            if arrival is not None and arrival[0] == self._last_pos:
                in_course, from_here = arrival[1], arrival[2]
            elif self._last_pos is None and st.groundspeed > JOIN_MIN_GROUNDSPEED:
                in_course, from_here = st.course, True   # AUTO entered in flight: from where it is
            self.task = WaypointTask(p, start, self._pos(item, st), following, None, in_course, from_here)
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            self._takeoff = (self._altitude(item, st), takeoff_pitch_min(item))
            self.task = TakeoffTask(p, self._takeoff[0], st.yaw, self._takeoff[1])
        elif cmd in LOITER_COMMANDS:
            self.task = self._loiter(item, st)
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            # ArduPlane switches to RTL mode: the mission stays at this item.
            self.handed_over = True
            ev.rtl = True
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            self._say(ev, f"Landing approach start at {st.altitude:.1f}m")
            touchdown = self._pos(item, st)
            rise = None if self._follow else self._rise(*touchdown[:2])
            self.task = LandTask(p, start, touchdown, 0.0 if rise is None else rise)
        elif cmd == C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT:
            self.task = ContinueAndChangeAltTask(here, self._course_flown(st), self._altitude(item, st),
                                                 int(item.param1))
        elif cmd == C.MAV_CMD_NAV_ALTITUDE_WAIT:
            # param1 is always AMSL (ArduPlane's verify_altitude_wait)
            self.task = AltitudeWaitTask(item.param1 - self.home.alt_m, item.param2)
        elif cmd == C.MAV_CMD_NAV_DELAY:
            # Armed and flying, ArduPlane's NAV_DELAY completes at once (it has a plane to fly);
            # a delay to a time of day (param1 < 0) counts no seconds here: there is no clock.
            self._say(ev, f"Delaying {int(item.param1) if item.param1 > 0 else 0} sec")
            ev.reached.append(item.seq)
            return False
        else:
            return False  # SKIPPED_NAV
        return True

    def _course_flown(self, st: NavState) -> float:
        """The last waypoint leg's course (ArduPlane flies on along prev_WP -> next_WP), else the
        course over the ground."""
        if self._last_leg is not None and _dist2(*self._last_leg) > 1.0:
            (an, ae, _), (bn, be, _) = self._last_leg
            return math.atan2(be - ae, bn - an)
        return st.course

    def _loiter(self, item: MissionItem, st: NavState) -> LoiterTask:
        cmd = item.command
        radius, direction = loiter_radius(item, self.params)
        kind, amount = {
            mavlink.MAV_CMD_NAV_LOITER_UNLIM: ("unlim", 0.0),
            mavlink.MAV_CMD_NAV_LOITER_TURNS: ("turns", item.param1),
            mavlink.MAV_CMD_NAV_LOITER_TIME: ("time", item.param1),
            mavlink.MAV_CMD_NAV_LOITER_TO_ALT: ("to_alt", 0.0),
        }[cmd]
        return LoiterTask(self._pos(item, st), radius, direction, kind, amount,
                          exit_toward=self._exit_toward(st), exit_from_here=item.param4 > 0)

    def _exit_toward(self, st: NavState) -> Vec3 | None:
        """Where a loiter ending now should point as it is left: the next NAV item's position
        (home for an RTL). None, left at once, when there is no next item or it has no position.
        ArduPlane points at the next item's stored location, which for an RTL or a position-less
        item is latitude and longitude 0; home is what such a mission means."""
        nxt = self._next_nav(self.current)
        if nxt is None:
            return None
        if nxt.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return (0.0, 0.0, st.pos[2])
        if MISSION_COMMANDS[nxt.command].position == "none" or not nxt.placed:
            return None
        return self._pos(nxt, st)

    def _complete_nav(self, st: NavState, out: NavOutput, ev: MissionEvents) -> None:
        item = self.items[self.current]
        text = self._completion_text(item, st)
        if text:
            self._say(ev, text)
        ev.reached.append(self.current)
        if isinstance(self.task, WaypointTask):
            end = self._from_terrain(self.task.target) if self._follow else self.task.target
            self._last_leg = (self._last_pos or st.pos, end)
        self._last_pos = out.target if out.target is not None else st.pos
        if isinstance(self.task, LoiterTask) and self.task.exit_from_here:
            self._last_pos = st.pos
        self._arrival = None
        if isinstance(self.task, WaypointTask) and self.task.exit_course is not None:
            self._arrival = (self._last_pos, self.task.exit_course, False)
        elif isinstance(self.task, TakeoffTask):  # the next leg starts where the climb ended
            self._arrival = (self._last_pos, st.course, True)
        self.task = None
        self._follow = False
        self.current += 1
        ev.current_changed = True

    def _completion_text(self, item: MissionItem, st: NavState) -> str | None:
        """What ArduPlane says as a NAV item completes."""
        if item.command == mavlink.MAV_CMD_NAV_WAYPOINT:
            target = self.task.target
            return f"Reached waypoint #{item.seq} dist {int(_dist2(st.pos, target))}m"
        if item.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return f"Takeoff complete at {st.altitude:.2f}m"
        if isinstance(self.task, LoiterTask):
            return _LOITER_DONE_TEXT.get(self.task.kind)
        return None

    # --- DO and CONDITION items ---
    def _run_do(self, item: MissionItem, st: NavState, ev: MissionEvents) -> None:
        self._announce(item, ev)
        cmd = item.command
        if cmd == mavlink.MAV_CMD_CONDITION_DELAY:
            self._condition = ("delay", item.param1, st.t, item.seq)  # completes when met
        elif cmd == mavlink.MAV_CMD_CONDITION_DISTANCE:
            self._condition = ("distance", item.param1, st.t, item.seq)
        elif cmd in LIBRARY_DO:
            self._library_do(item, ev)
        elif cmd in SKIPPED_DO:
            self._say(ev, f"Skipping invalid cmd #{cmd}", WARNING)
            ev.reached.append(item.seq)
        else:
            self._plane_do(item, st, ev)
            ev.reached.append(item.seq)  # ArduPlane's verify completes the DO items it starts at once

    def _library_do(self, item: MissionItem, ev: MissionEvents) -> None:
        if item.command in PAYLOAD_COMMANDS:
            ev.actions.append(("payload", item))
        elif item.command == C.MAV_CMD_DO_SET_RESUME_REPEAT_DIST:
            self.resume_repeat_dist = item.param1
            self._say(ev, f"Resume repeat dist set to {int(item.param1)} m")
        elif item.command == C.MAV_CMD_JUMP_TAG:
            self.last_tag = int(item.param1)
        elif item.command == C.MAV_CMD_DO_GRIPPER and item.param2 in GRIPPER_WORDS:
            # AP_Mission::start_command_do_gripper says so whether or not a gripper is enabled
            # (ArduPilot's own gripper test waits for these words); there is no gripper to move here.
            self._say(ev, GRIPPER_WORDS[item.param2])

    def _plane_do(self, item: MissionItem, st: NavState, ev: MissionEvents) -> None:
        cmd = item.command
        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            ev.actions.append(("speed", item.param1, item.param2, item.param3))
        elif cmd == mavlink.MAV_CMD_DO_SET_HOME:
            ev.actions.append(("home", self._new_home(item, st)))
        elif cmd == C.MAV_CMD_DO_FENCE_ENABLE:
            ev.actions.append(("fence", int(item.param1)))
        elif cmd in PAYLOAD_COMMANDS:  # the ROI items and DO_MOUNT_CONTROL (ArduPlane's own)
            ev.actions.append(("payload", item))
        elif cmd == C.MAV_CMD_DO_INVERTED_FLIGHT and item.param1 == 0:
            # This flying wing does not fly inverted: it says what ArduPlane says only for upright.
            self._say(ev, "Set inverted 0")

    def _new_home(self, item: MissionItem, st: NavState) -> Home:
        if item.param1 == 1 or (item.lat_deg == 0 and item.lon_deg == 0):
            lat, lon, alt = ned_to_geodetic(self.home, *st.pos)
            return Home(lat, lon, alt)
        return Home(item.lat_deg, item.lon_deg, item.height_above(self.home) + self.home.alt_m)

    def _run_pending(self, st: NavState, ev: MissionEvents) -> None:
        """DO items held behind a CONDITION run, in order, once it is met."""
        while self._condition is not None and self._condition_met(st):
            ev.reached.append(self._condition[3])
            self._condition = None
            while self._pending_do and self._condition is None:
                self._run_do(self.items[self._pending_do.pop(0)], st, ev)

    def _condition_met(self, st: NavState) -> bool:
        kind, value, start, _ = self._condition
        if kind == "delay":
            return st.t - start >= value
        tgt = getattr(self.task, "target", None) or getattr(self.task, "touchdown", None)
        return tgt is not None and _dist2(st.pos, tgt) <= value
