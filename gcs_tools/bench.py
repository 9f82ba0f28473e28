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
    udp = [udp_factor(min(seconds, 60.0) / 6.0) for _ in range(repeats)]
    return {"in_process_realtime_factor": statistics.median(factors),
            "in_process_realtime_factor_all": factors,
            "physics_only_realtime_factor": phys["realtime_factor"],
            "udp_realtime_factor": statistics.median(udp), "udp_realtime_factor_all": udp,
            "physics_rate_hz": phys["physics_rate_hz"], "exchange_rate_hz": 50.0,
            "simulated_s_per_repeat": seconds, "repeats": repeats,
            "scenario": "hand launch, then laps of a 300 m square (DO_JUMP), calm air"}


def udp_factor(wall_s: float = 10.0) -> float:
    """The two processes in lockstep over UDP: simulated seconds per wall second while flying."""
    import tempfile

    from autopilot import modes as M
    from .client import Client
    from .stack import Stack, free_port

    gcs, hil = free_port(), free_port()
    with tempfile.TemporaryDirectory() as state, Stack("max", [f"udpin:127.0.0.1:{gcs}"], [], state,
                                                        hil_port=hil, quiet=True):
        c = Client(f"udpout:127.0.0.1:{gcs}")
        c.upload(list(square(DEFAULT_HOME, laps=50, land=False)))
        c.set_mode(M.AUTO)
        c.arm()
        first = c.latest("GLOBAL_POSITION_INT")
        t0 = time.monotonic()
        time.sleep(wall_s)
        last = c.latest("GLOBAL_POSITION_INT")
        wall = time.monotonic() - t0
        c.close()
    return (last.time_boot_ms - first.time_boot_ms) / 1000.0 / wall
