"""The paper's path manager against fillets with half-plane switching, on a square mission.

Three laps of a 300 m square at 60 m in calm air; the second lap is measured (the first starts
from the takeoff, the third ends in the final loiter): cross-track error against the square's
edges, and the corner overshoot, the largest distance flown outside the square.
"""
from __future__ import annotations

from autopilot.params import Params
from sitl.simulator import DEFAULT_HOME

from harness.inprocess import fly, polygon_metrics
from harness.plan import square

SIDE = 300.0


def compare_path_managers(seed: int = 0) -> dict:
    items = square(DEFAULT_HOME, side=SIDE, laps=3, land=False)
    corners = [(0.0, 0.0), (SIDE, 0.0), (SIDE, SIDE), (0.0, SIDE)]
    out = {"mission": f"3 laps of a {SIDE:.0f} m square at 60 m, lap 2 measured", "seed": seed}
    for label, mgr in (("paper_radius_switch", 0), ("fillet_half_plane", 1)):
        p = Params()
        p.set("NAV_PATH_MGR", mgr)
        log = fly(items, p, seed=seed, max_s=400.0).lockstep.log
        starts = [b.t for a, b in zip(log, log[1:]) if b.current == 2 and a.current != 2]
        if len(starts) < 3:
            raise RuntimeError(f"{label}: the square was not flown three times")
        lap = [s for s in log if starts[1] <= s.t < starts[2]]
        m = polygon_metrics(lap, corners)
        out[label] = {"corner_overshoot_m": m["max_outside_m"], "xtrack_rms_m": m["xtrack_rms_m"],
                      "xtrack_max_m": m["xtrack_max_m"], "lap_time_s": starts[2] - starts[1]}
    return out
