"""Closed-loop step tests of the airspeed, course and altitude loops on the paper's model.

The aircraft is trimmed at 18 m/s, 100 m above ground, wings level; the loops hold that for 15 s
(their integrators settle), then one loop's command steps while the other two hold. The controller is the autopilot's own
(`StabilityController` built from the parameter table, 50 Hz), the aircraft the full nonlinear
simulator (servos, motor, battery) with no wind and no sensor noise, so the metrics measure the
controller, as the paper's Simulink tests did.

Step sizes: small, because the paper's altitude rise time (0.56 s) and airspeed rise time
(0.45 s) are only physically reachable for steps of about a metre and a metre per second: a 10 m
altitude step in 0.56 s would need a 90-degree climb at 18 m/s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import Callable, NamedTuple

from autopilot.control.mixer import output_layout
from autopilot.control.stability import StabilityController
from autopilot.params import Params
from autopilot.control.from_params import gains_from, limits_from
from sitl.simulator import Simulator
from uavmath.surfaces import mix_normalised

# (elevator, aileron) in rad -> the normalised commands of output channels 1 and 2
Mixer = Callable[[float, float], tuple[float, float]]

PAPER_TABLE = {  # the paper's step-response table
    "airspeed": {"rise_time_s": 0.449, "peak_time_s": 1.058, "overshoot_pct": 0.0, "settling_time_s": 0.545,
                 "steady_state_error_pct": 0.17},
    "course": {"rise_time_s": 3.983, "peak_time_s": 9.091, "overshoot_pct": 0.0, "settling_time_s": 4.934,
               "steady_state_error_pct": 0.15},
    "altitude": {"rise_time_s": 0.563, "peak_time_s": 0.821, "overshoot_pct": 28.2, "settling_time_s": 3.356,
                 "steady_state_error_pct": 0.01},
}
STEPS = {"airspeed": 1.0, "course": math.radians(10.0), "altitude": 1.0}   # m/s, rad, m
DURATION = {"airspeed": 30.0, "course": 75.0, "altitude": 35.0}
STEP_AT = 15.0  # s: the loops settle on the trim first, so the step starts from steady flight
CONTROL_DT = 0.02


@dataclass
class StepRun:
    loop: str
    t: list[float]
    y: list[float]
    y0: float
    y1: float
    diverged: bool


def metrics(run: StepRun, step_at: float = STEP_AT) -> dict:
    """Rise 10-90 %, peak time, overshoot, 2 % settling, steady-state error (% of the step).
    Times are from the step, which starts at `step_at` on the run's clock."""
    if run.diverged:
        return {"rise_time_s": None, "peak_time_s": None, "overshoot_pct": None, "settling_time_s": None,
                "steady_state_error_pct": None, "diverged": True}
    amp = run.y1 - run.y0
    pts = [(t - step_at, (y - run.y0) / amp) for t, y in zip(run.t, run.y) if t >= step_at]

    def crossing(level: float) -> float | None:
        for (ta, ya), (tb, yb) in zip(pts, pts[1:]):
            if ya < level <= yb:
                return ta + (level - ya) / (yb - ya) * (tb - ta)
        return None
    t10, t90 = crossing(0.1), crossing(0.9)
    peak_t, peak = max(pts, key=lambda p: p[1])
    settle = 0.0
    for t, y in pts:
        if abs(y - 1.0) > 0.02:
            settle = t
    tail = [y for t, y in pts if t >= pts[-1][0] - 2.0]
    final = sum(tail) / len(tail)
    return {
        "rise_time_s": None if t10 is None or t90 is None else t90 - t10,
        "peak_time_s": peak_t,
        "overshoot_pct": max(0.0, (peak - 1.0) * 100.0),
        "settling_time_s": settle if settle < pts[-1][0] - 1.0 else None,
        "steady_state_error_pct": abs(final - 1.0) * 100.0,
        "diverged": False,
    }


class Measured(NamedTuple):
    """What the loops read: ground truth here; the Monte Carlo puts sensor errors in. (A NamedTuple:
    built 50 times a simulated second, a frozen dataclass cost three times as much.)"""
    airspeed: float
    course: float
    altitude: float
    climb_rate: float
    roll: float
    pitch: float
    p: float
    q: float
    r: float


def measured_truth(tr) -> Measured:
    phi, theta, _ = tr.euler
    return Measured(tr.airspeed, math.atan2(tr.vel_ned[1], tr.vel_ned[0]), -tr.pos_ned[2], -tr.vel_ned[2],
                    phi, theta, *tr.rates)


def control(c: StabilityController, m: Measured, v_cmd: float, chi_cmd: float, h_cmd: float,
            mixer: Mixer) -> tuple[float, float, float]:
    """One 50 Hz step of the three outer loops and the attitude loops: (surface 1, surface 2, throttle)."""
    e, a, thr = c.step(CONTROL_DT, v_cmd, chi_cmd, h_cmd, *m)   # Measured's fields in step's order
    return (*mixer(e, a), thr)


def response(loop: str, tr, chi0: float) -> float:
    """The stepped loop's output, from the truth (course unwrapped about its start)."""
    if loop == "airspeed":
        return tr.airspeed
    if loop == "course":
        return chi0 + math.remainder(math.atan2(tr.vel_ned[1], tr.vel_ned[0]) - chi0, 2 * math.pi)
    return -tr.pos_ned[2]


def diverged(tr, v0: float, h0: float) -> bool:
    return tr.crashed or abs(tr.euler[0]) > math.radians(80) or abs(tr.airspeed - v0) > 8 or abs(-tr.pos_ned[2] - h0) > 50


def controller_for(params: Params, trim_throttle: float) -> tuple[StabilityController, Mixer]:
    """The autopilot's loops from the parameter table, working about this trim's throttle; and its
    output mixer (SERVO1_FUNCTION, SERVO2_FUNCTION, SERVO_TRAVEL), as the vehicle mixes."""
    p = Params(params.as_dict())
    p.set("TRIM_THROTTLE", round(trim_throttle * 100.0, 1))
    mixer = partial(mix_normalised, output_layout(p["SERVO1_FUNCTION"], p["SERVO2_FUNCTION"]),
                    travel=p.si("SERVO_TRAVEL"))
    return StabilityController(gains_from(p), limits_from(p)), mixer


def fly_step(loop: str, params: Params, step: float | None = None) -> StepRun:
    step = STEPS[loop] if step is None else step
    sim = Simulator()
    sim.start_in_trim(18.0, altitude_agl=100.0)
    c, mixer = controller_for(params, sim.throttle)
    truth = sim.truth()
    v0, h0 = 18.0, -truth.pos_ned[2]
    chi0 = math.atan2(truth.vel_ned[1], truth.vel_ned[0])
    y0 = {"airspeed": v0, "course": chi0, "altitude": h0}[loop]
    ts, ys = [], []
    failed = False
    for k in range(round(DURATION[loop] / CONTROL_DT)):
        t = k * CONTROL_DT
        tr = sim.truth()
        on = t >= STEP_AT
        v_cmd = v0 + (step if on and loop == "airspeed" else 0.0)
        chi_cmd = chi0 + (step if on and loop == "course" else 0.0)
        h_cmd = h0 + (step if on and loop == "altitude" else 0.0)
        sim.set_controls(*control(c, measured_truth(tr), v_cmd, chi_cmd, h_cmd, mixer))
        sim.advance(CONTROL_DT)
        ts.append(t)
        ys.append(response(loop, tr, chi0))
        if diverged(tr, v0, h0):
            failed = True
            break
    return StepRun(loop, ts, ys, y0, y0 + step, failed)


def step_responses(params: Params | None = None) -> dict:
    """{'tuned': {loop: metrics}, 'paper': {loop: metrics}, 'runs': ...}"""
    params = params or Params()
    out = {"trim": {"airspeed_mps": 18.0, "altitude_agl_m": 100.0},
           "steps": {"airspeed_mps": STEPS["airspeed"], "course_deg": math.degrees(STEPS["course"]),
                     "altitude_m": STEPS["altitude"]},
           "steady_state_error_definition": "percent of the step amplitude, mean of the last 2 s",
           "paper_table": PAPER_TABLE}
    runs = {}
    for label, gain_set in (("tuned", 1), ("paper", 0)):
        p = Params(params.as_dict())
        p.set("CTRL_GAIN_SET", gain_set)
        out[label] = {}
        for loop in ("airspeed", "course", "altitude"):
            run = fly_step(loop, p)
            runs[(label, loop)] = run
            out[label][loop] = metrics(run)
    return out, runs


def table(result: dict) -> str:
    cols = ("rise_time_s", "peak_time_s", "overshoot_pct", "settling_time_s", "steady_state_error_pct")
    head = ["rise s", "peak s", "overshoot %", "settling s", "ss error %"]
    lines = [f"steps: airspeed +{result['steps']['airspeed_mps']:g} m/s, course +{result['steps']['course_deg']:g} deg, "
             f"altitude +{result['steps']['altitude_m']:g} m at 18 m/s, 100 m",
             f"{'loop':<10}{'set':<8}" + "".join(f"{h:>13}" for h in head)]
    for loop in ("airspeed", "course", "altitude"):
        for label, src in (("paper", result["paper_table"]), ("ours", result["tuned"]), ("ours-pg", result["paper"])):
            m = src[loop]
            cells = []
            for c in cols:
                v = m.get(c)
                cells.append(f"{'diverged' if m.get('diverged') else '-':>13}" if v is None else f"{v:>13.3f}")
            lines.append(f"{loop:<10}{label:<8}" + "".join(cells))
    lines.append("paper = the paper's table; ours = tuned gains on this model; ours-pg = the paper's gains on this model")
    return "\n".join(lines)


def plot(runs: dict, out_dir) -> list:
    from .plotting import pyplot
    plt = pyplot()
    from pathlib import Path
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    units = {"airspeed": ("airspeed", "m/s", 1.0), "course": ("course", "deg", 180 / math.pi),
             "altitude": ("altitude", "m", 1.0)}
    for loop in ("airspeed", "course", "altitude"):
        name, unit, k = units[loop]
        fig, ax = plt.subplots(figsize=(7, 4))
        for label, style in (("tuned", "-"), ("paper", "--")):
            run = runs[(label, loop)]
            ax.plot([t - STEP_AT for t in run.t], [y * k for y in run.y], style,
                    label=("tuned gains" if label == "tuned" else "paper's gains") + (" (diverged)" if run.diverged else ""))
        run = runs[("tuned", loop)]
        ax.plot([-5.0, 0.0, 0.0, run.t[-1] - STEP_AT], [run.y0 * k, run.y0 * k, run.y1 * k, run.y1 * k], ":k",
                label="command")
        ax.set_xlim(-5.0, run.t[-1] - STEP_AT)
        lo, hi = sorted((run.y0 * k, run.y1 * k))
        pad = (hi - lo) * 1.5
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_xlabel("time from the step (s)")
        ax.set_ylabel(f"{name} ({unit})")
        ax.set_title(f"{name} step response, 18 m/s trim")
        ax.grid(True, alpha=0.3)
        ax.legend()
        path = out / f"step_{loop}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(str(path))
    return files
