"""Benchmark of the flight model alone: physics steps per second and the real-time factor, and
beside it (when the `jsbsim` package is installed: pip install '.[bench]') JSBSim's C++ flight
model flying its c172x in the same run, so the two can be compared on the same loaded machine."""
from __future__ import annotations

import statistics
import time

from .simulator import Simulator

EXCHANGE_S = 0.02  # the simulator advances in the exchange steps a connected autopilot would use


def bench(seconds: float = 20.0, repeats: int = 5, physics_rate_hz: float = 200.0,
          turbulence_w20: float = 7.7) -> dict:
    """Fly trimmed level flight at 18 m/s in light turbulence and time it; medians over repeats."""
    import random
    from .wind import WindModel
    rates, jsb = [], []
    for k in range(repeats):
        wind = WindModel(random.Random(k), WindModel.steady_from(4.0, 270.0), w20_mps=turbulence_w20)
        sim = Simulator(wind=wind, physics_rate_hz=physics_rate_hz, seed=k)
        sim.start_in_trim(18.0)
        sim.advance(EXCHANGE_S)  # the first call loads the compiled kernels: not part of the rate
        n = round(seconds / EXCHANGE_S)
        t0 = time.perf_counter()
        for _ in range(n):
            sim.advance(EXCHANGE_S)
        rates.append(n * EXCHANGE_S * physics_rate_hz / (time.perf_counter() - t0))
        jsb.append(jsbsim_factor(seconds))
    med = statistics.median(rates)
    out = {"physics_rate_hz": physics_rate_hz, "steps_per_s": med,
           "realtime_factor": med / physics_rate_hz, "repeats": repeats,
           "steps_per_s_all": rates, "simulated_s_per_repeat": seconds}
    if all(f is not None for f in jsb):
        out["jsbsim_c172x_realtime_factor"] = statistics.median(jsb)
        out["jsbsim_c172x_realtime_factor_all"] = jsb
    return out


def jsbsim_factor(seconds: float, rate_hz: float = 120.0) -> float | None:
    """JSBSim's bare run() loop on its c172x at 120 Hz, simulated per wall second; None without it."""
    try:
        import jsbsim
    except ImportError:
        return None
    import tempfile
    fdm = _quietly(lambda: jsbsim.FGFDMExec(None))  # its C++ banner would corrupt --json output
    fdm.set_debug_level(0)
    scratch = tempfile.TemporaryDirectory()  # the c172x asks for a CSV log: keep it out of the cwd
    fdm.set_output_path(scratch.name)
    _quietly(lambda: fdm.load_model("c172x"))
    fdm.disable_output()
    fdm["ic/h-sl-ft"] = 3000.0
    fdm["ic/vc-kts"] = 100.0
    fdm.set_dt(1.0 / rate_hz)
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["fcs/throttle-cmd-norm"] = 0.6
    n = round(seconds * rate_hz)
    t0 = time.perf_counter()
    for _ in range(n):
        fdm.run()
    wall = time.perf_counter() - t0
    scratch.cleanup()
    return seconds / wall


def _quietly(call):
    """Run call with the process's stdout (file descriptor 1, where C++ writes) sent to /dev/null."""
    import os
    import sys
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        return call()
    finally:
        os.dup2(saved, 1)
        os.close(null)
        os.close(saved)
