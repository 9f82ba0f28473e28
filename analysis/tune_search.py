"""`uav-gcs tune --search`: the seven loops' gains searched for the paper's step-response table.

The cost is measured on the nonlinear closed loop (`analysis.step_response.fly_step`, the very
steps `uav-gcs step-response` flies), the constraint on the linear margins (`analysis.tune.
loop_margins`: servo and loop delay included) at 14, 18 and 24 m/s.

Why this optimiser: one evaluation is a nonlinear simulation whose metrics jump (settling time is
the last exit from a 2 % band, peak time an argmax), so gradients are useless and a population
method (differential evolution) needs thousands of evaluations in 14 dimensions. The search
instead (1) splits the gains along the aircraft's own decoupling, lateral (roll rate, roll, course:
the course step), altitude (pitch rate, pitch, altitude: the altitude step) and airspeed (the
airspeed step, flown last on the altitude gains found), so each evaluation flies only the step its
gains move and each search has 2 to 7 dimensions; (2) per group, samples a seeded
Latin hypercube around the start (the seed's whole role) and (3) runs bounded Nelder-Mead from the
best point seen. Everything is in log-gain space, as multiples of the start's gains; a gain that
starts at zero stays zero (its loop's margins model has no term for it).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from autopilot.control.from_params import gains_from
from autopilot.params import BY_NAME, Params
from sitl.airframe import Airframe
from .step_response import DURATION, PAPER_TABLE, STEP_AT, fly_step, metrics
from .tune import loop_margins, transfer_coefficients

SPEEDS = (14.0, 18.0, 24.0)              # m/s: the margins hold across the envelope
PM_MIN_DEG, GM_MIN_DB = 45.0, 6.0
TIME_TOL = 0.35                          # rise, peak and settling: within 35 % of the paper's
OVERSHOOT_TOL = 10.0                     # points
SS_ERROR_MAX = 1.0                       # %: "under 1 % steady-state error"
METRICS = ("rise_time_s", "peak_time_s", "overshoot_pct", "settling_time_s", "steady_state_error_pct")
DIVERGED_ERROR = 20.0                    # normalised error of each metric of a step that diverged
MISSING_ERROR = 10.0                     # ... of a metric the step never reached (no 90 % rise)
MARGIN_WEIGHT = 1000.0                   # cost per normalised unit of margin shortfall: a wall
DEFAULT_BUDGET = 900                     # evaluations: about 5 minutes on one core (0.3 s each)
SPAN = 4.0                               # a searched gain lies within start / SPAN .. start x SPAN
# The course integral is kept small on purpose (a large one winds up through every fillet turn and
# multiplies the survey legs' cross-track error): the search may lower it, down to almost none,
# never raise it. Multiples of the start value.
LOWER = {"CRS_I": 1.0 / 64.0}
UPPER = {"CRS_I": 1.0}

GROUPS = {  # group -> (the step it flies, the gains it searches, the loops whose margins it keeps)
    "lateral": ("course", ("RLL_RATE_P", "RLL_RATE_I", "RLL_ANG_P", "CRS_P", "CRS_I"),
                ("roll_rate", "roll", "course")),
    "altitude": ("altitude", ("PTCH_RATE_P", "PTCH_RATE_I", "PTCH_ANG_P", "PTCH_ANG_I", "ALT_P", "ALT_I", "ALT_D"),
                 ("pitch_rate", "pitch", "altitude")),
    # last: the airspeed step is flown with the altitude loop holding, on the gains just found
    "airspeed": ("airspeed", ("ARSPD_P", "ARSPD_I"), ("airspeed",)),
}
LOOP_PARAMS = ("PTCH_RATE", "PTCH_ANG", "ALT", "RLL_RATE", "RLL_ANG", "CRS", "ARSPD")
GAIN_NAMES = tuple(f"{p}_{k}" for p in LOOP_PARAMS for k in "PID")


def metric_error(metric: str, value: float | None, paper: float, window_s: float) -> float:
    """One metric's distance from the paper's, in tolerances: within tolerance <= 1."""
    if metric == "settling_time_s" and value is None:
        value = window_s                 # not settled in the window: at least that long
    if value is None:
        return MISSING_ERROR
    if metric == "overshoot_pct":
        return abs(value - paper) / OVERSHOOT_TOL
    if metric == "steady_state_error_pct":
        return value / SS_ERROR_MAX
    return abs(value / paper - 1.0) / TIME_TOL


def step_errors(loop: str, m: dict) -> dict:
    """{metric: normalised error} of one step's metrics against the paper's table."""
    if m.get("diverged"):
        return {k: DIVERGED_ERROR for k in METRICS}
    window = DURATION[loop] - STEP_AT
    return {k: metric_error(k, m[k], PAPER_TABLE[loop][k], window) for k in METRICS}


def margin_shortfall(margins: dict) -> float:
    """Sum over speeds and loops of the shortfall below PM_MIN_DEG and GM_MIN_DB, each as a
    fraction of its minimum; 0 when every margin holds. A margin `_margins` finds no crossing for
    (the loop gain never crosses 1, the phase never -180 deg) is not short."""
    total = 0.0
    for by_loop in margins.values():
        for m in by_loop.values():
            pm, gm = m["phase_margin_deg"], m["gain_margin_db"]
            total += max(0.0, PM_MIN_DEG - pm) / PM_MIN_DEG if pm is not None else 0.0  # none: |L| < 1
            total += max(0.0, GM_MIN_DB - gm) / GM_MIN_DB if gm is not None else 0.0    # none: phase > -180
    return total


@dataclass
class Evaluation:
    values: dict                 # the gains flown (parameter name -> value)
    metrics: dict                # loop -> step metrics
    errors: dict                 # loop -> metric -> normalised error
    margins: dict                # speed -> loop -> margins
    shortfall: float

    @property
    def cost(self) -> float:
        return sum(e * e for by in self.errors.values() for e in by.values()) + MARGIN_WEIGHT * self.shortfall

    @property
    def feasible(self) -> bool:
        return self.shortfall == 0.0


class Evaluator:
    """Flies the steps and computes the margins of a set of gains; the linear models, which do not
    depend on the gains, are computed once."""

    def __init__(self, af: Airframe, base: Params) -> None:
        self.af = af
        self.base = base
        self.coefficients = {v: transfer_coefficients(af, v) for v in SPEEDS}
        self.count = 0

    def params(self, values: dict) -> Params:
        p = Params(self.base.as_dict())
        for name, v in values.items():
            p.set(name, v)
        return p

    def __call__(self, values: dict, loops=("airspeed", "course", "altitude"), margin_loops=None) -> Evaluation:
        self.count += 1
        p = self.params(values)
        gains = gains_from(p)
        ms = {loop: metrics(fly_step(loop, p)) for loop in loops}
        margins = {v: loop_margins(self.af, gains, v, self.coefficients[v], margin_loops) for v in SPEEDS}
        return Evaluation(dict(values), ms, {loop: step_errors(loop, m) for loop, m in ms.items()},
                          margins, margin_shortfall(margins))


def _better(a: Evaluation, b: Evaluation | None) -> bool:
    """Feasible beats infeasible; then the lower cost (an infeasible one: the smaller shortfall)."""
    if b is None:
        return True
    if a.feasible != b.feasible:
        return a.feasible
    return a.cost < b.cost if a.feasible else (a.shortfall, a.cost) < (b.shortfall, b.cost)


def _round(v: float, digits: int = 4) -> float:
    return float(f"{v:.{digits}g}")   # as `uav-gcs tune` rounds, so the file holds what was flown


@dataclass
class Budget:
    evaluations: int | None = None
    seconds: float | None = None
    started: float = field(default_factory=time.monotonic)

    def share(self, fraction: float) -> "Budget":
        return Budget(None if self.evaluations is None else max(1, round(self.evaluations * fraction)),
                      None if self.seconds is None else self.seconds * fraction)

    def left(self, used: int) -> bool:
        if self.evaluations is not None and used >= self.evaluations:
            return False
        return self.seconds is None or time.monotonic() - self.started < self.seconds


def parse_budget(text: str) -> Budget:
    """'400' evaluations, or '300s' seconds of search (not reproducible: it depends on the machine)."""
    t = text.strip().lower()
    try:
        if t.endswith("s"):
            b = Budget(seconds=float(t[:-1]))
            ok = math.isfinite(b.seconds) and b.seconds > 0
        else:
            b = Budget(evaluations=int(t))
            ok = b.evaluations >= 1
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"--budget {text!r}: a number of evaluations (at least 1) or seconds as '300s'")
    return b


class _ExhaustedBudget(Exception):
    pass


def search_group(ev: Evaluator, group: str, current: dict, budget: Budget, seed: int) -> tuple[dict, list]:
    """The best gains of one group (with the others held at `current`) and its cost history."""
    loop, names, margin_loops = GROUPS[group]
    start = np.array([current[n] for n in names])
    searched = [i for i, v in enumerate(start) if v > 0.0]
    lo = np.array([math.log(max(start[i] * LOWER.get(names[i], 1.0 / SPAN), BY_NAME[names[i]].min) / start[i])
                   for i in searched])
    hi = np.array([math.log(min(start[i] * UPPER.get(names[i], SPAN), BY_NAME[names[i]].max) / start[i])
                   for i in searched])
    best: list[Evaluation | None] = [None]
    history: list[float] = []
    used = [0]

    def values_at(x: np.ndarray) -> dict:
        vals = dict(current)
        for i, xi in zip(searched, np.clip(x, lo, hi)):
            vals[names[i]] = _round(start[i] * math.exp(xi))
        return vals

    def f(x: np.ndarray) -> float:
        if best[0] is not None and not budget.left(used[0]):   # the start is always flown
            raise _ExhaustedBudget
        used[0] += 1
        e = ev(values_at(x), (loop,), margin_loops)
        history.append(e.cost)
        if _better(e, best[0]):
            best[0] = e
        return e.cost

    d = len(searched)
    try:
        f(np.zeros(d))                                  # the start: the result is never worse
        n_lhs = min(3 * d, max(0, (budget.evaluations or 10 ** 9) // 3))
        sampler = qmc.LatinHypercube(d, seed=seed)
        points = qmc.scale(sampler.random(n_lhs), lo, hi) if n_lhs else np.zeros((0, d))
        for x in points:
            f(x)
        # Nelder-Mead from the best point so far, restarted on a smaller simplex each time it
        # converges while budget is left (a converged simplex on a jumpy cost is often only stuck)
        size = 0.3                                      # a first simplex of gains x1.35
        while size > 0.02:
            x0 = np.array([math.log(best[0].values[names[i]] / start[i]) for i in searched])
            simplex = np.array([x0] + [_vertex(x0, i, size, lo, hi) for i in range(d)])
            minimize(f, x0, method="Nelder-Mead", bounds=list(zip(lo, hi)),
                     options={"initial_simplex": simplex, "maxfev": 10 ** 9, "adaptive": True,
                              "xatol": 0.01, "fatol": 1e-3})
            size /= 2
    except _ExhaustedBudget:
        pass
    return {n: best[0].values[n] for n in names}, history


def _vertex(x0: np.ndarray, i: int, step: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """x0 moved by `step` along axis i, inward when that would leave the bounds."""
    x = x0.copy()
    x[i] += step if x0[i] + step <= hi[i] else -step
    return np.clip(x, lo, hi)


def search(af: Airframe, base: Params | None = None, budget: Budget | None = None, seed: int = 0,
           progress=None) -> dict:
    """Search every group in turn; return the start's and the found gains' full evaluations."""
    base = base or Params()
    budget = budget or Budget(evaluations=DEFAULT_BUDGET)
    ev = Evaluator(af, base)
    start_values = {n: base[n] for n in GAIN_NAMES}
    current = dict(start_values)
    histories = {}
    dims = {g: len(names) for g, (_, names, _) in GROUPS.items()}
    for g in GROUPS:
        share = budget.share(dims[g] / sum(dims.values()))
        share.started = time.monotonic()
        found, histories[g] = search_group(ev, g, current, share, seed)
        current.update(found)
        if progress:
            progress(f"{g}: {len(histories[g])} evaluations, cost {histories[g][0]:.2f} -> {min(histories[g]):.2f}")
    start, best = ev(start_values), ev(current)
    return {"seed": seed, "evaluations": ev.count, "start": start, "found": best,
            "changed": {n: current[n] for n in GAIN_NAMES if current[n] != start_values[n]},
            "history": histories}


# --- reporting ---------------------------------------------------------------------------

def _as_dict(e: Evaluation) -> dict:
    return {"gains": e.values, "metrics": e.metrics, "errors": e.errors, "margins": {str(v): m for v, m in e.margins.items()},
            "margin_shortfall": e.shortfall, "feasible": e.feasible, "cost": e.cost,
            "within": {loop: {k: e.errors[loop][k] <= 1.0 for k in METRICS} for loop in e.errors}}


def as_dict(result: dict) -> dict:
    return {"seed": result["seed"], "evaluations": result["evaluations"],
            "constraints": {"phase_margin_min_deg": PM_MIN_DEG, "gain_margin_min_db": GM_MIN_DB, "speeds_mps": SPEEDS},
            "tolerances": {"times_relative": TIME_TOL, "overshoot_points": OVERSHOOT_TOL,
                           "steady_state_error_max_pct": SS_ERROR_MAX},
            "paper_table": PAPER_TABLE, "start": _as_dict(result["start"]), "found": _as_dict(result["found"]),
            "changed": result["changed"], "history": result["history"]}


def _cell(v) -> str:
    return f"{'-':>9}" if v is None else f"{v:>9.3f}"


def text(r: dict) -> str:
    s, f = r["start"], r["found"]
    lines = [f"tune --search: {r['evaluations']} evaluations, seed {r['seed']}; cost {s['cost']:.2f} (defaults) -> "
             f"{f['cost']:.2f} (found); within = times +-{TIME_TOL * 100:.0f} %, overshoot +-{OVERSHOOT_TOL:g} points, "
             f"ss error < {SS_ERROR_MAX:g} %",
             f"{'loop':<9}{'metric':<24}{'paper':>9}{'defaults':>9}{'found':>9}  within (defaults, found)"]
    for loop in PAPER_TABLE:
        for k in METRICS:
            dv = None if s["metrics"][loop].get("diverged") else s["metrics"][loop][k]
            fv = None if f["metrics"][loop].get("diverged") else f["metrics"][loop][k]
            yes = lambda e: "yes" if e["within"][loop][k] else "no"   # noqa: E731
            lines.append(f"{loop:<9}{k:<24}{_cell(PAPER_TABLE[loop][k])}{_cell(dv)}{_cell(fv)}  {yes(s):>3}, {yes(f)}")
    lines.append(f"margins (PM deg / GM dB; needed PM >= {PM_MIN_DEG:g}, GM >= {GM_MIN_DB:g} at each speed):")
    for label, e in (("defaults", s), ("found", f)):
        lines.append(f"  {label}{'' if e['feasible'] else ' (VIOLATES the margins)'}:")
        for v, by_loop in e["margins"].items():
            lines.append(f"    {float(v):>4.0f} m/s  " + "  ".join(
                f"{loop} {_num(m['phase_margin_deg'], 0)}/{_num(m['gain_margin_db'], 1)}" for loop, m in by_loop.items()))
    lines.append("found gains (changed): " + (" ".join(f"{n}={v:g}" for n, v in r["changed"].items()) or "none"))
    return "\n".join(lines)


def _num(v, digits: int) -> str:
    return "inf" if v is None else f"{v:.{digits}f}"
