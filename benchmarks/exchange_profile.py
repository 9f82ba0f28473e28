"""Where an in-process exchange's time goes: each part of Lockstep.step timed directly (wall
clock, perf_counter around the calls, no profiler's per-call weight), microseconds per exchange,
medians of N flights of the bench mission (60 s each):

    PYTHONPATH=/path/to/checkout python benchmarks/exchange_profile.py 3

The autopilot's HIL receive is split into the parse, the estimator, DCM and the rest; the
simulator's advance into the wind step and the compiled integration."""
import statistics
import sys
import time
from collections import defaultdict

import autopilot.hil as ahil
import sitl.hil as shil
from harness.inprocess import fly
from harness.plan import square
from sitl.simulator import DEFAULT_HOME, Simulator

acc = defaultdict(float)


def timed(owner, name, key):
    original = getattr(owner, name)

    def wrapper(*a, **k):
        t0 = time.perf_counter()
        try:
            return original(*a, **k)
        finally:
            acc[key] += time.perf_counter() - t0
    setattr(owner, name, wrapper)


# the simulator's side
timed(Simulator, "truth", "sim: truth()")
timed(Simulator, "sample_sensors", "sim: sample_sensors()")
timed(shil.SimLink, "frames", "sim: SimLink.frames() (pack)")
timed(shil.SimLink, "receive", "sim: SimLink.receive() (parse)")
timed(shil.ActuatorCommand, "apply", "sim: command apply")
timed(Simulator, "advance", "sim: advance()")
timed(Simulator, "_update_wind", "sim:   of which wind step + environment")
timed(Simulator, "_integrate", "sim:   of which integrate (compiled RK4)")
# the autopilot's side
timed(ahil.HilLink, "receive", "ap: HilLink.receive()")
timed(ahil, "parse_datagram", "ap:   of which parse")
timed(ahil.DcmAhrs, "update", "ap:   of which DCM")
timed(ahil.HilLink, "_state", "ap:   of which HIL_STATE -> SI")
timed(ahil.HilLink, "_sensors", "ap:   of which HIL_SENSOR -> SI")
timed(ahil.AirspeedHealth, "update", "ap:   of which airspeed health")
timed(ahil.Autopilot, "set_state_geodetic", "ap:   of which set_state_geodetic")
timed(ahil.Autopilot, "step", "ap: Autopilot.step()")
timed(ahil.HilLink, "actuator_frame", "ap: actuator_frame() (pack)")


def main(repeats):
    from harness import lockstep as L
    items = square(DEFAULT_HOME, laps=10, land=False)
    fly(items, seed=0, max_s=2.0, record=False)
    est = {}

    def hook(ls):  # time the estimator of this flight's link
        if "e" not in est:
            est["e"] = True
            timed(ls.ap_link.estimator, "estimate", "ap:   of which estimator (EKF)")
        return False
    rows, totals = defaultdict(list), []
    step_t = [0.0]
    timed_step = L.Lockstep.step
    for k in range(repeats):
        acc.clear()
        est.clear()
        n = [0]

        def counting(self, _s=timed_step):
            t0 = time.perf_counter()
            _s(self)
            step_t[0] += time.perf_counter() - t0
            n[0] += 1
        L.Lockstep.step = counting
        step_t[0] = 0.0
        fly(items, seed=k, max_s=60, record=False, stop_when=hook)
        L.Lockstep.step = timed_step
        for key, v in acc.items():
            rows[key].append(1e6 * v / n[0])
        totals.append(1e6 * step_t[0] / n[0])
    print(f"{'part':48s} us/exchange (median of {repeats})")
    for key in rows:
        print(f"{key:48s} {statistics.median(rows[key]):7.1f}")
    print(f"{'whole Lockstep.step (timers included)':48s} {statistics.median(totals):7.1f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
