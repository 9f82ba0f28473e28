"""Fly a mission in-process in lockstep and measure it (tests, benchmarks, comparisons)."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.estimation import EKF_TYPE_SIM, Estimator
from autopilot.params import Params
from autopilot.mission import FENCE, KIND_NAMES, MISSION, RALLY
from autopilot.vehicle import LANDED_TEXT, Autopilot, failsafe_kind
from sitl.simulator import Simulator
from sitl.wind import WindModel

from .lockstep import Lockstep
from .takeoff_first import needs_takeoff_first, take_off


@dataclass
class Flight:
    lockstep: Lockstep
    wall_s: float
    sim_s: float
    notes: tuple[str, ...] = ()  # what fly() did beyond upload, AUTO and arm

    @property
    def ap(self) -> Autopilot:
        return self.lockstep.ap

    @property
    def sim(self) -> Simulator:
        return self.lockstep.sim


def fly(items, params: Params | None = None, seed: int = 0, wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
        max_s: float = 1800.0, sim: Simulator | None = None, battery_charge: float = 1.0,
        record: bool = True, stop_when=None, estimator: Estimator | None = None, fence=(),
        rally=(), log_dir=None, terrain=None, takeoff_first: bool | None = None,
        arm_after_s: float = 1.0) -> Flight:
    """Upload `items`, arm in AUTO and fly until disarmed, crashed, `stop_when(lockstep)` is true or
    max_s of simulated time. wind = (speed m/s, from deg, W20 turbulence m/s); `estimator` is the
    autopilot's (autopilot.estimation; by default the one AHRS_EKF_TYPE names, the EKF). `log_dir`: write the onboard
    log (DataFlash .BIN) there, as the autopilot process does; by default none. `terrain`
    (uavmath.terrain): the ground under the simulator's aircraft and the autopilot's terrain data,
    as --terrain gives both; by default level ground and no data. `takeoff_first`: climb in
    TAKEOFF mode to TKOFF_ALT before AUTO, as uav-gcs fly does (by default where
    needs_takeoff_first says the mission needs it). `arm_after_s`: simulated time at rest before
    the arm (a ground station's arm lands at any moment of the wind's gusts)."""
    if sim is None:
        sim = simulator(seed, wind, battery_charge=battery_charge, terrain=terrain)
    ap = Autopilot(params or Params(), terrain=terrain)
    for kind, plan in ((MISSION, items), (FENCE, fence), (RALLY, rally)):
        problems = ap.plans.replace(kind, plan) if plan or kind == MISSION else []
        if problems:
            raise ValueError(f"{KIND_NAMES[kind]} refused: " + "; ".join(str(p) for p in problems))
    ls = Lockstep(sim, ap, estimator=estimator, log_dir=log_dir)
    ls.record = record
    ls.run(arm_after_s)
    t0, t_start = time.perf_counter(), sim.time_s
    notes = ()
    if needs_takeoff_first(items) if takeoff_first is None else takeoff_first:
        notes = (take_off(ls),)
    ok, why = ap.set_mode(M.AUTO)
    if not ok:
        raise RuntimeError(why)
    if not ap.armed:
        ok, why = ap.arm()
        if not ok:
            raise RuntimeError(why)
    ls.run(max_s - (sim.time_s - t_start), until=lambda l: not l.ap.armed or l.sim.crashed
           or (stop_when is not None and stop_when(l)))
    if ls.flight_log is not None:
        ls.flight_log.close()  # a flight stopped while armed: its log as far as it went
    return Flight(ls, time.perf_counter() - t0, sim.time_s, notes)


class Watch:
    """A `stop_when` for fly(): notes when and where each failsafe first acts and stops the flight
    once the mission is complete (it would otherwise loiter until max_s). Needs record=True."""

    def __init__(self) -> None:
        self.failsafes: list[dict] = []
        self.mission_complete = False
        self._seen_events = 0

    def __call__(self, ls: Lockstep) -> bool:
        events = ls.ap.events
        if len(events) == self._seen_events:
            return False
        new, self._seen_events = events[self._seen_events:], len(events)
        for _, text in new:
            kind = failsafe_kind(text)  # ArduPlane's words, as the vehicle says them
            if kind is not None and ls.log:
                s = ls.log[-2] if len(ls.log) > 1 else ls.log[-1]  # the step before it acted: what was flown
                self.failsafes.append({  # the mission item only while the mission is flown
                    "kind": kind, "t_s": s.t, "item": s.current if s.mode == M.AUTO else None,
                    "mode": M.mode_name(s.mode), "north_m": s.pos[0], "east_m": s.pos[1],
                    "alt_m": -s.pos[2], "distance_home_m": math.hypot(s.pos[0], s.pos[1]),
                    "battery_pct": 100.0 * s.battery_remaining, "text": text})
            if text.startswith("Mission complete"):
                self.mission_complete = True
        return self.mission_complete


def summarize(flight: Flight, items, watch: Watch | None = None) -> dict:
    """What a pre-flight check or a campaign wants to know about a flown mission, SI and percent.

    completed: not crashed, no failsafe, every NAV item reached, ended by landing (disarmed) or
    mission complete. Cross-track and altitude errors are taken on waypoint legs, as `uav-gcs fly`
    takes them. Duration is from arming to the end; energy is drawn from the pack in that time."""
    from autopilot.mission import NAV_COMMANDS
    ap, sim, log = flight.ap, flight.sim, flight.lockstep.log
    armed = [s for s in log if s.armed]
    commands = {it.seq: it.command for it in items}
    nav = {it.seq for it in items if it.command in NAV_COMMANDS and it.seq > 0}
    legs = [s for s in armed if commands.get(s.current) == mavlink.MAV_CMD_NAV_WAYPOINT and s.mode == M.AUTO
            and not s.on_ground]
    xt = [abs(s.xtrack) for s in legs]
    ae = [s.alt_target + s.pos[2] for s in legs]
    # Energy from the charge the pack's state lost (V dQ), not from V I: a held aircraft reports
    # its motor's current but draws nothing until it is thrown.
    energy_wh = sim.af.batt_C * sum(a.battery_voltage * (a.battery_remaining - b.battery_remaining)
                                    for a, b in zip(armed, armed[1:]))
    failsafes = watch.failsafes if watch is not None else []
    reached = set(ap.reached)
    crashed = sim.crashed
    landed = not ap.armed and not crashed and any(t.startswith(LANDED_TEXT) for _, t in ap.events)
    ended = "crashed" if crashed else ("landed" if landed else (
        "mission complete" if watch is not None and watch.mission_complete else
        ("disarmed" if not ap.armed else "time limit")))
    last = log[-1] if log else None

    def rms(v):
        return math.sqrt(sum(x * x for x in v) / len(v)) if v else None
    return {
        "completed": (not crashed and not failsafes and nav <= reached and ended in ("landed", "mission complete")),
        "crashed": crashed, "crash_reason": sim.crash_reason, "landed": landed, "end_reason": ended,
        "waypoints_reached": len(nav & reached), "waypoints_total": len(nav),
        "duration_s": (armed[-1].t - armed[0].t) if armed else 0.0,
        "xtrack_rms_m": rms(xt), "xtrack_max_m": max(xt) if xt else None,
        "alt_err_rms_m": rms(ae), "alt_err_max_m": max(map(abs, ae)) if ae else None,
        "energy_wh": energy_wh,
        "battery_left_pct": 100.0 * last.battery_remaining if last else None,
        "landed_distance_from_home_m": math.hypot(last.pos[0], last.pos[1]) if landed and last else None,
        "failsafes": failsafes,
    }


def polygon_metrics(log, corners: list[tuple[float, float]], start_s: float = 0.0):
    """Cross-track RMS/max against a closed polygon's edges and the largest excursion outside it."""
    def seg_dist(p, a, b):
        ax, ay = b[0] - a[0], b[1] - a[1]
        t = max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / (ax * ax + ay * ay)))
        return math.hypot(p[0] - a[0] - t * ax, p[1] - a[1] - t * ay)

    def inside(p):
        c = False
        for (x1, y1), (x2, y2) in zip(corners, corners[1:] + corners[:1]):
            if (y1 > p[1]) != (y2 > p[1]) and p[0] < x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1):
                c = not c
        return c
    dists, outside = [], 0.0
    for s in log:
        if s.t < start_s:
            continue
        p = (s.pos[0], s.pos[1])
        d = min(seg_dist(p, a, b) for a, b in zip(corners, corners[1:] + corners[:1]))
        dists.append(d)
        if not inside(p):
            outside = max(outside, d)
    rms = math.sqrt(sum(d * d for d in dists) / len(dists)) if dists else float("nan")
    return {"xtrack_rms_m": rms, "xtrack_max_m": max(dists, default=float("nan")), "max_outside_m": outside}


def simulator(seed: int = 0, wind: tuple[float, float, float] = (0.0, 0.0, 0.0), **kwargs) -> Simulator:
    """The simulator with a seeded wind: (speed m/s, from deg, Dryden W20 m/s); kwargs go to Simulator."""
    import random
    speed, from_deg, w20 = wind
    wm = WindModel(random.Random(f"{seed}/wind"), WindModel.steady_from(speed, from_deg), w20_mps=w20)
    return Simulator(seed=seed, wind=wm, **kwargs)


def lockstep(seed: int = 0, wind: tuple[float, float, float] = (0.0, 0.0, 0.0), params: Params | None = None,
             home=None) -> Lockstep:
    """A Lockstep with the aircraft at rest at `home` (default: the simulator's), nothing uploaded,
    disarmed: for tests that script the flight themselves (the pytest fixture uav_lockstep)."""
    sim = simulator(seed, wind) if home is None else simulator(seed, wind, home=home)
    return Lockstep(sim, Autopilot(params or Params()))


def airborne(mode: int = M.FBWA, seed: int = 3, airspeed: float = 18.0, altitude_agl: float = 150.0) -> Lockstep:
    """A Lockstep with the aircraft in trimmed level flight, armed in `mode` a fifth of a second
    in: for tests of what the vehicle does in the air (stick input, failsafes, modes). It flies on
    the simulator's truth (AHRS_EKF_TYPE 10): no EKF aligns to a start in mid-air within 0.2 s,
    as no real aircraft starts there."""
    sim = Simulator(seed=seed)
    sim.start_in_trim(airspeed, altitude_agl=altitude_agl)
    params = Params()
    params.set("AHRS_EKF_TYPE", EKF_TYPE_SIM)
    ls = Lockstep(sim, Autopilot(params))
    ls.run(0.2)
    if not (ls.ap.set_mode(mode)[0] and ls.ap.arm()[0]):
        raise RuntimeError(f"could not arm in mode {mode}: {ls.ap.events[-3:]}")
    return ls
