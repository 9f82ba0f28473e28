"""`uav-gcs soak`: hours of simulated flying in lockstep, in-process, looking for slow failures.

One autopilot and one simulator for the whole run; sortie after sortie (a battery swap between
them), each mission uploaded, the mode changed and the aircraft armed through the ground-station
service in MAVLink bytes (the same GcsSession the process runs), its telemetry packed every step
and read back, with LOITER and GUIDED interruptions resumed in AUTO. Reported: memory growth
(RSS after the first sortie to the largest later sample), loop-timing drift, waypoints reached
against expected per sortie, crashes. Exit code 1 when any bound is broken.

Loop timing is the CPU time of one simulated second (50 steps: physics, autopilot, telemetry),
taken in the air only (the held aircraft on the ground skips the physics). Drift is judged like
against like: for each mission flown more than once, the median of its last sortie over that of
its first (the largest ratio); the first and last tenth of all airborne seconds are reported too.
"""
from __future__ import annotations

import math
import random
import statistics
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.mission import NAV_COMMANDS
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.vehicle import Autopilot
from sitl.simulator import DEFAULT_HOME, Simulator
from sitl.wind import WindModel
from uavmath.geodesy import ned_to_geodetic

from harness.lockstep import Lockstep
from harness.plan import mission, square

MAX_SORTIE_S = 1200.0


def missions(home):
    c = mavlink
    lawnmower = mission(home, (c.MAV_CMD_NAV_TAKEOFF, 0, 0, 40.0),
                        (c.MAV_CMD_NAV_WAYPOINT, 250, -150, 55.0), (c.MAV_CMD_NAV_WAYPOINT, 250, 150, 55.0),
                        (c.MAV_CMD_NAV_WAYPOINT, 100, 150, 55.0), (c.MAV_CMD_NAV_WAYPOINT, 100, -150, 55.0),
                        (c.MAV_CMD_DO_JUMP, 2, 1),
                        (c.MAV_CMD_NAV_WAYPOINT, 300, 0, 30.0), (c.MAV_CMD_NAV_LAND, 0, 0, 0.0))
    return [("square", square(home)), ("square_x2", square(home, side=400, laps=2)), ("lawnmower", lawnmower)]


def rss_kb() -> int | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


class Gcs:
    """A ground station speaking MAVLink bytes to a GcsSession, no sockets."""

    def __init__(self, session: GcsSession) -> None:
        self.session = session
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=mavlink.MAV_COMP_ID_MISSIONPLANNER)
        self.reader = mavlink.MAVLink(None)
        self.reader.robust_parsing = True
        self.reached: list[int] = []
        self.texts: list[str] = []
        self.messages = 0

    def read(self, data: bytes) -> list:
        out = []
        for m in self.reader.parse_buffer(data) or []:
            self.messages += 1
            kind = m.get_type()
            if kind == "MISSION_ITEM_REACHED":
                self.reached.append(m.seq)
            elif kind == "STATUSTEXT":
                self.texts.append(m.text)
            out.append(m)
        return out

    def send(self, msg, now: float) -> list:
        return self.read(self.session.receive(msg.pack(self.mav), now))

    def command(self, now: float, cmd: int, *p: float) -> int:
        p = list(p) + [0.0] * (7 - len(p))
        acks = [m for m in self.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p), now)
                if m.get_type() == "COMMAND_ACK"]
        return acks[0].result if acks else -1

    def upload(self, items, now: float) -> int:
        reply = self.send(mavlink.MAVLink_mission_count_message(1, 1, len(items), 0), now)
        for _ in range(len(items) + 1):
            reqs = [m for m in reply if m.get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK")]
            if not reqs:
                return -1
            if reqs[0].get_type() == "MISSION_ACK":
                return reqs[0].type
            reply = self.send(items[reqs[0].seq].to_mission_item_int(1, 1, self.mav), now)
        return -1


@dataclass
class Sortie:
    name: str
    expected: set[int]
    start_s: float
    reached: list[int] = field(default_factory=list)
    cpu_airborne: list[float] = field(default_factory=list)  # CPU s per simulated second in the air
    end_s: float | None = None
    ok: bool = False
    why: str = ""
    reached_from: int = 0  # where this sortie's MISSION_ITEM_REACHED begin in Gcs.reached


@dataclass
class _Run:
    """The one aircraft and ground station of a soak, and what is measured across its sorties."""
    sim: Simulator
    ap: Autopilot
    ls: Lockstep
    hub: VehicleHub
    gcs: Gcs
    cpu: list[float] = field(default_factory=list)   # per simulated second in the air, all sorties
    wall: list[float] = field(default_factory=list)
    rss: list[tuple[float, int]] = field(default_factory=list)  # (simulated s, kB)
    next_rss: float = 0.0
    mode_changes: int = 0

    @property
    def steps_per_s(self) -> int:
        return round(1.0 / self.ls.exchange_dt)


def soak(sim_hours: float = 2.0, seed: int = 1, rss_bound_mb: float = 20.0, drift_bound: float | None = 1.3,
         progress=None) -> dict:
    """drift_bound None reports the loop timing without judging it: a short run on a shared machine
    has too few sorties for a CPU-time ratio to mean anything (the test suite's case)."""
    run = _start(seed)
    plans = missions(DEFAULT_HOME)
    sorties: list[Sortie] = []
    wall0 = time.perf_counter()
    while run.sim.time_s < sim_hours * 3600.0:
        name, items = plans[len(sorties) % len(plans)]
        s = _take_off(run, name, items)
        sorties.append(s)
        if s.why:  # refused on the ground: nothing flew
            break
        _fly(run, s)
        _land(run, s)
        if progress:
            progress(f"{s.start_s / 60:6.1f} min  {s.name:<10} {'ok' if s.ok else 'FAIL ' + s.why}  "
                     f"{len(set(s.reached) & s.expected)}/{len(s.expected)} waypoints, "
                     f"{(s.end_s - s.start_s):.0f} s")
        if not s.ok:
            break
    return _report(run, sorties, sim_hours, seed, time.perf_counter() - wall0, rss_bound_mb, drift_bound)


def _start(seed: int) -> _Run:
    wind = WindModel(random.Random(f"{seed}/wind"), WindModel.steady_from(4.0, 250.0), w20_mps=0.0)
    sim = Simulator(seed=seed, wind=wind)
    ap = Autopilot()
    ls = Lockstep(sim, ap)
    ls.record = False
    hub = VehicleHub(ap, 0.0)
    return _Run(sim, ap, ls, hub, Gcs(GcsSession(hub, 0.0, name="soak")))


def _take_off(run: _Run, name: str, items) -> Sortie:
    """A fresh battery, the mission uploaded, AUTO and armed, all through MAVLink; a sortie whose
    `why` says what was refused otherwise."""
    sim, gcs = run.sim, run.gcs
    if not sim.swap_battery():
        return Sortie(name, set(), sim.time_s, why="cannot swap the battery: not at rest")
    run.ls.run(3.0)
    now = sim.time_s
    expected = {it.seq for it in items if it.seq > 0 and it.command in NAV_COMMANDS}
    s = Sortie(name, expected, now, reached_from=len(gcs.reached))
    if gcs.upload(list(items), now) != mavlink.MAV_MISSION_ACCEPTED:
        s.why = "upload refused"
    elif gcs.command(now, mavlink.MAV_CMD_DO_SET_MODE, 1, M.AUTO) != 0 or \
            gcs.command(now, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) != 0:
        s.why = "AUTO/arm refused: " + "; ".join(gcs.texts[-3:])
    return s


def _fly(run: _Run, s: Sortie) -> None:
    """Simulated second after second until the aircraft disarms (landed), crashes or overstays."""
    interruptions = _Interruptions()
    next_heartbeat = s.start_s
    while True:
        _one_second(run, s)
        now = run.sim.time_s
        if now >= next_heartbeat:
            _heartbeat(run.gcs, now)
            next_heartbeat = now + 1.0
        _sample_memory(run, now)
        interruptions.step(run, set(run.gcs.reached[s.reached_from:]), now)
        if run.sim.crashed:
            s.why = f"crashed: {run.sim.truth().crash_reason}"
            return
        if not run.ap.armed:
            return
        if now - s.start_s > MAX_SORTIE_S:
            s.why = "sortie did not end"
            return


def _one_second(run: _Run, s: Sortie) -> None:
    """50 steps of physics, autopilot and telemetry; their CPU time counted when airborne."""
    cpu0, w0 = time.thread_time(), time.perf_counter()
    for _ in range(run.steps_per_s):
        run.ls.step()
        run.hub.collect()
        run.gcs.read(run.gcs.session.stream(run.sim.time_s))
    if not run.sim.held and -run.sim.x[2] > 5.0:
        s.cpu_airborne.append(time.thread_time() - cpu0)
        run.cpu.append(s.cpu_airborne[-1])
        run.wall.append(time.perf_counter() - w0)


def _sample_memory(run: _Run, now: float) -> None:
    if now >= run.next_rss:  # once a simulated minute
        run.next_rss = now + 60.0
        v = rss_kb()
        if v is not None:
            run.rss.append((now, v))


def _heartbeat(gcs: Gcs, now: float) -> None:
    """The ground station's 1 Hz heartbeat, and the vehicle's wall-time duties answering it."""
    gcs.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                               0, 0, mavlink.MAV_STATE_ACTIVE, 3), now)
    gcs.read(gcs.session.tick(now))


@dataclass
class _Interruptions:
    """Every sortie is interrupted twice and resumed in AUTO: LOITER for 20 s once waypoint 2 is
    reached, then (still in AUTO) GUIDED to a point for 25 s once waypoint 4 is."""
    resume_at: float | None = None
    done: set[str] = field(default_factory=set)

    def step(self, run: _Run, reached: set[int], now: float) -> None:
        gcs = run.gcs
        if self.resume_at is not None and now >= self.resume_at:
            gcs.command(now, mavlink.MAV_CMD_DO_SET_MODE, 1, M.AUTO)
            self.resume_at = None
        elif 2 in reached and "loiter" not in self.done:
            self.done.add("loiter")
            gcs.command(now, mavlink.MAV_CMD_DO_SET_MODE, 1, M.LOITER)
            self.resume_at = now + 20.0
        elif 4 in reached and "guided" not in self.done and run.ap.mode == M.AUTO:
            self.done.add("guided")
            lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, 150.0, 150.0, 0.0)
            gcs.send(mavlink.MAVLink_command_int_message(
                1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_DO_REPOSITION, 0, 0,
                -1, 0, 0, math.nan, int(lat * 1e7), int(lon * 1e7), 70.0), now)
            self.resume_at = now + 25.0
        else:
            return
        run.mode_changes += 1


def _land(run: _Run, s: Sortie) -> None:
    """The sortie's end: its waypoints reached against those expected."""
    s.end_s = run.sim.time_s
    s.reached = run.gcs.reached[s.reached_from:]
    missing = s.expected - set(s.reached)
    if not s.why and missing:
        s.why = f"waypoints not reached: {sorted(missing)}"
    s.ok = not s.why


def _report(run: _Run, sorties: list[Sortie], hours: float, seed: int, wall_s: float, rss_bound_mb: float,
            drift_bound: float | None) -> dict:
    sim_s, rss = run.sim.time_s, run.rss
    # memory: the first sortie allocates what the run needs (caches, plans, pymavlink tables)
    after_first = [v for t, v in rss if sorties and sorties[0].end_s is not None and t >= sorties[0].end_s]
    growth_mb = ((max(after_first) - after_first[0]) / 1024.0) if after_first else None
    repeats = _drift_by_mission(sorties)
    sortie_drift = max(repeats.values()) if repeats else None
    failures = [f"sortie {i + 1} ({s.name}): {s.why}" for i, s in enumerate(sorties) if not s.ok]
    if sim_s < hours * 3600.0 - MAX_SORTIE_S and not failures:
        failures.append(f"stopped at {sim_s:.0f} s of {hours * 3600:.0f}")
    if growth_mb is None or growth_mb > rss_bound_mb:
        failures.append(f"memory grew {growth_mb} MB (bound {rss_bound_mb} MB)")
    if drift_bound is not None and (sortie_drift is None or sortie_drift > drift_bound):
        failures.append(f"loop time drifted: last/first sortie of a mission {repeats} (bound x{drift_bound})")
    return {
        "sim_hours": sim_s / 3600.0, "seed": seed, "wall_s": wall_s, "sorties": len(sorties),
        "sorties_ok": sum(s.ok for s in sorties), "waypoints_expected": sum(len(s.expected) for s in sorties),
        "waypoints_reached": sum(len(set(s.reached) & s.expected) for s in sorties),
        "mode_changes": run.mode_changes, "telemetry_messages": run.gcs.messages,
        "rss_start_mb": (rss[0][1] / 1024.0) if rss else None,
        "rss_after_first_sortie_mb": (after_first[0] / 1024.0) if after_first else None,
        "rss_max_mb": (max(v for _, v in rss) / 1024.0) if rss else None, "rss_growth_mb": growth_mb,
        "rss_bound_mb": rss_bound_mb, "cpu_per_sim_s": _decile_drift(run.cpu),
        "wall_per_sim_s": _decile_drift(run.wall),
        "drift_last_over_first_sortie": repeats, "drift": sortie_drift,
        "drift_bound": drift_bound, "passed": not failures, "failures": failures,
    }


def _drift_by_mission(sorties: list[Sortie]) -> dict[str, float]:
    """For each mission flown more than once: median loop time of its last sortie over its first."""
    by_name: dict[str, list[Sortie]] = {}
    for s in sorties:
        if s.cpu_airborne:
            by_name.setdefault(s.name, []).append(s)
    return {name: statistics.median(ss[-1].cpu_airborne) / statistics.median(ss[0].cpu_airborne)
            for name, ss in by_name.items() if len(ss) > 1}


def _decile_drift(xs: list[float]) -> dict | None:
    """The median of the last tenth over that of the first (None under 20 samples)."""
    n = max(1, len(xs) // 10)
    if len(xs) < 20:
        return None
    first, last = statistics.median(xs[:n]), statistics.median(xs[-n:])
    return {"first_ms": 1000 * first, "last_ms": 1000 * last, "ratio": last / first}


def text(r: dict) -> str:
    c, w = r["cpu_per_sim_s"] or {}, r["wall_per_sim_s"] or {}
    lines = [
        f"simulated {r['sim_hours']:.2f} h in {r['wall_s']:.0f} s wall: {r['sorties_ok']}/{r['sorties']} sorties, "
        f"waypoints {r['waypoints_reached']}/{r['waypoints_expected']}, {r['mode_changes']} mode changes, "
        f"{r['telemetry_messages']} telemetry messages read",
        f"memory: RSS {r['rss_after_first_sortie_mb']:.1f} MB after the first sortie, max {r['rss_max_mb']:.1f} MB "
        f"(growth {r['rss_growth_mb']:.2f} MB, bound {r['rss_bound_mb']:g})" if r["rss_growth_mb"] is not None
        else "memory: no samples",
        "loop time per simulated second in the air: last/first sortie of a mission "
        + ", ".join(f"{k} x{v:.3f}" for k, v in r["drift_last_over_first_sortie"].items())
        + (f" (bound x{r['drift_bound']})" if r["drift_bound"] is not None else " (not judged)")
        + f"; first/last tenth of the run: CPU {c.get('first_ms', 0):.1f} -> {c.get('last_ms', 0):.1f} ms, "
        f"wall {w.get('first_ms', 0):.1f} -> {w.get('last_ms', 0):.1f} ms",
        "PASSED" if r["passed"] else "FAILED: " + "; ".join(r["failures"]),
    ]
    return "\n".join(lines)
