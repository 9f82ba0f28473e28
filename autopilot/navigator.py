"""Navigation tasks and mission execution: what to fly now, as a path plus targets.

Each NAV item of a mission becomes a task with `update(state) -> NavOutput`. The mission runner
walks the items (seq 0 is home, as in ArduPilot), executes DO items as it meets them, holds them
behind CONDITION items, follows DO_JUMP with its repeat counts, and reports waypoints reached.
Pure logic: time is in the state, no clock is read. Positions are local NED metres about home,
altitudes metres above home.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavmath.geodesy import Home
from uavmath.rotations import wrap_pi
from uavmath.vectors import Vec3

from .guidance.manager import DubinsManager, FilletManager, RadiusSwitchManager
from .guidance.paths import Line, Orbit
from .mission import NAV_COMMANDS, MissionItem
from .params import Params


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
    launch: bool = False             # ask the thrower (the simulator) to launch now
    done: bool = False
    landed: bool = False             # touchdown detected (LAND)
    target: Vec3 | None = None       # where the task is heading, for telemetry
    status: str = ""


def _dist2(a: Vec3, b: Vec3) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def on_ground(st: NavState) -> bool:
    """Resting or sliding on the belly near home level."""
    return st.altitude < 0.8 and abs(st.climb_rate) < 0.7


def at_rest(st: NavState) -> bool:
    return on_ground(st) and st.groundspeed < 1.0


class Task:
    name = "task"

    def update(self, st: NavState) -> NavOutput:
        raise NotImplementedError


class WaypointTask(Task):
    """Fly to `target` from `start`; with NAV_PATH_MGR = 1 and a following waypoint, turn onto the
    next leg on a fillet with half-plane switching, or, where no fillet fits (a reversal, or a next
    leg too short for two fillets), on the Dubins path that arrives at the waypoint already on the
    next leg's course, when the leg is long enough for one; with 0, the paper's switch within
    WP_RADIUS."""
    name = "waypoint"

    def __init__(self, params: Params, start: Vec3, target: Vec3, following: Vec3 | None,
                 airspeed: float | None) -> None:
        self.target = target
        self.airspeed = airspeed
        radius = params["NAV_TURN_RAD"]
        if _dist2(start, target) < 1.0:  # already there: a zero-length leg
            start = (target[0] - 1.0, target[1], target[2])
        self.manager = None
        if params["NAV_PATH_MGR"] == 1 and following is not None and _dist2(target, following) > 1.0:
            # A next leg shorter than two turn radii leaves no room for its own fillets: arrive on
            # it instead, by a Dubins path (which needs this leg to be at least 3 R long).
            short_next = _dist2(target, following) < 2.0 * radius - 1.0  # (1 m: rounding of exact fits)
            try:
                if short_next:
                    raise ValueError("next leg too short for fillets")
                self.manager = FilletManager([start, target, following], radius)
            except ValueError:
                into = math.atan2(target[1] - start[1], target[0] - start[0])
                out = math.atan2(following[1] - target[1], following[0] - target[0])
                try:
                    self.manager = DubinsManager([(*start, into), (*target, out)], radius)
                except ValueError:
                    self.manager = None  # too close for a Dubins path: switch at the waypoint
        if self.manager is None:
            if params["NAV_PATH_MGR"] == 1:
                self.manager = FilletManager([start, target], radius)
            else:
                self.manager = RadiusSwitchManager([start, target], params["WP_RADIUS"])

    def update(self, st: NavState) -> NavOutput:
        path = self.manager.update(st.pos)
        done = 1 in self.manager.drain_events() or self.manager.finished
        # On a line the altitude follows the line from waypoint to waypoint (B&M eq. 10.5), so a
        # climb between waypoints is spread over the leg; on a fillet, the waypoint's altitude.
        alt = -path.center[2] if isinstance(path, Orbit) else None
        return NavOutput(path=path, altitude=alt, airspeed=self.airspeed, done=done, target=self.target)


class LoiterTask(Task):
    """Orbit a point: for ever, for some turns, for some time, or until an altitude is reached."""
    name = "loiter"

    def __init__(self, center: Vec3, radius: float, direction: int, kind: str = "unlim",
                 amount: float = 0.0, airspeed: float | None = None) -> None:
        self.orbit = Orbit(center, radius, direction)
        self.kind, self.amount, self.airspeed = kind, amount, airspeed
        self._swept = 0.0
        self._angle: float | None = None
        self._since: float | None = None

    def update(self, st: NavState) -> NavOutput:
        c = self.orbit.center
        on_circle = abs(_dist2(st.pos, c) - self.orbit.radius) < max(10.0, 0.25 * self.orbit.radius)
        angle = math.atan2(st.pos[1] - c[1], st.pos[0] - c[0])
        done = False
        if on_circle:
            if self._angle is not None:
                self._swept += abs(wrap_pi(angle - self._angle))
            self._angle = angle
            if self._since is None:
                self._since = st.t
        if self.kind == "turns":
            done = self._swept >= 2 * math.pi * self.amount
        elif self.kind == "time":
            done = self._since is not None and st.t - self._since >= self.amount
        elif self.kind == "to_alt":
            done = abs(st.altitude - (-c[2])) < 2.0
        return NavOutput(path=self.orbit, altitude=-c[2], airspeed=self.airspeed, done=done,
                         target=c, status=f"loiter {self.kind}")


THROWN_AFTER_S = 0.2  # off the ground this long before the motor runs up, when not moving fast


class TakeoffTask(Task):
    """Hand launch: ask for the throw with the motor still (it would slide the wing along the
    ground, and it protects the thrower's hand), run it up once flying, climb wings level at a set
    pitch and throttle to the target altitude."""
    name = "takeoff"

    def __init__(self, params: Params, altitude: float, heading: float) -> None:
        self.altitude = altitude
        self.heading = heading
        self.pitch = params.si("TKOFF_LVL_PITCH")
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
            else:
                return NavOutput(roll=0.0, pitch=self.pitch, throttle=0.0, launch=True,
                                 altitude=self.altitude, status="takeoff: waiting for the launch")
        done = st.altitude >= self.altitude - 2.0
        return NavOutput(roll=0.0, pitch=self.pitch, throttle=self.throttle, altitude=self.altitude,
                         done=done, status="takeoff: climbing")


# A LAND item whose previous position is closer than this has no approach leg to line up on: the
# landing then approaches from due south, wherever the aircraft is (a pre-flight check refuses it).
MIN_APPROACH_M = 30.0


class LandTask(Task):
    """Approach along the line from `start` to the touchdown point on the glide slope; below
    LAND_FLARE_ALT the flare sinks at TECS_LAND_SINK at the approach speed (a pitch-up flare
    with the motor off would stall this wing: its trimmed stall speed is within 15 % of the
    approach speed), the motor stops just above the ground, and touchdown is reported at rest."""
    name = "land"

    def __init__(self, params: Params, start: Vec3, touchdown: Vec3) -> None:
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
        self.airspeed = params["LAND_AIRSPEED"]
        self.start_alt = -start[2]
        self._flare_start: tuple[float, float] | None = None  # (time, height)
        self._ground_since: float | None = None

    def update(self, st: NavState) -> NavOutput:
        if self.outbound is not None:
            out = self.outbound.update(st)
            if not out.done:
                out.status = "land: flying out to the approach"
                return out
            self.outbound = None
        ground = -self.touchdown[2]
        height = st.altitude - ground
        qn, qe, _ = self.line.direction
        # distance still to go along the approach direction (negative past the touchdown point)
        to_go = (self.touchdown[0] - st.pos[0]) * qn + (self.touchdown[1] - st.pos[1]) * qe
        slope_alt = ground + max(0.0, to_go) * self.glide
        alt = min(self.start_alt, slope_alt) if to_go > 0 else ground
        if self._flare_start is None and height < self.flare_alt and to_go < 150.0:
            self._flare_start = (st.t, height)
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
            target = ground + max(-1.0, h0 - self.flare_sink * (st.t - t0))
            motor_off = height < 0.3 or on_ground(st)
            return NavOutput(path=self.line, altitude=target, airspeed=airspeed,
                             throttle=0.0 if motor_off else None, landed=landed, done=landed,
                             target=self.touchdown, status="land: flare")
        # Slow to the approach speed only once lined up: turning at it would stall the wing.
        lined_up = abs(wrap_pi(st.course - self.line.course_rad)) < math.radians(20.0)
        return NavOutput(path=self.line, altitude=alt, airspeed=airspeed if lined_up else None,
                         target=self.touchdown, status="land: approach")


class GotoTask(Task):
    """Fly straight to a point at an altitude, then orbit it (RTL, GUIDED). With `finish`, done on
    arrival at the orbit (a mission's RTL item: the mission then ends, loitering there)."""
    name = "goto"

    def __init__(self, params: Params, start: Vec3, point: Vec3, radius: float, airspeed: float | None = None,
                 finish: bool = False):
        self.point = point
        self.target = point
        self.finish = finish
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
        out = self.loiter.update(st)
        out.done = self.finish
        return out


# --- missions ------------------------------------------------------------------------------

@dataclass
class MissionEvents:
    reached: list[int] = field(default_factory=list)   # seq of NAV items completed
    current_changed: bool = False
    messages: list[str] = field(default_factory=list)
    home_changed: Home | None = None
    speed: float | None = None                         # DO_CHANGE_SPEED airspeed
    finished: bool = False
    landed: bool = False


class MissionRunner:
    def __init__(self, params: Params, items: tuple[MissionItem, ...], home: Home) -> None:
        self.params = params
        self.items = items
        self.home = home
        self.current = 1 if len(items) > 1 else 0
        self.task: Task | None = None
        self.airspeed: float | None = None
        self._jumps: dict[int, int] = {}   # DO_JUMP seq -> jumps still to do
        self._condition: tuple[str, float, float] | None = None  # (kind, value, start)
        self._pending_do: list[int] = []
        self.finished = len(items) <= 1
        self._last_pos: Vec3 | None = None

    # --- helpers ---
    def _pos(self, item: MissionItem, st: NavState) -> Vec3:
        if item.lat_deg == 0.0 and item.lon_deg == 0.0:  # "here", as QGC sends takeoff and land
            n, e, d = st.pos
        else:
            n, e, d = item.position_ned(self.home)
        if item.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT or (item.lat_deg == 0.0 and item.lon_deg == 0.0):
            d = -item.alt_m
        return (n, e, d)

    def _next_nav(self, seq: int, budget: int = 16) -> MissionItem | None:
        """The NAV item flown after `seq` (following DO_JUMPs without consuming them)."""
        k = seq + 1
        while k < len(self.items) and budget > 0:
            it = self.items[k]
            if it.command in NAV_COMMANDS:
                return it
            if it.command == mavlink.MAV_CMD_DO_JUMP and self._jumps.get(k, int(it.param2)) != 0:
                k = int(it.param1)
            else:
                k += 1
            budget -= 1
        return None

    def set_current(self, seq: int, st: NavState | None = None) -> None:
        self.current = max(1, min(seq, len(self.items) - 1))
        self.task = None
        self.finished = False

    def jump_to_land_start(self) -> bool:
        for it in self.items:
            if it.command == mavlink.MAV_CMD_DO_LAND_START:
                self.set_current(it.seq)
                return True
        return False

    # --- stepping ---
    def _start_task(self, st: NavState, ev: MissionEvents) -> None:
        item = self.items[self.current]
        p = self.params
        start = self._last_pos or st.pos
        cmd = item.command
        if cmd == mavlink.MAV_CMD_NAV_WAYPOINT:
            nxt = self._next_nav(self.current)
            following = self._pos(nxt, st) if nxt is not None and nxt.command == mavlink.MAV_CMD_NAV_WAYPOINT else None
            self.task = WaypointTask(p, start, self._pos(item, st), following, self.airspeed)
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            self.task = TakeoffTask(p, item.alt_m, st.yaw)
        elif cmd in (mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TURNS,
                     mavlink.MAV_CMD_NAV_LOITER_TIME, mavlink.MAV_CMD_NAV_LOITER_TO_ALT):
            radius_param = item.param2 if cmd == mavlink.MAV_CMD_NAV_LOITER_TO_ALT else item.param3
            radius = abs(radius_param) or p["WP_LOITER_RAD"]
            direction = -1 if radius_param < 0 else 1
            kind, amount = {
                mavlink.MAV_CMD_NAV_LOITER_UNLIM: ("unlim", 0.0),
                mavlink.MAV_CMD_NAV_LOITER_TURNS: ("turns", item.param1),
                mavlink.MAV_CMD_NAV_LOITER_TIME: ("time", item.param1),
                mavlink.MAV_CMD_NAV_LOITER_TO_ALT: ("to_alt", 0.0),
            }[cmd]
            self.task = LoiterTask(self._pos(item, st), radius, direction, kind, amount, self.airspeed)
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.task = GotoTask(p, start, (0.0, 0.0, -p["RTL_ALTITUDE"]), p["WP_LOITER_RAD"], self.airspeed,
                                 finish=True)
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            self.task = LandTask(p, start, self._pos(item, st))
        ev.messages.append(f"Mission: {self.current} {self.task.name}")

    def _do_item(self, item: MissionItem, st: NavState, ev: MissionEvents) -> None:
        cmd = item.command
        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if item.param2 > 0:
                self.airspeed = item.param2
                ev.speed = item.param2
        elif cmd == mavlink.MAV_CMD_DO_SET_HOME:
            if item.param1 == 1 or (item.lat_deg == 0 and item.lon_deg == 0):
                from uavmath.geodesy import ned_to_geodetic
                lat, lon, alt = ned_to_geodetic(self.home, *st.pos)
                ev.home_changed = Home(lat, lon, alt)
            else:
                ev.home_changed = Home(item.lat_deg, item.lon_deg, item.alt_m if item.frame == mavlink.MAV_FRAME_GLOBAL
                                       else item.alt_m + self.home.alt_m)
        elif cmd == mavlink.MAV_CMD_CONDITION_DELAY:
            self._condition = ("delay", item.param1, st.t)
        elif cmd == mavlink.MAV_CMD_CONDITION_DISTANCE:
            self._condition = ("distance", item.param1, st.t)

    def _condition_met(self, st: NavState) -> bool:
        if self._condition is None:
            return True
        kind, value, start = self._condition
        if kind == "delay":
            ok = st.t - start >= value
        else:
            tgt = getattr(self.task, "target", None) or getattr(self.task, "touchdown", None)
            ok = tgt is not None and _dist2(st.pos, tgt) <= value
        if ok:
            self._condition = None
        return ok

    def update(self, st: NavState) -> tuple[NavOutput, MissionEvents]:
        ev = MissionEvents()
        # DO items held behind a CONDITION run once it is met.
        while self._pending_do and self._condition_met(st):
            self._do_item(self.items[self._pending_do.pop(0)], st, ev)
        for _ in range(len(self.items) + 1):  # walk DO items and jumps to the next NAV item
            if self.finished:
                break
            if self.task is not None:
                break
            item = self.items[self.current]
            if item.command in NAV_COMMANDS:
                self._start_task(st, ev)
                ev.current_changed = True
                break
            if item.command == mavlink.MAV_CMD_DO_JUMP:
                left = self._jumps.get(item.seq, int(item.param2))
                if left != 0:
                    self._jumps[item.seq] = left - 1 if left > 0 else -1
                    ev.messages.append(f"Mission: jump to {int(item.param1)}" +
                                       (f", {left - 1} left" if left > 0 else ""))
                    self.current = int(item.param1)
                    continue
            elif self._condition is not None or (item.command in (mavlink.MAV_CMD_CONDITION_DELAY,
                                                                   mavlink.MAV_CMD_CONDITION_DISTANCE)):
                if item.command in (mavlink.MAV_CMD_CONDITION_DELAY, mavlink.MAV_CMD_CONDITION_DISTANCE):
                    self._do_item(item, st, ev)
                else:
                    self._pending_do.append(item.seq)
            else:
                self._do_item(item, st, ev)
            self._advance(ev)
        if self.task is None:
            out = NavOutput(path=None, altitude=st.altitude, status="mission finished")
            return out, ev
        out = self.task.update(st)
        if out.landed:
            ev.landed = True
        if out.done:
            ev.reached.append(self.current)
            self._last_pos = out.target if out.target is not None else st.pos
            self.task = None
            self._advance(ev)
        return out, ev

    def _advance(self, ev: MissionEvents) -> None:
        if self.current + 1 >= len(self.items):
            self.finished = True
            ev.finished = True
        else:
            self.current += 1
            ev.current_changed = True
