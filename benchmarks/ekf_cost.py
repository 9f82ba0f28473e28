"""What the estimators cost per exchange: the same in-process lockstep flight on the simulator's
truth (AHRS_EKF_TYPE 10) and on the EKF (3, the default), alternated, medians of the repeats; and
the second estimator, DCM (AHRS2's, run beside either), timed alone on that flight's readings.

    python benchmarks/ekf_cost.py                  # 120 s of a square, 5 repeats each
    python benchmarks/ekf_cost.py --seconds 60 --repeats 9

Prints the wall time per 20 ms exchange of each and their difference: the EKF's share (its
prediction every exchange, the 10 Hz aids, GPS fusion at 5 Hz, the words and the pitot check).
"""
import argparse
import statistics
import time

from autopilot.estimation.dcm import DcmAhrs

from autopilot.estimation import EKF_TYPE_EKF3, EKF_TYPE_SIM, estimator_for
from autopilot.params import Params
from harness.inprocess import fly
from harness.plan import square
from sitl.simulator import DEFAULT_HOME


def flight_us_per_exchange(ekf_type: int, seconds: float) -> float:
    p = Params()
    p.set("AHRS_EKF_TYPE", ekf_type)
    items = square(DEFAULT_HOME, side=400, alt=60.0, laps=5, land=False)
    t0 = time.perf_counter()
    f = fly(items, params=p, seed=1, wind=(4.0, 250.0, 1.0), max_s=seconds, estimator=estimator_for(p),
            record=False, stop_when=lambda ls: ls.sim.time_s >= seconds)
    return (time.perf_counter() - t0) / (f.sim_s / 0.02) * 1e6


def dcm_us_per_exchange(seconds: float, repeats: int) -> float:
    """DCM's update alone, over the readings of a flight (median of the repeats)."""
    p = Params()
    readings = []
    items = square(DEFAULT_HOME, side=400, alt=60.0, laps=5, land=False)
    fly(items, params=p, seed=1, wind=(4.0, 250.0, 1.0), max_s=seconds, record=False,
        stop_when=lambda ls: readings.append((ls.ap_link.last_sensor, ls.ap.armed)) or ls.sim.time_s >= seconds)
    runs = []
    for _ in range(repeats):
        d = DcmAhrs()
        t0 = time.perf_counter()
        for r, armed in readings:
            d.update(r, p, armed)
        runs.append((time.perf_counter() - t0) / len(readings) * 1e6)
    return statistics.median(runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    flight_us_per_exchange(EKF_TYPE_EKF3, 5.0)   # compile or load the kernels first
    truth, ekf = [], []
    for _ in range(a.repeats):
        truth.append(flight_us_per_exchange(EKF_TYPE_SIM, a.seconds))
        ekf.append(flight_us_per_exchange(EKF_TYPE_EKF3, a.seconds))
    t, e = statistics.median(truth), statistics.median(ekf)
    print(f"in-process exchange, median of {a.repeats}: truth {t:.0f} us, EKF {e:.0f} us; "
          f"the EKF costs {e - t:.0f} us per exchange ({(e - t) / t:+.0%}); "
          f"{0.02e6 / t:.1f}x vs {0.02e6 / e:.1f}x real time")
    d = dcm_us_per_exchange(a.seconds, a.repeats)
    print(f"DCM (AHRS2), alone on that flight's readings: {d:.0f} us per exchange ({d / t:.1%} of the truth's exchange)")


if __name__ == "__main__":
    main()
