"""Closed-loop speed: simulated seconds per wall second of physics + sensors + autopilot + MAVLink
encoding, flying a mission in-process in lockstep; beside it the flight model alone."""
from __future__ import annotations

import statistics
import time

from sitl.bench import bench as physics_bench
from sitl.simulator import DEFAULT_HOME

from .inprocess import fly
from .plan import square


def bench(seconds: float = 120.0, repeats: int = 3) -> dict:
    items = square(DEFAULT_HOME, laps=10, land=False)
    factors = []
    for k in range(repeats):
        f = fly(items, seed=k, max_s=seconds, record=False)
        factors.append(f.sim_s / f.wall_s)
    phys = physics_bench(seconds=min(seconds, 20.0), repeats=repeats)
    return {"in_process_realtime_factor": statistics.median(factors),
            "in_process_realtime_factor_all": factors,
            "physics_only_realtime_factor": phys["realtime_factor"],
            "physics_rate_hz": phys["physics_rate_hz"], "exchange_rate_hz": 50.0,
            "simulated_s_per_repeat": seconds, "repeats": repeats,
            "scenario": "hand launch, then laps of a 300 m square (DO_JUMP), calm air"}
