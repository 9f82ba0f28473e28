"""`uav-gcs mission check FILE`: before anything flies, refuse what cannot be flown and predict the
flight by flying it, in lockstep in-process, faster than real time. It judges the mission as the
vehicle will fly it: in the order its DO_JUMPs give (each repeat counted), with the limits that
apply where they apply, and ArduPlane's rules for what it ignores.

Refused (each problem names the item):
- whatever the vehicle itself would refuse at upload (autopilot.mission.validate_plan: bad
  parameters and frames, a DO_JUMP to an item that does not exist, to home or to itself, ...);
- an altitude on or below the ground (ArduPlane flies down to it), or above FENCE_ALT_MAX where the
  fence is on (a fence plan stored, FENCE_ENABLE, and no DO_FENCE_ENABLE 0 before it; with
  FENCE_ACTION 0 the breach is only reported: a warning). The ground is the terrain model's
  (`--terrain DIR`: SRTM tiles, as the simulator's) under each item, else level with home; one
  above the ground but lower than the terrain clearance is a warning: ArduPlane flies it;
- a LAND whose touchdown point is below the ground (an absolute altitude under home's, as
  ArduPlane's own deep-stall file has: 0 m AMSL): its glide slope runs into the ground, and the
  flare, aimed at the touchdown point's height, never comes;
- a LAND with no approach: no earlier position to line up from (one closer than the navigator's
  MIN_APPROACH_M is a warning: it approaches from due south, wherever it is).
Warnings, not refusals, for what ArduPlane ignores or flies anyway: a DO_CHANGE_SPEED outside
AIRSPEED_MIN..AIRSPEED_MAX or not an airspeed (flown on at the speed it had); a leg shorter than the
turns at its two ends need at the minimum turn radius (the fillet tangents R tan(turn / 2)), flown
here as one Dubins turn onto the next leg, and a loiter tighter than that radius: ArduPlane flies
both, wide (its L1 controller banks at its limit and overshoots), so the flight that follows judges them.
The minimum turn radius is the guidance's (Va + W)^2 / (g tan(bank)) at the fastest airspeed the
mission flies, the bank the roll limit or the stall protection, whichever is smaller. A 0 m leg (a
NAV item where the one before it is) is no leg: ArduPlane reaches such an item at once and goes on,
so the turn is judged between the legs either side of it. An endless mission
(a DO_JUMP repeating for ever) is a finding too: it flies until the battery failsafe.
Predicted (when nothing is refused): duration, energy, battery left at the end, and where each
failsafe would act. A flight that crashes, does not complete, or ends by a failsafe is a problem
too: that mission does not come home on this battery in this wind (an endless mission's battery
failsafe is its expected end, so a finding, if it then comes down without a crash).
"""
from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.control.from_params import gains_from, limits_from
from autopilot.control.stability import StabilityController
from autopilot.guidance.follower import min_turn_radius
from autopilot.mission import NAV_COMMANDS, MissionItem, command_name
from autopilot.navigator import MIN_APPROACH_M, SKIPPED_NAV, holds_altitude, loiter_radius, owed_nav
from autopilot.params import Params
from autopilot.vehicle import LANDED_TEXT, SPEED_CRUISE, failsafe_kind
from uavmath.geodesy import Home
from uavmath.terrain import TerrainError

from gcs_tools import missionfile

C = mavlink
TERRAIN_CLEARANCE_M = 20.0  # lowest waypoint above the ground: trees, masts and the thrower's field
_LOITERS = {C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS, C.MAV_CMD_NAV_LOITER_TIME,
            C.MAV_CMD_NAV_LOITER_TO_ALT}
_AT_ALTITUDE = {C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT} | _LOITERS
SAME_PLACE_M = 1.0  # a NAV item this close to the one before it is reached at once (the navigator's)
MAX_ITEMS_WALKED = 20_000  # a counted loop this long shows its legs many times over: the walk stops


def check(path, wind=(0.0, 0.0, 0.0), battery_pct: float = 100.0, seed: int = 0, params: Params | None = None,
          clearance_m: float = TERRAIN_CLEARANCE_M, max_s: float = 3600.0, terrain=None) -> dict:
    """The check's result as `--json` prints it. wind = (speed m/s, from deg, W20 turbulence m/s).
    `terrain` (uavmath.terrain): the ground, for the clearances and the predicting flight (both
    programs fly over it, the autopilot's terrain frame on it); None: level with home.
    Raises MissionFileError for a file that is not a mission file at all."""
    params = params or Params()
    plan = missionfile.parse(path)
    home = Home(*plan.home)
    problems = []
    for name, found in missionfile.plan_problems(plan).items():
        problems += [{"item": p.seq, "plan": name, "reason": p.reason} for p in found]
    radius = minimum_turn_radius(params, plan.mission, wind[0])
    warnings = []
    route = None
    if not problems:
        route = flight_order(plan.mission, has_fence=bool(plan.fence), fence_enabled=bool(params["FENCE_ENABLE"]))
        found, warnings = flyability(plan.mission, home, params, radius, clearance_m,
                                     minimum_turn_radius(params, plan.mission, 0.0), route, Ground(home, terrain))
        problems += found
    result = {"file": str(path), "feasible": False, "problems": problems, "warnings": warnings,
              "conditions": {"wind_mps": wind[0], "wind_from_deg": wind[1], "turbulence_w20_mps": wind[2],
                             "battery_pct": battery_pct, "seed": seed},
              "limits": {"min_turn_radius_m": radius, "max_altitude_m": params["FENCE_ALT_MAX"],
                         "terrain_clearance_m": clearance_m, "min_approach_m": MIN_APPROACH_M},
              "predicted_duration_s": None, "predicted_energy_wh": None, "predicted_battery_left_pct": None,
              "battery_failsafe": None, "failsafes": [], "flight": None}
    if problems:
        return result
    prediction, flight_problems, flight_warnings = predict(plan, home, params, wind, battery_pct / 100.0, seed,
                                                           max_s, endless=route.endless is not None,
                                                           terrain=terrain)
    result.update(prediction)
    result["problems"] = flight_problems
    result["warnings"] = warnings + flight_warnings
    result["feasible"] = not flight_problems
    return result


def applied_airspeed(params: Params, it: MissionItem) -> float | None:
    """The airspeed a DO_CHANGE_SPEED sets, as ArduPlane's do_change_speed: type 0 within
    AIRSPEED_MIN..AIRSPEED_MAX, or AIRSPEED_CRUISE for -2; None for one it ignores."""
    if it.param1 != 0:
        return None
    if it.param2 == SPEED_CRUISE:
        return params["AIRSPEED_CRUISE"]
    return it.param2 if params["AIRSPEED_MIN"] <= it.param2 <= params["AIRSPEED_MAX"] else None


def minimum_turn_radius(params: Params, items, wind_speed: float) -> float:
    """At the fastest airspeed the mission flies, in the steady wind."""
    speeds = [params["AIRSPEED_CRUISE"]] + [v for it in items if it.command == C.MAV_CMD_DO_CHANGE_SPEED
                                            and (v := applied_airspeed(params, it)) is not None]
    v = max(speeds)
    bank = min(params.si("ROLL_LIMIT_DEG"), StabilityController(gains_from(params), limits_from(params)).bank_limit(v))
    return min_turn_radius(v, wind_speed, bank)


@dataclass
class Route:
    """The NAV items in the order the vehicle flies them, whether the fence is on at each, and the
    DO_JUMP that repeats for ever or the LOITER_UNLIM that never ends, if one is met (the walk goes
    once round the loop)."""
    order: list[MissionItem] = field(default_factory=list)
    fence_on: list[bool] = field(default_factory=list)
    endless: MissionItem | None = None


def flight_order(items, has_fence: bool = False, fence_enabled: bool = True) -> Route:
    """Walk the mission as the navigator does: DO_JUMPs (and DO_JUMP_TAGs) with their repeats
    counted, a jump to nowhere ending it, NAV items the vehicle skips left out. The fence is on
    where a fence plan is stored and it is enabled (FENCE_ENABLE, then each DO_FENCE_ENABLE)."""
    route, runs, k, walked = Route(), {}, 1, 0
    while 0 < k < len(items) and walked < MAX_ITEMS_WALKED:
        it, walked = items[k], walked + 1
        if it.command in (C.MAV_CMD_DO_JUMP, C.MAV_CMD_DO_JUMP_TAG):
            target = _jump_target(items, it)
            repeats = int(it.param2)
            if repeats == -1 and route.endless is not None:
                break  # once round the endless loop shows every leg
            if repeats == -1 or runs.get(it.seq, 0) < repeats:
                runs[it.seq] = runs.get(it.seq, 0) + 1
                route.endless = it if repeats == -1 else route.endless
                k = target
                continue
        elif it.command == C.MAV_CMD_DO_FENCE_ENABLE and it.param1 in (0, 1):
            fence_enabled = bool(it.param1)
        elif it.command in NAV_COMMANDS and it.command not in SKIPPED_NAV:
            route.order.append(it)
            route.fence_on.append(has_fence and fence_enabled)
            if it.command == C.MAV_CMD_NAV_LOITER_UNLIM:   # never completes: the mission ends there
                route.endless = it
                break
        k += 1
    return route


def _jump_target(items, it: MissionItem) -> int:
    if it.command == C.MAV_CMD_DO_JUMP:
        return int(it.param1)
    return next((o.seq for o in items[1:] if o.command == C.MAV_CMD_JUMP_TAG and int(o.param1) == int(it.param1)), 0)


def _position(it: MissionItem, home: Home):
    """Local (north, east) of a NAV item, or None where it has none ("here", RTL, no location)."""
    if it.command == C.MAV_CMD_NAV_RETURN_TO_LAUNCH or not it.placed:
        return None
    if it.command in (C.MAV_CMD_NAV_DELAY, C.MAV_CMD_NAV_ALTITUDE_WAIT, C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT):
        return None  # no place of their own: the aircraft flies on from where it is
    n, e, _ = it.position_ned(home)
    return n, e


def _turn(p, w, n) -> float:
    """Heading change at w flying p -> w -> n (rad, 0..pi)."""
    a = math.atan2(w[1] - p[1], w[0] - p[0])
    b = math.atan2(n[1] - w[1], n[0] - w[0])
    return abs(math.remainder(b - a, 2.0 * math.pi))


class Ground:
    """How high an item is above the ground under it: the terrain model's rise from home's
    terrain (as both programs take it), or level with home without one."""

    def __init__(self, home: Home, terrain=None) -> None:
        self.home, self.terrain = home, terrain
        self.base = self._at(home.lat_deg, home.lon_deg) if terrain is not None else None
        self.words = "the ground taken level with home" if self.base is None else f"over {terrain.describe()}"

    def _at(self, lat: float, lon: float) -> float | None:
        try:
            return self.terrain.height_amsl(lat, lon)
        except TerrainError:
            return None

    def rise(self, lat: float, lon: float) -> float:
        h = self._at(lat, lon) if self.base is not None else None
        return 0.0 if h is None else h - self.base

    def height(self, it: MissionItem) -> float:
        """Above the ground under the item (an item "here" is taken over home's ground)."""
        if it.frame == C.MAV_FRAME_GLOBAL_TERRAIN_ALT:
            return it.alt_m
        return it.height_above(self.home) - (self.rise(it.lat_deg, it.lon_deg) if it.placed else 0.0)


def flyability(items, home: Home, params: Params, radius: float, clearance_m: float,
               still_air_radius: float | None = None, route: Route | None = None,
               ground: Ground | None = None) -> tuple[list[dict], list[dict]]:
    """(problems, warnings). `radius` is the minimum turn radius in the wind, at its worst
    (downwind); `still_air_radius` the one no wind helps with. A loiter tighter than the still-air
    radius cannot be flown; one tighter than the wind's, and NAV_TURN_RAD below it, are flown wide
    downwind: warnings (uav-gcs fly completes missions/strong_wind in its 8 m/s wind so).
    `route` is flight_order's (by default with the fence off). Tight legs and loiters are
    warnings: ArduPlane flies them wide, and the flight shows whether that completes."""
    still_air_radius = radius if still_air_radius is None else still_air_radius
    route = route or flight_order(items)
    ground = ground or Ground(home)
    problems: dict[tuple, dict] = {}
    warnings: dict[tuple, dict] = {}

    def add(item: int | None, reason: str, key=None, to=problems) -> None:
        to.setdefault(key or (item, reason), {"item": item, "reason": reason})
    if params["NAV_TURN_RAD"] < radius - 0.5:
        add(None, f"NAV_TURN_RAD {params['NAV_TURN_RAD']:g} m is tighter than the minimum turn radius "
                  f"{radius:.0f} m in this wind: fillets are flown wide downwind", to=warnings)
    if route.endless is not None:
        j = route.endless
        forever = "loiters" if j.command == C.MAV_CMD_NAV_LOITER_UNLIM else "repeats"
        add(j.seq, f"item {j.seq} {command_name(j.command)}: endless: {forever} for ever, so the mission flies "
                   f"until the battery failsafe", to=warnings)
    for it, fence_on in zip(route.order, route.fence_on):
        if it.command in _AT_ALTITUDE and not holds_altitude(it):
            _check_altitude(it, it.height_above(home), ground, fence_on, params, clearance_m, add, warnings)
    for it in items[1:]:
        if it.command in _LOITERS:
            r = loiter_radius(it, params)[0]
            if r < still_air_radius - 0.5:
                add(it.seq, f"item {it.seq} {command_name(it.command)}: loiter radius {r:.0f} m is tighter than the "
                            f"minimum turn radius {still_air_radius:.0f} m: flown at that radius, as ArduPlane "
                            f"flies it", to=warnings)
            elif r < radius - 0.5:
                add(it.seq, f"item {it.seq} {command_name(it.command)}: loiter radius {r:.0f} m is tighter than the "
                            f"minimum turn radius {radius:.0f} m in this wind: flown wide downwind", to=warnings)
        if it.command == C.MAV_CMD_DO_CHANGE_SPEED and applied_airspeed(params, it) is None:
            add(it.seq, _ignored_speed(it, params), to=warnings)
    order, pos = _distinct_places(route.order, home)
    _check_legs(order, pos, radius, lambda *a, **k: add(*a, **k, to=warnings))
    _check_landings(order, pos, home, ground, add, warnings)
    return list(problems.values()), list(warnings.values())


def _check_altitude(it: MissionItem, h: float, ground: Ground, fence_on: bool, params: Params, clearance_m: float,
                    add, warnings) -> None:
    above = ground.height(it)
    where = f"item {it.seq} {command_name(it.command)}: altitude {h:.0f} m above home"
    if above < SAME_PLACE_M:
        add(it.seq, f"{where}, {above:.0f} m above the ground ({ground.words}): on or below it, and ArduPlane "
                    f"would fly down to it")
    elif above < clearance_m:
        add(it.seq, f"{where}, {above:.0f} m above the ground ({ground.words}): lower than the terrain "
                    f"clearance {clearance_m:g} m; ArduPlane flies it", to=warnings)
    if fence_on and h > params["FENCE_ALT_MAX"]:
        text = f"{where} is above the limit {params['FENCE_ALT_MAX']:g} m (FENCE_ALT_MAX)"
        if params["FENCE_ACTION"] == 0:
            add(it.seq, text + ": FENCE_ACTION 0 only reports the breach", to=warnings)
        else:
            add(it.seq, text)


def _ignored_speed(it: MissionItem, params: Params) -> str:
    where = f"item {it.seq} DO_CHANGE_SPEED"
    if it.param1 != 0:
        return f"{where}: speed type {it.param1:g} is not an airspeed: ignored (flown on at the speed it had)"
    return (f"{where}: {it.param2:g} m/s is outside AIRSPEED_MIN..MAX ({params['AIRSPEED_MIN']:g}.."
            f"{params['AIRSPEED_MAX']:g} m/s): ignored, as ArduPlane ignores it (flown on at the speed it had)")


def _distinct_places(order, home: Home):
    """The route without its 0 m legs: a NAV item where the one before it is gets reached at once
    (ArduPlane, and the navigator), so it is no corner to turn at."""
    kept, pos = [], []
    for it in order:
        p = _position(it, home)
        if p is not None and pos and pos[-1] is not None and math.dist(p, pos[-1]) < SAME_PLACE_M \
                and it.command == kept[-1].command == C.MAV_CMD_NAV_WAYPOINT:
            continue
        kept.append(it)
        pos.append(p)
    return kept, pos


def _check_legs(order, pos, radius: float, add) -> None:
    def need(k: int) -> float:
        """Tangent length the turn at order[k] takes from each of its legs: the navigator turns on a
        fillet (or a Dubins path) at a waypoint followed by a waypoint; elsewhere it does not turn."""
        if (not 0 < k < len(order) - 1 or order[k].command != C.MAV_CMD_NAV_WAYPOINT
                or order[k + 1].command != C.MAV_CMD_NAV_WAYPOINT or None in pos[k - 1:k + 2]):
            return 0.0
        turn = _turn(pos[k - 1], pos[k], pos[k + 1])
        return math.inf if turn > math.pi - 1e-3 else radius * math.tan(0.5 * turn)
    for k in range(len(order) - 1):
        a, b = order[k], order[k + 1]
        if pos[k] is None or pos[k + 1] is None:
            continue
        length = math.hypot(pos[k + 1][0] - pos[k][0], pos[k + 1][1] - pos[k][1])
        turns = need(k) + need(k + 1)
        if length < turns:
            add(b.seq, f"item {b.seq}: the leg from item {a.seq} is {length:.0f} m; the turns at its ends need "
                       f"{turns:.0f} m at the minimum turn radius {radius:.0f} m: flown as one Dubins turn "
                       f"from the leg before onto the leg after, not along its line (ArduPlane's L1 flies it "
                       f"wide, overshooting)", key=("leg", a.seq, b.seq))


def _check_landings(order, pos, home: Home, ground: Ground, add, warnings) -> None:
    for k, it in enumerate(order):
        if it.command != C.MAV_CMD_NAV_LAND:
            continue
        h = it.height_above(home)
        if ground.height(it) < -SAME_PLACE_M and pos[k] is not None:
            add(it.seq, f"item {it.seq} LAND: touchdown altitude {h:.0f} m above home is below the ground "
                        f"({ground.words}): the glide slope runs into the ground and the flare, "
                        f"aimed at that height, never comes, as in ArduPlane (LAND_TYPE 0)")
        prev = next((j for j in range(k - 1, -1, -1) if pos[j] is not None), None)
        if pos[k] is None:   # Plane::set_next_WP: latitude and longitude 0 are where the item begins
            add(it.seq, f"item {it.seq} LAND: no touchdown point (latitude and longitude 0): it lands ahead of "
                        f"wherever the landing begins, as ArduPlane does", to=warnings)
        elif prev is None or order[prev].command == C.MAV_CMD_NAV_TAKEOFF:
            add(it.seq, f"item {it.seq} LAND: no approach: no waypoint before it to line up from")
        else:
            d = math.hypot(pos[k][0] - pos[prev][0], pos[k][1] - pos[prev][1])
            if d < MIN_APPROACH_M:  # flown (as ArduPlane flies it), from due south: a warning
                add(it.seq, f"item {it.seq} LAND: no approach: item {order[prev].seq} is {d:.0f} m from the "
                            f"touchdown, at least {MIN_APPROACH_M:g} m are needed to line up: approached from "
                            f"due south instead", to=warnings)


def predict(plan, home: Home, params: Params, wind, charge: float, seed: int, max_s: float,
            endless: bool = False, terrain=None) -> tuple[dict, list, list]:
    """Fly it in lockstep in-process; (prediction, problems the flight shows, findings). An
    endless mission's battery failsafe is its expected end: a finding, unless the flight crashes."""
    from sitl.simulator import Simulator
    from sitl.wind import WindModel
    from harness.inprocess import fly
    speed, from_deg, w20 = wind
    wm = WindModel(random.Random(f"{seed}/wind"), WindModel.steady_from(speed, from_deg), w20_mps=w20)
    sim = Simulator(home=home, seed=seed, wind=wm, battery_charge=charge, terrain=terrain)
    watch = vehicle_watch()
    t0 = time.perf_counter()
    try:
        flight = fly(plan.mission, params, sim=sim, max_s=max_s, stop_when=watch, fence=plan.fence, rally=plan.rally,
                     terrain=terrain)
    except RuntimeError as e:  # arming or AUTO refused (a battery below BATT_ARM_VOLT)
        return {"wall_time_s": time.perf_counter() - t0}, [{"item": None, "reason": f"not flown: {e}"}], []
    wall = time.perf_counter() - t0
    s = summarize_flight(flight, plan.mission, watch)
    problems, findings = [], []
    for f in s["failsafes"]:
        expected = endless and f["kind"].startswith("battery") and not s["crashed"]
        (findings if expected else problems).append({"item": f["item"], "reason": (
            f"{f['kind']} failsafe {_where(f)}, t = {f['t_s']:.0f} s, {f['distance_home_m']:.0f} m from home "
            f"with {f['battery_pct']:.0f} % left" + (" (the endless mission's end)" if expected else ""))})
    if s["crashed"]:
        problems.append({"item": None, "reason": f"crashed: {s['crash_reason']}"})
    elif not s["completed"] and not s["failsafes"] and not endless:
        problems.append({"item": None, "reason": f"not completed: {s['end_reason']}, "
                                                 f"{s['waypoints_reached']}/{s['waypoints_total']} NAV items reached"})
    battery = next((f for f in s["failsafes"] if f["kind"].startswith("battery")), None)
    return {"predicted_duration_s": s["duration_s"], "predicted_energy_wh": s["energy_wh"],
            "predicted_battery_left_pct": s["battery_left_pct"], "battery_failsafe": battery,
            "failsafes": s["failsafes"], "flight": s, "wall_time_s": wall,
            "speedup": flight.sim_s / wall if wall > 0 else None}, problems, findings


def vehicle_watch():
    """A `stop_when` for harness.inprocess.fly that knows the vehicle's words (see _VehicleWatch)."""
    from harness.inprocess import Watch

    class _VehicleWatch(Watch):
        """harness.inprocess.Watch keyed on the vehicle's own failsafe words
        (autopilot.vehicle.failsafe_kind: ArduPlane's) and stopping where the mission's work is done:
        complete, or handed over to RTL mode by its NAV_RETURN_TO_LAUNCH."""

        def __call__(self, ls) -> bool:
            events = ls.ap.events
            new, self._seen_events = events[self._seen_events:], len(events)
            for _, text in new:
                kind = failsafe_kind(text)
                if kind is not None and ls.log:
                    self.failsafes.append(_failsafe_record(ls, kind, text))
                if text.startswith("Mission complete"):
                    self.mission_complete = True
            runner = ls.ap.runner
            if runner is not None and runner.handed_over and ls.ap.mode == M.RTL:
                self.mission_complete = True
                self.handed_over = runner.current
            return self.mission_complete
    w = _VehicleWatch()
    w.handed_over = None
    return w


def _failsafe_record(ls, kind: str, text: str) -> dict:
    """When and where a failsafe acted: the step before it (what was flown), the mission item only
    while the mission is flown."""
    s = ls.log[-2] if len(ls.log) > 1 else ls.log[-1]
    return {"kind": kind, "t_s": s.t, "item": s.current if s.mode == M.AUTO else None,
            "mode": M.mode_name(s.mode), "north_m": s.pos[0], "east_m": s.pos[1], "alt_m": -s.pos[2],
            "distance_home_m": math.hypot(s.pos[0], s.pos[1]), "battery_pct": 100.0 * s.battery_remaining,
            "text": text}


def summarize_flight(flight, items, watch) -> dict:
    """harness.inprocess.summarize with the landing and the mission's end judged on the vehicle's
    words: a landing ends "Auto disarmed" (autopilot.vehicle.LANDED_TEXT), and a mission whose
    NAV_RETURN_TO_LAUNCH handed over to RTL has done that item."""
    from harness.inprocess import summarize
    s = summarize(flight, items, watch)
    ap, log = flight.ap, flight.lockstep.log
    landed = not ap.armed and not s["crashed"] and any(t.startswith(LANDED_TEXT) for _, t in ap.events)
    handed_over = getattr(watch, "handed_over", None)
    nav = owed_nav(items, handed_over)
    done = set(ap.reached) | ({handed_over} if handed_over else set())
    ended = "crashed" if s["crashed"] else ("landed" if landed else (
        "mission complete" if watch.mission_complete else ("disarmed" if not ap.armed else "time limit")))
    s.update(landed=landed, end_reason=ended, waypoints_reached=len(nav & done),
             completed=(not s["crashed"] and not s["failsafes"] and nav <= done
                        and ended in ("landed", "mission complete")),
             landed_distance_from_home_m=math.hypot(log[-1].pos[0], log[-1].pos[1]) if landed and log else None)
    return s


def _where(f: dict) -> str:
    return f"flying item {f['item']}" if f["item"] is not None else f"in {f['mode']}"


def text(r: dict) -> str:
    c, lim = r["conditions"], r["limits"]
    lines = [f"{r['file']}: {'FEASIBLE' if r['feasible'] else 'NOT FEASIBLE'}",
             f"conditions: wind {c['wind_mps']:g} m/s from {c['wind_from_deg']:g} deg, turbulence W20 "
             f"{c['turbulence_w20_mps']:g} m/s, battery {c['battery_pct']:g} %; minimum turn radius "
             f"{lim['min_turn_radius_m']:.0f} m"]
    for kind in ("problem", "warning"):
        for p in r[kind + "s"]:
            lines.append(f"  {kind}{'' if p['item'] is None else ' (item %d)' % p['item']}: {p['reason']}")
    if r["predicted_duration_s"] is not None:
        f = r["flight"]
        lines.append(f"predicted: {r['predicted_duration_s']:.0f} s ({r['predicted_duration_s'] / 60:.1f} min), "
                     f"{r['predicted_energy_wh']:.1f} Wh, battery left {r['predicted_battery_left_pct']:.0f} % "
                     f"at the end ({f['end_reason']})")
        if f["xtrack_rms_m"] is not None:
            lines.append(f"  cross-track RMS {f['xtrack_rms_m']:.1f} m, max {f['xtrack_max_m']:.1f} m; altitude error "
                         f"RMS {f['alt_err_rms_m']:.1f} m")
        b = r["battery_failsafe"]
        lines.append("  battery failsafe: " + ("does not trigger" if b is None else
                     f"{b['kind']} {_where(b)}, t = {b['t_s']:.0f} s, {b['north_m']:.0f} m N "
                     f"{b['east_m']:.0f} m E of home, {b['alt_m']:.0f} m up, {b['battery_pct']:.0f} % left"))
        lines.append(f"  predicted in {r['wall_time_s']:.1f} s wall ({r['speedup']:.0f}x real time)")
    elif r["problems"]:
        lines.append("not flown: the problems above come first")
    return "\n".join(lines)
