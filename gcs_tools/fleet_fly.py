"""`uav-gcs fly FILE... --count N`: a mission per vehicle of a fleet, flown together, reported per
vehicle and for the fleet.

One file for N vehicles: each flies it moved to its own home, laid out as `uav-gcs up --count N`
lays a fleet out (harness.fleet.layout: 20 m apart abreast, or a swarm file), so the tracks are
the same shape side by side; N files: vehicle i flies file i from its own home. Vehicle i has
system id SYSID_START + i and seed SEED + i (other noise and gusts each, as `up` gives them), and
its own simulator-autopilot pair; all N fly at once, each in a thread of this process following
its own link. They share one simulated clock (harness/clock.py): no simulator steps ahead of
another, so the fleet's flights happen at the same simulated times, at `--speedup max` as at N x
real time.
"""
from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

from harness.fleet import DEFAULT_HOME_OFFSET, Offset, check_count, layout
from uavmath.geodesy import Home, ned_to_geodetic

from . import missionfile


def moved(plan: missionfile.Plan, offset: Offset) -> missionfile.Plan:
    """The plan with every located item (home, waypoints, fence vertices, rally points) moved by
    the offset's metres east, north and up; items at 0, 0 ("here") stay where they are."""
    def move(items, with_home: bool):
        out = []
        for it in items:
            if not it.placed:
                out.append(it)
                continue
            lat, lon, _ = ned_to_geodetic(Home(it.lat_deg, it.lon_deg, 0.0), offset.north_m, offset.east_m, 0.0)
            up = offset.up_m if with_home and it.seq == 0 else 0.0   # (home's altitude is AMSL; the rest relative)
            out.append(replace(it, lat_deg=lat, lon_deg=lon, alt_m=it.alt_m + up))
        return out
    return missionfile.Plan(move(plan.mission, True), move(plan.fence, False), move(plan.rally, False))


@dataclass
class Assignment:
    """What vehicle `index` flies, and in what conditions (its file's [conditions] and [params])."""
    index: int
    sysid: int
    path: Path
    plan: missionfile.Plan
    seed: int | None
    wind: tuple | None = None
    max_sim_s: float = 1800.0
    params: dict = field(default_factory=dict)
    doc: dict = field(default_factory=dict)   # its expectations (--check), empty without


def assign(paths: list[Path], count: int, sysid_start: int = 1, seed: int | None = 0,
           step: tuple[float, float] = DEFAULT_HOME_OFFSET, swarm=None) -> list[Assignment]:
    """Each vehicle's plan (ValueError naming what does not fit: a file count that is neither 1
    nor N, system ids beyond 255; MissionFileError for a file the vehicle would refuse)."""
    check_count(count, sysid_start)
    if len(paths) not in (1, count):
        raise ValueError(f"{len(paths)} mission files for --count {count}: give one (moved to each home) or {count}")
    plans = [missionfile.load(p) for p in paths]
    offsets = layout(count, step, swarm)
    out = []
    for i in range(count):
        if len(paths) == 1:
            path, plan = paths[0], moved(plans[0], offsets[i])
        else:
            path, plan = paths[i], plans[i]
        out.append(Assignment(i, sysid_start + i, path, plan, None if seed is None else seed + i))
    return out


def expecting(a: Assignment, doc: dict, wind=None, seed: int | None = None, extra=None) -> Assignment:
    """Vehicle `a` flies under its file's expectations as a single `fly --check` does: the
    [conditions] (wind, the time limit, the seed plus the vehicle's index: each its own noise) and
    the [params]; a wind or seed given here wins, and `extra` parameters go over the file's."""
    from .fly import vehicle_params
    cond = doc.get("conditions", {})
    a.doc = doc
    a.wind = wind if wind is not None else cond.get("wind")
    if seed is None and cond.get("seed") is not None:
        a.seed = cond["seed"] + a.index
    a.max_sim_s = cond.get("max_sim_s", 1800.0)
    a.params = {**vehicle_params(doc), **(extra or {})}
    return a


def judged(assignments: list[Assignment], reports: list) -> tuple[list[dict], bool]:
    """Each vehicle's report with its check failures (against its own expectations), and whether
    the fleet passed: every vehicle completed (unless its file expects otherwise) and met them."""
    from .fly import check
    vehicles, passed = [], True
    for a, r in zip(assignments, reports):
        d = {"sysid": a.sysid, **r.as_dict()}
        if a.doc:
            d["check_failures"] = check(r, a.doc)
        ok = r.completed if "completed" not in a.doc.get("expect", {}) else True
        passed &= ok and not d.get("check_failures")
        vehicles.append(d)
    return vehicles, passed


def fly_fleet(assignments: list[Assignment], speedup: str = "max", progress=None) -> list:
    """Fly every assignment at once; the reports in vehicle order (a vehicle whose flight raised
    has its error in `end_reason` and completed False: the others fly on)."""
    from harness.fleet import shared_clock
    from .fly import Report, fly
    clock = shared_clock(len(assignments), speedup)
    clock_args = [] if clock is None else ["--clock", clock.url]

    def one(a: Assignment):
        say = None if progress is None else (lambda line: progress(f"[{a.sysid}] {line}"))
        try:
            return fly(a.path, speedup, a.wind, a.seed, max_sim_s=a.max_sim_s, progress=say, params=a.params,
                       plan=a.plan, sysid=a.sysid, sim_args=clock_args)
        except (RuntimeError, ValueError, OSError) as e:
            r = Report(mission=str(a.path))
            r.end_reason = f"error: {e}"
            return r

    try:
        with ThreadPoolExecutor(max_workers=len(assignments)) as pool:
            return list(pool.map(one, assignments))
    finally:
        if clock is not None:
            clock.stop()


def fleet_summary(assignments: list[Assignment], reports: list) -> dict:
    """The fleet's figures: how many completed, crashed, landed; the worst of each vehicle's."""
    def worst(key):
        figures = [r.estimation.get(key[11:]) if key.startswith("estimation.") else getattr(r, key) for r in reports]
        vals = [v for v in figures if isinstance(v, float) and math.isfinite(v)]
        return max(vals) if vals else None
    return {
        "vehicles": len(reports),
        "completed": sum(r.completed for r in reports),
        "crashed": sum(r.crashed for r in reports),
        "landed": sum(r.landed for r in reports),
        "all_completed": all(r.completed for r in reports),
        "xtrack_rms_m_worst": worst("xtrack_rms_m"),
        "capture_worst_m_worst": worst("capture_worst_m"),
        "alt_err_rms_m_worst": worst("alt_err_rms_m"),
        "position_err_max_m_worst": worst("estimation.position_err_max_m"),
        "sim_time_s_max": worst("sim_time_s"),
        "wall_time_s": worst("wall_time_s"),
        "sysids": [a.sysid for a in assignments],
    }
