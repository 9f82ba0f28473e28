"""How many vehicles this machine flies in real time: N simulator-autopilot pairs at --speedup 1,
each flying laps of a square in AUTO, their control loops timed by the autopilots themselves.

    python benchmarks/fleet_scale.py                    # N = 1, 2, 5, 10, 20; 100 s each
    python benchmarks/fleet_scale.py --counts 1,4

Per N it prints the worst vehicle's control-period p99 (the nominal period is 20 ms; "real time"
here is a p99 within 2 ms of it), the median p50, the HIL frames an autopilot estimated from but
could not fly because a newer one was queued (an exchange lost to lag) and the frames the
simulators had to resend, summed over the fleet, and the fleet's CPU use (100 % = one core).
The fleet is laid out and clocked as `uav-gcs up --count N` runs it (harness.fleet.plan, one
shared clock for two or more; `--own-clocks`: each simulator paces itself); each autopilot
writes its own `--stats` on exit, whose percentiles cover its last 5000 periods: 100 s, so the
default window is the flight alone, not the fleet's start-up.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

from analysis.bench import cpu_seconds
from autopilot import modes as M
from gcs_tools.client import Client
from harness.fleet import plan, shared_clock
from harness.plan import square
from harness.stack import Stack, free_port
from sitl.simulator import DEFAULT_HOME

NOMINAL_MS = 20.0
REAL_TIME_MARGIN_MS = 2.0


def fleet_run(count: int, seconds: float, own_clocks: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as state:
        base_gcs, base_hil = free_port(), free_port()
        vehicles = plan(count, [f"udpin:127.0.0.1:{base_gcs}"], base_hil, state, [], sysid_start=1)
        stacks, clients = [], []
        clock = None if own_clocks else shared_clock(count, "1")
        clock_args = [] if clock is None else ["--clock", clock.url]
        try:
            for v in vehicles:
                os.makedirs(v.state_dir, exist_ok=True)
                stacks.append(Stack("1", v.gcs, v.sim_args + clock_args, v.state_dir, v.hil_port, quiet=True, wait=False,
                                    sysid=v.sysid, autopilot_args=["--stats", os.path.join(v.state_dir, "stats.json")]))
            for s in stacks:
                s.wait_ready(60.0 + 10.0 * count)
            for v, s in zip(vehicles, stacks):
                c = Client(s.served_url(), sysid=v.sysid, connect_timeout=60.0)
                c.wait_ready(60.0)
                c.upload(list(square(DEFAULT_HOME, side=400, laps=50, land=False)))
                c.set_mode(M.AUTO)
                c.arm()
                clients.append(c)
            for c in clients:
                c.close()   # (no ground station is needed to fly; FS_GCS_ENABL is 0)
            cpu0 = sum(cpu_seconds(p.pid) or 0.0 for s in stacks for p in (s.sim, s.autopilot))
            time.sleep(seconds)
            cpu = sum(cpu_seconds(p.pid) or 0.0 for s in stacks for p in (s.sim, s.autopilot)) - cpu0
        finally:
            for s in stacks:
                s.stop()
            if clock is not None:
                clock.stop()
        stats = [json.loads(open(os.path.join(v.state_dir, "stats.json")).read()) for v in vehicles]
    p99 = max(st["period_p99_ms"] for st in stats)
    lost = sum(st["hil_frames_caught_up"] for st in stats)
    return {"vehicles": count, "period_p99_ms_worst": p99,
            "period_p50_ms_median": sorted(st["period_p50_ms"] for st in stats)[count // 2],
            "hil_frames_caught_up": lost, "hil_repeats": sum(st["hil_repeats"] for st in stats),
            "missed_deadlines": sum(st["missed_deadlines"] for st in stats),
            "cpu_pct": 100.0 * cpu / seconds, "shared_clock": clock is not None,
            "real_time": p99 <= NOMINAL_MS + REAL_TIME_MARGIN_MS and lost == 0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", default="1,2,5,10,20")
    ap.add_argument("--seconds", type=float, default=100.0, help="at least 100: the stats' window")
    ap.add_argument("--own-clocks", action="store_true", help="no shared clock: each simulator paces itself")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = [fleet_run(int(n), a.seconds, a.own_clocks) for n in a.counts.split(",")]
    if a.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"{os.cpu_count()} cores; each N flies {a.seconds:g} s of laps at 1x after the fleet has started")
    print("| vehicles | control period p99, worst vehicle (ms) | p50, median vehicle (ms) | exchanges lost to lag | "
          "simulator resends | CPU (% of one core) | real time |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['vehicles']} | {r['period_p99_ms_worst']:.1f} | {r['period_p50_ms_median']:.1f} | "
              f"{r['hil_frames_caught_up']} | {r['hil_repeats']} | {r['cpu_pct']:.0f} | {'yes' if r['real_time'] else 'no'} |")


if __name__ == "__main__":
    main()
