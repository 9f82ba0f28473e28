"""Closed-loop speed: simulated seconds per wall second of physics + sensors + autopilot + MAVLink
encoding, flying a mission in-process in lockstep; beside it the flight model alone."""
from __future__ import annotations

import statistics
import time

from sitl import jit
from sitl.bench import bench as physics_bench
from sitl.simulator import DEFAULT_HOME

from harness.inprocess import fly
from harness.plan import square

EXCHANGE_S = 0.02  # the lockstep exchange step (Lockstep's default 50 Hz)


def bench(seconds: float = 120.0, repeats: int = 3) -> dict:
    items = square(DEFAULT_HOME, laps=10, land=False)
    factors = []
    fly(items, seed=0, max_s=2.0, record=False)  # loads the compiled kernels before anything is timed
    for k in range(repeats):
        f = fly(items, seed=k, max_s=seconds, record=False)
        factors.append(f.sim_s / f.wall_s)
    phys = physics_bench(seconds=min(seconds, 20.0), repeats=repeats)
    udp = [udp_factor(min(seconds, 60.0) / 6.0) for _ in range(repeats)]
    rt = realtime_report()
    fly_run = fly_factor()
    mc = montecarlo_rate()
    jsb = phys.get("jsbsim_c172x_realtime_factor")
    exchange_us = 1e6 * EXCHANGE_S / statistics.median(factors)
    codec = mavlink_cost()
    return {**rt, "in_process_realtime_factor": statistics.median(factors),
            # Where an exchange's time goes: the MAVLink codec alone, on the frames this mission exchanges.
            "in_process_exchange_us": exchange_us, "mavlink_us_per_exchange": codec,
            "mavlink_share_of_exchange": codec["total"] / exchange_us,
            "fly": fly_run, "montecarlo": mc,
            "in_process_realtime_factor_all": factors,
            "physics_only_realtime_factor": phys["realtime_factor"],
            "physics_compiled": jit.ENABLED,
            # JSBSim's C++ model alone, timed in the same run (None unless pip install '.[bench]')
            "jsbsim_c172x_realtime_factor": jsb,
            "in_process_vs_jsbsim": None if jsb is None else statistics.median(factors) / jsb,
            "udp_realtime_factor": statistics.median(udp), "udp_realtime_factor_all": udp,
            "physics_rate_hz": phys["physics_rate_hz"], "exchange_rate_hz": 1.0 / EXCHANGE_S,
            "simulated_s_per_repeat": seconds, "repeats": repeats,
            "scenario": "hand launch, then laps of a 300 m square (DO_JUMP), calm air"}


def mavlink_cost(seconds: float = 30.0, passes: int = 5) -> dict:
    """The MAVLink codec's share of an exchange, measured on the real traffic: fly the bench
    mission in lockstep recording every datagram both ways, then time parsing them again
    (`decode`) and packing their messages again (`pack`), per exchange, median of `passes`: with
    the codec the links use (uavlink.wire, pymavlink for what it does not take) and with
    pymavlink's alone, beside it. Hot caches and no flight logic in between: a lower bound of
    what the loop pays."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from uavlink import wire
    from uavlink.datagrams import reset_parser

    datagrams: list[bytes] = []
    answers: list[bytes] = []

    def recording(link, name, into):
        original = getattr(link, name)

        def record(*args):
            out = original(*args)
            into.append(out)
            return out
        setattr(link, name, record)  # on this instance only

    def install(ls) -> bool:  # fly()'s stop_when, called after each step: wrap the links once
        if not hasattr(ls, "_recording"):
            ls._recording = True
            recording(ls.sim_link, "frames", datagrams)
            recording(ls.ap_link, "actuator_frame", answers)
        return False
    fly(square(DEFAULT_HOME, laps=10, land=False), seed=0, max_s=seconds, record=False, stop_when=install)
    exchanges = len(answers)
    datagrams += answers
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    packer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    messages = []
    for d in datagrams:
        reset_parser(parser)
        messages += parser.parse_buffer(d) or []

    def timed(work) -> float:
        runs = []
        for _ in range(passes):
            t0 = time.perf_counter()
            work()
            runs.append(time.perf_counter() - t0)
        return 1e6 * statistics.median(runs) / exchanges

    def pymavlink_decode():
        for d in datagrams:
            reset_parser(parser)
            parser.parse_buffer(d)

    def pymavlink_pack():
        for m in messages:
            m.pack(packer)

    def wire_decode():
        for d in datagrams:
            wire.parse(parser, d)

    def wire_pack():
        for m in messages:
            wire.pack(packer, m)
    decode, pack = timed(wire_decode), timed(wire_pack)
    py_decode, py_pack = timed(pymavlink_decode), timed(pymavlink_pack)
    return {"decode": decode, "pack": pack, "total": decode + pack,
            "pymavlink_decode": py_decode, "pymavlink_pack": py_pack, "pymavlink_total": py_decode + py_pack,
            "messages_per_exchange": len(messages) / exchanges}


def fly_factor(mission: str = "missions/survey_lawnmower.waypoints") -> dict:
    """`uav-gcs fly MISSION --speedup max` as a user runs it: simulated seconds of the flight per
    wall second from the call to the report, the two processes' start-up and shutdown included."""
    from pathlib import Path

    from gcs_tools.fly import fly as fly_mission
    path = Path(__file__).resolve().parent.parent / mission
    t0 = time.monotonic()
    report = fly_mission(path, "max")
    wall = time.monotonic() - t0
    return {"mission": mission, "sim_s": report.sim_time_s, "wall_s": wall, "completed": report.completed,
            "realtime_factor": report.sim_time_s / wall}


def montecarlo_rate(runs: int = 40, workers: int = 2) -> dict:
    """Step-response Monte Carlo runs (`uav-gcs montecarlo`'s default scenario) per wall second on
    `workers` local processes, the pool's start-up included, and what 1000 runs take at that rate."""
    from analysis.montecarlo import campaign_for, run_campaign
    t0 = time.monotonic()
    records = run_campaign(campaign_for("step-response"), runs, workers=workers)
    wall = time.monotonic() - t0
    return {"runs": runs, "workers": workers, "wall_s": wall, "failed": sum(not r.get("ok") for r in records),
            "runs_per_s": runs / wall, "projected_1000_runs_s": 1000.0 * wall / runs}


def udp_factor(wall_s: float = 10.0) -> float:
    """The two processes in lockstep over UDP: simulated seconds per wall second while flying."""
    import tempfile

    from autopilot import modes as M
    from gcs_tools.client import Client
    from harness.stack import Stack, free_port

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


def realtime_report(wall_s: float = 20.0) -> dict:
    """The two processes at 1x flying a mission: control-loop period p50/p99 (wall time between
    autopilot steps; nominal 20 ms) and CPU per process (CPU seconds over the run, start-up
    included, per wall second of flight)."""
    import json
    import os
    import tempfile

    from autopilot import modes as M
    from gcs_tools.client import Client
    from harness.stack import Stack, free_port

    gcs, hil = free_port(), free_port()
    with tempfile.TemporaryDirectory() as state:
        stats = os.path.join(state, "stats.json")
        stack = Stack("1", [f"udpin:127.0.0.1:{gcs}"], [], state, hil_port=hil, quiet=True,
                      autopilot_args=["--stats", stats])
        try:
            c = Client(f"udpout:127.0.0.1:{gcs}")
            c.wait("GLOBAL_POSITION_INT", 10)
            c.upload(list(square(DEFAULT_HOME, laps=50, land=False)))
            c.set_mode(M.AUTO)
            c.arm()
            t0 = time.monotonic()
            while time.monotonic() - t0 < wall_s:
                c.wait("HEARTBEAT", 1.0)
            sim_cpu = cpu_seconds(stack.sim.pid)
            c.close()
        finally:
            stack.stop()
        ap = json.loads(open(stats).read())
    return {"realtime_1x": {"control_period_p50_ms": ap["period_p50_ms"], "control_period_p99_ms": ap["period_p99_ms"],
                            "control_steps": ap["steps"], "wall_s": wall_s,
                            "autopilot_cpu_pct": 100.0 * ap["cpu_s"] / wall_s,
                            "simulator_cpu_pct": None if sim_cpu is None else 100.0 * sim_cpu / wall_s}}


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of a live process (Linux /proc)."""
    import os
    try:
        fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None
