"""Fly a mission in-process in lockstep and measure it (tests, benchmarks, comparisons)."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

from autopilot import modes as M
from autopilot.params import Params
from autopilot.mission import MISSION
from autopilot.vehicle import Autopilot
from sitl.simulator import Simulator
from sitl.wind import WindModel

from .lockstep import Lockstep


@dataclass
class Flight:
    lockstep: Lockstep
    wall_s: float
    sim_s: float

    @property
    def ap(self) -> Autopilot:
        return self.lockstep.ap

    @property
    def sim(self) -> Simulator:
        return self.lockstep.sim


def fly(items, params: Params | None = None, seed: int = 0, wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
        max_s: float = 1800.0, sim: Simulator | None = None, battery_charge: float = 1.0,
        record: bool = True) -> Flight:
    """Upload `items`, arm in AUTO and fly until disarmed, crashed or max_s of simulated time.
    wind = (speed m/s, from deg, W20 turbulence m/s)."""
    import random
    if sim is None:
        speed, from_deg, w20 = wind
        wm = WindModel(random.Random(f"{seed}/wind"), WindModel.steady_from(speed, from_deg), w20_mps=w20)
        sim = Simulator(seed=seed, wind=wm, battery_charge=battery_charge)
    ap = Autopilot(params or Params())
    problems = ap.plans.replace(MISSION, items)
    if problems:
        raise ValueError("mission refused: " + "; ".join(str(p) for p in problems))
    ls = Lockstep(sim, ap)
    ls.record = record
    ls.run(1.0)
    ok, why = ap.set_mode(M.AUTO)
    if not ok:
        raise RuntimeError(why)
    ok, why = ap.arm()
    if not ok:
        raise RuntimeError(why)
    t0 = time.perf_counter()
    ls.run(max_s, until=lambda l: not l.ap.armed or l.sim.crashed)
    return Flight(ls, time.perf_counter() - t0, sim.time_s)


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
