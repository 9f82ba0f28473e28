"""`uav-gcs montecarlo`: robustness campaigns over the seed's 95 % bounds.

Sampling. Every airframe number with 95 % bounds in the data file is drawn, either normal with
the bounds as mean +- 1.96 sigma (so they are its 2.5 and 97.5 percentiles; the mean is the
bounds' midpoint, from which the seed's value is at most a third of the half-width away: the
paper rounds its bounds to four decimals) or uniform within them. KM is among them although the
model does not use it (sitl/data): its rank correlations show what chance alone gives. With them,
from the scenario's Environment: steady wind (speed uniform in [0, max], direction uniform),
Dryden turbulence (W20 uniform in [0, max]), the gyro, baro and pitot noise and bias (each scaled
by a factor uniform in the noise-scale range), the battery's initial charge (uniform) and the seed
of the sensor-noise and turbulence realisations; last, any SIM_ parameters the campaign names
(`--sim NAME=LO:HI`), uniform in their ranges, set on the simulator as a ground station sets them
(a mission run: through the autopilot's parameters, relayed over the HIL link; a step test: on
the simulator directly). A SIM_ wind or battery named there replaces the environment's draw.

Reproducibility. Run K draws from numpy's SeedSequence(campaign seed, spawn_key=(K,)), the K-th
child `SeedSequence(seed).spawn()` would give, and the run is a pure function of its draws: run K
is the same whether it is replayed alone, flown in a process pool or on a Dask cluster.

A run that raises (no trim for that aircraft, an airframe the validation refuses, a mission the
autopilot refuses) is recorded with its index, seed and error; the campaign carries on. So is a
run whose worker process dies under it (see _in_pool).
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from autopilot.params import Params
from sitl.airframe import Airframe, load_airframe
from uavlink.sim_params import SIM_BY_NAME, sim_name, sim_param_check

from . import mc_scenarios as S
from .step_response import PAPER_TABLE

DISTRIBUTIONS = ("normal", "uniform")
Z95 = 1.959964  # the bounds are mean +- Z95 sigma


@dataclass(frozen=True)
class Environment:
    """Ranges the environment is drawn from (uniform in each)."""
    wind_max_mps: float
    turbulence_max_w20_mps: float
    battery_charge: tuple[float, float]
    noise_scale: tuple[float, float] = (0.5, 2.0)
    sim: tuple[tuple[str, float, float], ...] = ()   # SIM_ parameters: (name, low, high)


# The step tests' metrics are calm-air, perfect-sensor metrics (the paper's were measured in
# Simulink): light breezes, turbulence up to a tenth of "light" (W20 0.77 m/s, about 0.1 m/s of
# gusts at 100 m) and sensor errors from none up to the data file's, because a 2 % band on a
# 1 m/s or 1 m step is narrower than light turbulence or an unfiltered baro moves the aircraft.
# Missions get the weather they meet outdoors and sensors from half to twice the data file's.
STEP_ENVIRONMENT = Environment(wind_max_mps=3.0, turbulence_max_w20_mps=0.77, battery_charge=(0.6, 1.0),
                               noise_scale=(0.0, 1.0))
MISSION_ENVIRONMENT = Environment(wind_max_mps=8.0, turbulence_max_w20_mps=7.7, battery_charge=(0.8, 1.0))
ENVIRONMENT_KEYS = ("wind_mps", "wind_from_deg", "turbulence_w20_mps", "gyro_noise_scale", "baro_noise_scale",
                    "pitot_noise_scale", "battery_charge")


def run_seed_sequence(seed: int, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(seed, spawn_key=(index,))


def sample(af: Airframe, seed: int, index: int, distribution: str = "normal",
           env: Environment = STEP_ENVIRONMENT) -> dict:
    """Run `index`'s draws: every bounded coefficient (sorted by name, so the order is fixed), then
    the environment, then the seed of the noise and turbulence realisations."""
    if distribution not in DISTRIBUTIONS:
        raise ValueError(f"distribution {distribution!r}: expected one of {', '.join(DISTRIBUTIONS)}")
    rng = np.random.default_rng(run_seed_sequence(seed, index))
    x: dict = {}
    for name in sorted(af.bounds):
        lo, hi = af.bounds[name]
        if distribution == "normal":
            x[name] = float(rng.normal(0.5 * (lo + hi), (hi - lo) / (2.0 * Z95)))
        else:
            x[name] = float(rng.uniform(lo, hi))
    x["wind_mps"] = float(rng.uniform(0.0, env.wind_max_mps))
    x["wind_from_deg"] = float(rng.uniform(0.0, 360.0)) if env.wind_max_mps > 0.0 else 0.0
    x["turbulence_w20_mps"] = float(rng.uniform(0.0, env.turbulence_max_w20_mps))
    for key in ("gyro_noise_scale", "baro_noise_scale", "pitot_noise_scale"):
        x[key] = float(rng.uniform(*env.noise_scale))
    x["battery_charge"] = float(rng.uniform(*env.battery_charge))
    x["sim_seed"] = int(rng.integers(0, 2**31 - 1))
    for name, lo, hi in env.sim:   # after every other draw: naming one changes no other input
        x[name] = sim_param_check(name, lo + (hi - lo) * float(rng.uniform()))
    return x


def sim_range(setting: str) -> tuple[str, float, float]:
    """`NAME=LO:HI` (or `NAME=VALUE`, SIM_ optional) as a campaign's SIM_ range, checked against
    the parameter's own (ValueError naming what is wrong)."""
    name, _, values = setting.partition("=")
    name = sim_name(name)
    p = SIM_BY_NAME.get(name)
    if p is None:
        raise ValueError(f"--sim {setting!r}: no SIM_ parameter {name} (see docs/parameters.md)")
    try:
        lo, _, hi = values.partition(":")
        lo = float(lo)
        hi = float(hi) if hi else lo
    except ValueError:
        raise ValueError(f"--sim {setting!r}: expected NAME=LO:HI or NAME=VALUE with numbers") from None
    if not (p.min <= lo <= hi <= p.max):
        raise ValueError(f"--sim {setting!r}: {name} takes {p.min:g} to {p.max:g} {p.units}, LO <= HI".rstrip())
    return name, lo, hi


def nominal_sample(af: Airframe) -> dict:
    """The seed's own aircraft in the paper's conditions: calm air, perfect sensors, a full pack."""
    x = {name: getattr(af, name) for name in sorted(af.bounds)}
    x.update(wind_mps=0.0, wind_from_deg=0.0, turbulence_w20_mps=0.0, gyro_noise_scale=0.0, baro_noise_scale=0.0,
             pitot_noise_scale=0.0, battery_charge=1.0, sim_seed=0)
    return x


# --- a campaign ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Campaign:
    """Everything a run needs, picklable (it travels to pool workers and Dask workers)."""
    scenario: str                    # "step-response" or a mission file's path
    seed: int = 0
    distribution: str = "normal"
    env: Environment = STEP_ENVIRONMENT
    airframe: Airframe | None = None
    params: dict = field(default_factory=dict)
    windows: dict | None = None      # step-response windows (s), default mc_scenarios.WINDOW_S
    items: tuple = ()                # mission items (scenario = a mission file), its fence and rally
    fence: tuple = ()
    rally: tuple = ()
    home: tuple = ()
    max_s: float = 1800.0

    @property
    def is_mission(self) -> bool:
        return self.scenario != "step-response"


def fly_run(campaign: Campaign, index: int | None, keep_series: bool = False) -> dict:
    """Run `index` of the campaign (None: the nominal aircraft), never raising: an error is recorded.
    keep_series keeps a step-response run's time series (for plotting a replay)."""
    record = _record(campaign, index)
    try:
        aircraft = S.sampled_airframe(campaign.airframe or load_airframe(), record["sample"])
        params = Params(campaign.params)
        if campaign.is_mission:
            out = S.mission_run(aircraft, record["sample"], campaign.items, campaign.home, params,
                                campaign.max_s, campaign.fence, campaign.rally)
        else:
            out = S.step_response_run(aircraft, record["sample"], params, campaign.windows, keep_series)
    except Exception as e:  # noqa: BLE001 - a run's failure is data, the campaign goes on
        record["error"] = f"{type(e).__name__}: {e}"
        return record
    record["trim_s"], record["flight_s"] = out.pop("trim_s"), out.pop("flight_s")
    if "series" in out:
        record["series"] = out.pop("series")
    record["outcome"] = out
    record["ok"] = True
    return record


def _record(campaign: Campaign, index: int | None, error: str | None = None) -> dict:
    """A run's record before it flies (or, with `error`, the record of a run that could not)."""
    af = campaign.airframe or load_airframe()
    x = nominal_sample(af) if index is None else sample(af, campaign.seed, index, campaign.distribution, campaign.env)
    record = {"run": index, "seed": campaign.seed, "sample": x, "ok": False}
    if error is not None:
        record["error"] = error
    return record


class Progress:
    """Runs done, rate and time left, on stderr (one line redrawn on a terminal)."""

    def __init__(self, total: int, stream=None, now=time.monotonic) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.stream = stream if stream is not None else sys.stderr
        self.now = now
        self.t0 = now()
        self._last = -1.0
        self.tty = getattr(self.stream, "isatty", lambda: False)()

    def update(self, record: dict) -> None:
        self.done += 1
        self.failed += not record["ok"]
        t = self.now()
        if not (self.done == self.total or t - self._last >= (0.2 if self.tty else 5.0)):
            return
        self._last = t
        elapsed = t - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 30
        bar = "#" * int(width * self.done / self.total) + "-" * (width - int(width * self.done / self.total))
        line = (f"[{bar}] {self.done}/{self.total} runs  {rate:.1f} runs/s  "
                f"{'left ' + _duration(left) if self.done < self.total else 'took ' + _duration(elapsed)}"
                + (f"  {self.failed} failed" if self.failed else ""))
        end = "\r" if self.tty and self.done < self.total else "\n"
        print(line.ljust(79), end=end, file=self.stream, flush=True)


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    return f"{int(s // 60)}m{int(s % 60):02d}s" if s >= 60 else f"{s:.0f}s"


def run_campaign(campaign: Campaign, runs: int, workers: int = 1, scheduler: str | None = None,
                 progress: Progress | None = None, fly=fly_run) -> list[dict]:
    """Runs 0..runs-1, in index order whatever order they finished in: serially (workers = 1), in a
    process pool, or on the Dask cluster at `scheduler`. `fly(campaign, index) -> record` flies
    one run (a module-level function: it is sent to the workers by name)."""
    indices = list(range(runs))
    done: dict[int, dict] = {}

    def note(rec: dict) -> None:
        done[rec["run"]] = rec
        if progress is not None:
            progress.update(rec)
    if scheduler:
        _on_dask(campaign, indices, scheduler, note, fly)
    elif workers <= 1:
        for k in indices:
            note(fly(campaign, k))
    else:
        _in_pool(campaign, indices, workers, note, fly)
    return [done[k] for k in indices]


WORKER_DIED = "worker process died flying this run"


def _in_pool(campaign: Campaign, indices: list[int], workers: int, note, fly) -> None:
    """A process pool holding one run per worker, so that when a worker dies (killed, out of
    memory, a crash in compiled code) the runs it may have been flying are known. Those are flown
    again one at a time in a fresh pool; one that kills its worker even alone is recorded as
    failed, and the campaign goes on."""
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool
    todo, suspects = deque(indices), deque()
    while todo or suspects:
        alone = bool(suspects)
        queue, width = (suspects, 1) if alone else (todo, workers)
        running: dict = {}
        pool = ProcessPoolExecutor(max_workers=width)
        try:
            while queue or running:
                while queue and len(running) < width:
                    k = queue.popleft()
                    running[pool.submit(fly, campaign, k)] = k
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for f in finished:
                    rec = f.result()  # raises BrokenProcessPool if a worker died
                    del running[f]
                    note(rec)
        except BrokenProcessPool as e:
            if alone:
                (k,) = running.values()
                note(_record(campaign, k, f"{WORKER_DIED} ({e})"))
            else:
                suspects.extend(sorted(running.values()))
        finally:
            pool.shutdown(wait=False, cancel_futures=True)


def _on_dask(campaign: Campaign, indices: list[int], scheduler: str, note, fly) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise RuntimeError("--scheduler needs Dask: pip install '.[cluster]'") from None
    with Client(scheduler, timeout="20s") as client:
        shared = client.scatter(campaign, broadcast=True)  # sent once, not with every run
        futures = client.map(fly, [shared] * len(indices), indices, pure=False)
        run_of = {f.key: k for f, k in zip(futures, indices)}
        lost = []
        for f in as_completed(futures):
            try:
                note(f.result())
            except Exception:  # noqa: BLE001 - a worker died under it, or under a run beside it
                lost.append(run_of[f.key])
        # Flown again one at a time, with the campaign sent along (the scattered copy dies with
        # the workers that held it): only a run that kills its worker alone fails.
        for k in sorted(lost):
            try:
                note(client.submit(fly, campaign, k, pure=False).result())
            except Exception as e:  # noqa: BLE001 - Dask gave up on it (KilledWorker): recorded
                note(_record(campaign, k, f"{WORKER_DIED}: {type(e).__name__}: {e}"))


# --- the report ---------------------------------------------------------------------------

# A campaign's runs "meet the paper" when each metric is within the paper's value plus a margin:
# times (rise, peak, settling) within TIME_MARGIN of it (relative), overshoot and steady-state
# error within PCT_MARGIN percentage points of it.
TIME_MARGIN = 0.20
PCT_MARGIN = 5.0


def spec_limit(metric: str, paper: float, time_margin: float = TIME_MARGIN, pct_margin: float = PCT_MARGIN) -> float:
    return paper * (1.0 + time_margin) if metric.endswith("_s") else paper + pct_margin


def _values(records: list[dict], key: str) -> np.ndarray:
    """The metric over the runs that flew, a metric never reached (not settled within the window,
    diverged) as +inf: it ranks worst and makes the percentiles it reaches say so."""
    out = []
    for r in records:
        if r["ok"]:
            v = r["outcome"].get(key)
            out.append(math.inf if v is None else float(v))  # (a bool counts as 0 or 1)
    return np.array(out, dtype=float)


def percentiles(v: np.ndarray) -> dict:
    """5th, 50th and 95th percentiles as order statistics (no interpolation, so an unreached
    metric's +inf stays inf, reported as None: "not reached in that share of runs")."""
    if v.size == 0:
        return {"p5": None, "median": None, "p95": None, "n": 0}
    p5, p50, p95 = np.percentile(v, [5, 50, 95], method="inverted_cdf")
    return {"p5": _finite_or_none(p5), "median": _finite_or_none(p50), "p95": _finite_or_none(p95), "n": int(v.size)}


def _finite_or_none(x: float):
    return float(x) if math.isfinite(x) else None


def sensitivity(records: list[dict], inputs: list[str], outputs: list[str]) -> dict:
    """Spearman rank correlation of every input with every output over the runs that flew:
    {output: [{"input", "rho", "p", "n"} by |rho| descending]}. Constant columns (an input not
    varied, an output the same in every run) have no rank correlation and are left out, and so is
    an output with fewer than 5 runs."""
    from scipy.stats import spearmanr
    ok = [r for r in records if r["ok"]]
    result = {}
    for out in outputs:
        y = _values(ok, out)
        rows = []
        if y.size >= 5 and np.unique(y).size > 1:
            for name in inputs:
                x = np.array([r["sample"][name] for r in ok], dtype=float)
                if np.unique(x).size < 2:
                    continue
                rho, p = spearmanr(x, y)
                if math.isfinite(rho):
                    rows.append({"input": name, "rho": float(rho), "p": float(p), "n": int(y.size)})
        rows.sort(key=lambda d: -abs(d["rho"]))
        result[out] = rows
    return result


def sampled_inputs(af: Airframe, env: Environment) -> list[str]:
    return sorted(af.bounds) + list(ENVIRONMENT_KEYS) + [name for name, lo, hi in env.sim if hi > lo]


def step_report(campaign: Campaign, records: list[dict], nominal: dict | None, wall_s: float, workers: int,
                time_margin: float = TIME_MARGIN, pct_margin: float = PCT_MARGIN) -> dict:
    af = campaign.airframe or load_airframe()
    ok = [r for r in records if r["ok"]]
    metrics = {}
    for loop in S.LOOPS:
        metrics[loop] = {}
        meets_all = np.ones(len(ok), dtype=bool)
        for m in S.METRICS:
            v = _values(ok, f"{loop}.{m}")
            paper = PAPER_TABLE[loop][m]
            limit = spec_limit(m, paper, time_margin, pct_margin)
            within = v <= limit
            meets_all &= within
            nominal_v = nominal["outcome"].get(f"{loop}.{m}") if nominal and nominal["ok"] else None
            # The same margins about this model's own nominal response: do the loops keep what
            # they do on the seed's aircraft anywhere inside the bounds?
            own = None if nominal_v is None or not v.size else float(
                100.0 * (v <= spec_limit(m, nominal_v, time_margin, pct_margin)).mean())
            metrics[loop][m] = {**percentiles(v), "paper": paper, "limit": limit, "nominal": nominal_v,
                                "within_pct": float(100.0 * within.mean()) if v.size else None,
                                "within_nominal_pct": own}
        diverged = sum(bool(r["outcome"].get(f"{loop}.diverged")) for r in ok)
        metrics[loop]["all_within_pct"] = float(100.0 * meets_all.mean()) if ok else None
        metrics[loop]["diverged"] = diverged
    outputs = [f"{loop}.{m}" for loop in S.LOOPS for m in S.METRICS]
    return {**_common(campaign, records, wall_s, workers, af),
            "windows_s": {"lead": S.LEAD_S, **(campaign.windows or S.WINDOW_S)},
            "steps": {"airspeed_mps": 1.0, "course_deg": 10.0, "altitude_m": 1.0},
            "spec": {"time_margin_pct": 100.0 * time_margin, "pct_margin_points": pct_margin,
                     "rule": "times <= paper x (1 + time margin); overshoot and steady-state error <= paper + "
                             "margin points; a metric not reached in its window fails"},
            "metrics": metrics,
            "sensitivity": sensitivity(records, sampled_inputs(af, campaign.env), outputs)}


def mission_report(campaign: Campaign, records: list[dict], wall_s: float, workers: int) -> dict:
    """Completion and crash rates over the runs that flew; the other outcomes' percentiles and
    sensitivities over the runs that did not crash (a crash's battery left says nothing)."""
    af = campaign.airframe or load_airframe()
    ok = [r for r in records if r["ok"]]
    intact = [r for r in ok if not r["outcome"]["crashed"]]
    n = len(ok)
    outcomes = {}
    for key in ("xtrack_rms_m", "xtrack_max_m", "alt_err_rms_m", "alt_err_max_m", "battery_left_pct", "duration_s",
                "energy_wh"):
        v = np.array([r["outcome"][key] for r in intact if r["outcome"][key] is not None], dtype=float)
        outcomes[key] = percentiles(v)
    failsafes: dict[str, int] = {}
    endings: dict[str, int] = {}
    for r in ok:
        o = r["outcome"]
        if o["failsafe"]:
            failsafes[o["failsafe"]] = failsafes.get(o["failsafe"], 0) + 1
        endings[o["end_reason"]] = endings.get(o["end_reason"], 0) + 1
    inputs = sampled_inputs(af, campaign.env)
    return {**_common(campaign, records, wall_s, workers, af),
            "completion_rate_pct": 100.0 * sum(r["outcome"]["completed"] for r in ok) / n if n else None,
            "crash_rate_pct": 100.0 * sum(r["outcome"]["crashed"] for r in ok) / n if n else None,
            "failsafes": failsafes, "endings": endings, "outcomes": outcomes, "outcomes_over_runs": len(intact),
            "sensitivity": {**sensitivity(ok, inputs, ["completed", "crashed"]),
                            **sensitivity(intact, inputs, MISSION_SENSITIVITY)}}


MISSION_SENSITIVITY = ["xtrack_rms_m", "xtrack_max_m", "alt_err_rms_m", "battery_left_pct", "duration_s"]


def _common(campaign: Campaign, records: list[dict], wall_s: float, workers: int, af: Airframe) -> dict:
    ok = [r for r in records if r["ok"]]
    trim = np.array([r["trim_s"] for r in ok]) * 1e3
    flight = np.array([r["flight_s"] for r in ok]) * 1e3
    env = campaign.env
    return {
        "scenario": campaign.scenario, "runs": len(records), "seed": campaign.seed, "workers": workers,
        "sampling": {
            "distribution": campaign.distribution,
            "rule": ("normal, mean the bounds' midpoint, sigma = (high - low) / (2 x 1.96)"
                     if campaign.distribution == "normal" else "uniform within the bounds"),
            "coefficients": {k: list(af.bounds[k]) for k in sorted(af.bounds)},
            "wind_mps": [0.0, env.wind_max_mps], "wind_from_deg": [0.0, 360.0],
            "turbulence_w20_mps": [0.0, env.turbulence_max_w20_mps],
            "noise_scale": list(env.noise_scale), "battery_charge": list(env.battery_charge),
            "sim": {name: [lo, hi] for name, lo, hi in env.sim}},
        "failed": [{"run": r["run"], "seed": r["seed"], "error": r["error"]} for r in records if not r["ok"]],
        "timing": {"wall_s": wall_s, "runs_per_s": len(records) / wall_s if wall_s > 0 else None,
                   "trim_ms_median": float(np.median(trim)) if ok else None,
                   "flight_ms_median": float(np.median(flight)) if ok else None,
                   "cpu_s_total": float((trim.sum() + flight.sum()) / 1e3)},
    }


# --- text -----------------------------------------------------------------------------------

PLACEBO = "KM_seed"  # on record in the data file, not used by the model: its |rho| is the noise floor


def _cell(v, window: float | None = None) -> str:
    if v is None:
        return f">{window:g}s" if window is not None else "-"
    return f"{v:.3f}"


def _sampling_lines(r: dict) -> list[str]:
    s = r["sampling"]
    return [f"sampled: {len(s['coefficients'])} coefficients with 95 % bounds ({s['rule']}); wind 0-"
            f"{s['wind_mps'][1]:g} m/s from any direction; turbulence W20 0-{s['turbulence_w20_mps'][1]:g} m/s; "
            f"gyro, baro and pitot errors x{s['noise_scale'][0]:g}-{s['noise_scale'][1]:g} of the data file's; "
            f"initial charge {100 * s['battery_charge'][0]:.0f}-{100 * s['battery_charge'][1]:.0f} %"
            + "".join(f"; {n} {lo:g}" + (f" to {hi:g}" if hi > lo else "") for n, (lo, hi) in s.get("sim", {}).items())]


def _tail_lines(r: dict, outputs: list[str], top: int = 3) -> list[str]:
    lines = [f"sensitivity (Spearman rank correlation, top {top}; * p < 0.01 over at least 10 runs):"]
    placebo = []
    for out in outputs:
        rows = r["sensitivity"].get(out, [])
        cells = [f"{d['input']} {d['rho']:+.2f}{'*' if d['p'] < 0.01 and d['n'] >= 10 else ''}" for d in rows[:top]]
        lines.append(f"  {out:<34} " + (", ".join(cells) if cells else "(constant or under 5 runs: no ranking)"))
        placebo += [abs(d["rho"]) for d in rows if d["input"] == PLACEBO]
    if placebo:
        lines.append(f"  (KM, sampled but unused by the model, reaches |rho| {max(placebo):.2f}: "
                     "correlations below that are noise)")
    t = r["timing"]
    lines.append(f"failed runs: {len(r['failed'])}" + "".join(
        f"\n  run {f['run']} (seed {f['seed']}): {f['error']}" for f in r["failed"][:10]))
    if t["trim_ms_median"] is not None:
        lines.append(f"wall time {t['wall_s']:.1f} s for {r['runs']} runs on {r['workers']} worker(s) "
                     f"({t['runs_per_s']:.1f} runs/s); per run (CPU, median): trim {t['trim_ms_median']:.1f} ms, "
                     f"flight {t['flight_ms_median']:.0f} ms")
    return lines


def step_text(r: dict) -> str:
    w = r["windows_s"]
    sp = r["spec"]
    lines = [f"Monte Carlo, step-response: {r['runs']} runs, seed {r['seed']}", *_sampling_lines(r),
             f"steps +1 m/s, +10 deg, +1 m from a trim at 18 m/s, 100 m, after {w['lead']:g} s level; windows "
             f"airspeed {w['airspeed']:g} s, course {w['course']:g} s, altitude {w['altitude']:g} s "
             "(steady-state error: mean of the window's last 2 s)",
             f"within = share of runs within the paper's value + margin (times +{sp['time_margin_pct']:g} %, "
             f"overshoot and error +{sp['pct_margin_points']:g} points); vs nom. = the same margins about the "
             "nominal, the seed's aircraft in calm air with perfect sensors",
             f"{'loop':<9}{'metric':<24}{'p5':>9}{'median':>9}{'p95':>9}{'nominal':>9}{'paper':>9}{'limit':>9}"
             f"{'within':>9}{'vs nom.':>9}"]
    for loop in S.LOOPS:
        d = r["metrics"][loop]
        for m in S.METRICS:
            e = d[m]
            win = w[loop] if m.endswith("_s") else None
            lines.append(f"{loop:<9}{m:<24}{_cell(e['p5'], win):>9}{_cell(e['median'], win):>9}"
                         f"{_cell(e['p95'], win):>9}{_cell(e['nominal'], win):>9}{e['paper']:>9.3f}{e['limit']:>9.3f}"
                         f"{_pct(e['within_pct']):>9}{_pct(e['within_nominal_pct']):>9}")
        lines.append(f"{loop:<9}{'all five within':<24}{_pct(d['all_within_pct']):>63}"
                     + (f"   diverged in {d['diverged']} runs" if d["diverged"] else ""))
    lines.append("(>Ns: not reached within the N s window in that share of runs)")
    return "\n".join(lines + _tail_lines(r, [f"{loop}.{m}" for loop in S.LOOPS for m in S.METRICS]))


def _pct(v, unit: str = "%") -> str:
    """A share for the text report; '-' when no run flew (every run failed)."""
    return "-" if v is None else f"{v:.1f}{unit}"


def mission_text(r: dict) -> str:
    lines = [f"Monte Carlo, mission {r['scenario']}: {r['runs']} runs, seed {r['seed']}", *_sampling_lines(r),
             f"completed {_pct(r['completion_rate_pct'], ' %')}, crashed {_pct(r['crash_rate_pct'], ' %')}"
             + (", failsafes: " + ", ".join(f"{k} {v}" for k, v in r["failsafes"].items()) if r["failsafes"] else "")
             + "; runs ended: " + ", ".join(f"{k} {v}" for k, v in sorted(r["endings"].items(), key=lambda kv: -kv[1])),
             f"{'outcome':<22}{'p5':>9}{'median':>9}{'p95':>9}"]
    lines.append(f"(over the {r['outcomes_over_runs']} runs that did not crash)")
    for key, e in r["outcomes"].items():
        lines.append(f"{key:<22}{_cell(e['p5']):>9}{_cell(e['median']):>9}{_cell(e['p95']):>9}")
    return "\n".join(lines + _tail_lines(r, list(r["sensitivity"])))


def campaign_for(scenario: str, seed: int = 0, distribution: str = "normal", max_s: float = 1800.0) -> Campaign:
    """The campaign for a scenario name or a mission file (loaded and validated here, so a bad file
    is refused before any run starts: MissionFileError naming the line or item)."""
    if scenario == "step-response":
        return Campaign(scenario, seed, distribution, STEP_ENVIRONMENT)
    from pathlib import Path
    from gcs_tools import missionfile
    if not Path(scenario).is_file():
        raise ValueError(f"--scenario {scenario!r}: neither 'step-response' nor a mission file that exists")
    plan = missionfile.load(scenario)
    if len(plan.mission) < 2:
        raise ValueError(f"{scenario}: the mission has no items after home")
    return Campaign(scenario, seed, distribution, MISSION_ENVIRONMENT, items=tuple(plan.mission),
                    fence=tuple(plan.fence), rally=tuple(plan.rally), home=plan.home, max_s=max_s)


def replay_text(record: dict) -> str:
    lines = [f"run {record['run']} of campaign seed {record['seed']}: "
             + ("flew" if record["ok"] else f"FAILED: {record['error']}"), "sample:"]
    lines += [f"  {k:<22} {v:.6g}" for k, v in record["sample"].items()]
    if record["ok"]:
        lines.append("outcome:")
        lines += [f"  {k:<34} {v:.4g}" if isinstance(v, float) else f"  {k:<34} {v}"
                  for k, v in record["outcome"].items()]
        lines.append(f"CPU: trim {1e3 * record['trim_s']:.1f} ms, flight {1e3 * record['flight_s']:.0f} ms")
    for f in record.get("plots", []):
        lines.append(f"plot: {f}")
    return "\n".join(lines)
