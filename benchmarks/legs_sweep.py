"""A mission flown in-process (lockstep, the EKF on) for several seeds and arm moments: per flight,
the mean and worst middle-80 % cross-track RMS of its long legs (turns left out) and the worst
capture, measured on the truth with gcs_tools/legs.py. `uav-gcs fly` measures one two-process
flight on the vehicle's estimate; this shows how much a figure moves with the seed and with the
moment the arm lands.

    python benchmarks/legs_sweep.py missions/survey_narrow.waypoints --wind 8,270,1 --seeds 0-4 --moments 6

Each flight: seed s, armed after 1.0 + 0.37 k s at rest (k = 0..moments-1), at the file's home.
"""
import argparse
import statistics

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from gcs_tools import legs as L
from gcs_tools import missionfile
from gcs_tools.fly import nav_positions
from harness import inprocess
from harness.takeoff_first import needs_takeoff_first
from uavmath.geodesy import Home

LONG_LEG_M = 250.0


def flight_legs(plan, seed: int, arm_after_s: float, wind) -> tuple[list[L.Leg], bool]:
    sim = inprocess.simulator(seed, wind, home=Home(*plan.home))
    f = inprocess.fly(plan.mission, sim=sim, seed=seed, wind=wind, max_s=3600.0, stop_when=inprocess.Watch(),
                      arm_after_s=arm_after_s)
    track = [(s.t, s.pos[0], s.pos[1], -s.pos[2], s.xtrack, s.current if s.armed and s.mode == M.AUTO else None)
             for s in f.lockstep.log]
    waypoints = {it.seq for it in plan.mission if it.command == mavlink.MAV_CMD_NAV_WAYPOINT}
    legs = L.legs_flown(track, nav_positions(plan, f.sim.home), waypoints, turn_radius=f.ap.params["NAV_TURN_RAD"])
    return legs, f.sim.crashed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mission")
    ap.add_argument("--wind", default="0,0,0", help="speed m/s, from deg, W20 m/s")
    ap.add_argument("--seeds", default="0-2", help="first-last")
    ap.add_argument("--moments", type=int, default=3, help="arm moments per seed")
    a = ap.parse_args()
    wind = tuple(float(v) for v in a.wind.split(","))
    first, last = (int(v) for v in a.seeds.split("-"))
    plan = missionfile.load(a.mission)
    if needs_takeoff_first(plan.mission):
        raise SystemExit(f"{a.mission}: no NAV_TAKEOFF first (uav-gcs fly takes off in TAKEOFF mode); not swept here")
    worsts = []
    for seed in range(first, last + 1):
        for k in range(a.moments):
            moment = 1.0 + 0.37 * k
            legs, crashed = flight_legs(plan, seed, moment, wind)
            long = [g for g in legs if not g.as_turn and g.length_m >= LONG_LEG_M and g.mid_rms_m is not None]
            if crashed or not long:
                print(f"seed {seed} armed at {moment:.2f} s: {'crashed' if crashed else 'no long leg flown'}")
                continue
            worst = max(long, key=lambda g: g.mid_rms_m)
            capture = L.summarise(legs).capture_worst_m
            worsts.append(worst.mid_rms_m)
            print(f"seed {seed} armed at {moment:.2f} s: mid-80 % RMS mean {statistics.mean(g.mid_rms_m for g in long):.2f} m, "
                  f"worst {worst.mid_rms_m:.2f} m ({worst.from_seq}>{worst.to_seq}), worst capture "
                  f"{'never' if capture is None else f'{capture:.0f} m'}", flush=True)
    if worsts:
        print(f"worst leg over {len(worsts)} flights: median {statistics.median(worsts):.2f} m, max {max(worsts):.2f} m")


if __name__ == "__main__":
    main()
