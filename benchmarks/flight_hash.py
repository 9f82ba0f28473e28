"""Digests of whole in-process flights (harness/flight_digest.py): two checkouts, or a change,
fly bit for bit the same when every line matches:

    PYTHONPATH=/path/to/checkout python benchmarks/flight_hash.py [seconds]

UAV_SITL_JIT=0 UAV_EKF_JIT=0 in the environment fly the uncompiled kernels (the same digests)."""
import sys

from gcs_tools import missionfile
from harness.flight_digest import flight_digest
from harness.plan import square
from sitl.simulator import DEFAULT_HOME
from uavmath.geodesy import Home


def main(seconds: float) -> None:
    cases = [("bench square", square(DEFAULT_HOME, laps=10, land=False), 0, (0.0, 0.0, 0.0), None),
             ("bench square, turbulent", square(DEFAULT_HOME, laps=10, land=False), 3, (6.0, 250.0, 4.0), None)]
    for name in ("square", "survey_lawnmower"):
        plan = missionfile.load(f"missions/{name}.waypoints")
        cases.append((name, plan.mission, 1, (4.0, 90.0, 2.0), Home(*plan.home)))
    for name, items, seed, wind, home in cases:
        print(f"{name:28s}", flight_digest(items, seconds, seed, wind, home)[:16], flush=True)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 120.0)
