"""Benchmark of the flight model alone: physics steps per second and the real-time factor."""
from __future__ import annotations

import statistics
import time

from .simulator import Simulator


def bench(seconds: float = 20.0, repeats: int = 5, physics_rate_hz: float = 200.0,
          turbulence_w20: float = 7.7) -> dict:
    """Fly trimmed level flight at 18 m/s in light turbulence and time it; medians over repeats."""
    import random
    from .wind import WindModel
    rates = []
    for k in range(repeats):
        wind = WindModel(random.Random(k), WindModel.steady_from(4.0, 270.0), w20_mps=turbulence_w20)
        sim = Simulator(wind=wind, physics_rate_hz=physics_rate_hz, seed=k)
        sim.start_in_trim(18.0)
        n = round(seconds * physics_rate_hz)
        t0 = time.perf_counter()
        for _ in range(n):
            sim.step()
        rates.append(n / (time.perf_counter() - t0))
    med = statistics.median(rates)
    return {"physics_rate_hz": physics_rate_hz, "steps_per_s": med,
            "realtime_factor": med / physics_rate_hz, "repeats": repeats,
            "steps_per_s_all": rates, "simulated_s_per_repeat": seconds}
