"""Hand launches of a mission, armed at many moments of a gusty wind: how many crash, the least
height after the throw, the time to 38 m. A ground station's arm lands at any moment, so a
mission test in turbulence is only as steady as its worst launch moment.

    python benchmarks/launch_sweep.py                      # missions/strong_wind, 8 m/s W20 7.7
    python benchmarks/launch_sweep.py --wind 8,250,15 --seeds 9-12 --moments 10
    PYTHONPATH=/path/to/other/checkout python benchmarks/launch_sweep.py   # the same on another version

Each flight: seed s, armed after 1.0 + 0.1 k s at rest (k = 0..moments-1), flown 30 s.
"""
import argparse
import statistics

from gcs_tools import missionfile
from harness import inprocess


def launch(plan, seed: int, delay: float, wind) -> tuple[bool, float, float | None, str | None]:
    """(crashed, least height after the first 0.6 s, time to 38 m or None, crash reason)."""
    seen = {"t0": None, "low": float("inf"), "up": None}

    def watch(ls):
        t, h = ls.sim.time_s, -ls.sim.truth().pos_ned[2]
        seen["t0"] = seen["t0"] if seen["t0"] is not None else t
        if seen["up"] is None:
            if t - seen["t0"] > 0.6:
                seen["low"] = min(seen["low"], h)
            if h >= 38.0:
                seen["up"] = t - seen["t0"]
        return False
    f = inprocess.fly(plan.mission, seed=seed, wind=wind, max_s=30.0, record=False, stop_when=watch,
                      arm_after_s=delay)
    return f.sim.crashed, seen["low"], seen["up"], f.sim.crash_reason


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default="missions/strong_wind.waypoints")
    ap.add_argument("--wind", default="8,250,7.7", help="speed m/s, from deg, W20 m/s")
    ap.add_argument("--seeds", default="9-20", help="first-last")
    ap.add_argument("--moments", type=int, default=10, help="launch moments per seed")
    a = ap.parse_args()
    wind = tuple(float(v) for v in a.wind.split(","))
    first, last = (int(v) for v in a.seeds.split("-"))
    plan = missionfile.load(a.mission)
    crashes, lows, ups, n = [], [], [], 0
    for seed in range(first, last + 1):
        for k in range(a.moments):
            crashed, low, up, why = launch(plan, seed, 1.0 + 0.1 * k, wind)
            n += 1
            if crashed:
                crashes.append(f"seed {seed} armed at {1.0 + 0.1 * k:.1f} s: {why}")
            else:
                lows.append(low)
                ups.append(up if up is not None else float("inf"))
    print(f"{a.mission}, wind {a.wind}: {len(crashes)} of {n} launches crashed")
    for c in crashes:
        print("  " + c)
    if lows:
        print(f"least height after the throw: min {min(lows):.2f} m, median {statistics.median(lows):.2f} m; "
              f"time to 38 m: median {statistics.median(ups):.1f} s, max {max(ups):.1f} s")


if __name__ == "__main__":
    main()
