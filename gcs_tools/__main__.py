"""`uav-gcs`: ground tools for the simulated flying wing."""
from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys
from typing import Callable, NamedTuple

from uavlink.urls import parse_port

from harness.stack import HIL_PORT


class Subcommand(NamedTuple):
    help: str
    arguments: tuple  # (flags, options) pairs for add_argument, in the order --help lists them
    run: Callable[[argparse.Namespace], int]


# Every subcommand, in the order `uav-gcs --help` lists them. Its module is imported by its run
# only: `uav-gcs --help` should not wait for the simulator or the analysis to load.
SUBCOMMANDS: dict[str, Subcommand] = {}


def arg(*flags, **options) -> tuple:
    """One add_argument call of a subcommand, as (flags, options)."""
    return flags, options


def subcommand(name: str, help: str, *arguments):
    """Register `run(args) -> exit code` as subcommand `name` taking `arguments` (see arg)."""
    def register(run):
        SUBCOMMANDS[name] = Subcommand(help, arguments, run)
        return run
    return register


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        from .client import load_key
        args.key = load_key(args.signing_key) if args.signing_key else None
    except ValueError as e:
        print(f"uav-gcs: error: {e}", file=sys.stderr)
        return 2
    if getattr(args, "plot", None) or args.command == "plot":   # before a flight, not after it
        from analysis.plotting import PlotsUnavailable, pyplot
        try:
            pyplot()
        except PlotsUnavailable as e:
            print(f"uav-gcs {args.command}: error: {e}", file=sys.stderr)
            return 2
    return SUBCOMMANDS[args.command].run(args)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="uav-gcs", description=__doc__)
    parser.add_argument("--signing-key", metavar="FILE", help="sign what is sent to a vehicle with this MAVLink 2 "
                        "key (32 raw bytes, 64 hex digits or a passphrase), as `uav-autopilot --signing-key`")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, cmd in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=cmd.help)
        for flags, options in cmd.arguments:
            p.add_argument(*flags, **options)
    return parser


def _port(text: str) -> int:
    try:
        return parse_port(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _print(result, as_json: bool, text) -> None:
    print(json.dumps(result, indent=2) if as_json else text(result))


def _reported(run):
    """A subcommand whose failures (no vehicle, a bad file or argument) are one line on stderr
    and exit code 2, not a traceback."""
    @functools.wraps(run)
    def reported(args) -> int:
        from .client import ClientError
        try:
            return run(args)
        except (ClientError, ValueError, OSError) as e:
            print(f"uav-gcs {args.command}: error: {e}", file=sys.stderr)
            return 2
    return reported


def _client(args):
    from .client import Client
    return Client(args.connect, signing_key=args.key, sysid=getattr(args, "sysid", None))


def _sysid(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if not 1 <= v <= 255:
        raise argparse.ArgumentTypeError(f"system id {text!r}: 1-255")
    return v


def _offset(text: str) -> tuple[float, float]:
    try:
        east, north = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"home offset {text!r}: expected EAST,NORTH metres") from None
    if not (math.isfinite(east) and math.isfinite(north)):
        raise argparse.ArgumentTypeError(f"home offset {text!r}: finite metres")
    return east, north


JSON = arg("--json", action="store_true")
# A client command's vehicle: the first autopilot heard at --connect, or system --sysid N of
# several on a shared link (uav-gcs up --count N: udpin:127.0.0.1:14550 hears them all).
CONNECT = (arg("--connect", default="tcp:127.0.0.1:5760"),
           arg("--sysid", type=_sysid, metavar="N", help="talk to system N of several on the link"))
FORCE = arg("--force", action="store_true")


# --- analysis, in-process -------------------------------------------------------------------------

@subcommand("step-response", "the paper's step tests, in-process, beside the paper's table",
            JSON, arg("--plot", metavar="DIR", help="write one PNG per loop into DIR"))
def step_response(args) -> int:
    from analysis.step_response import plot, step_responses, table
    result, runs = step_responses()
    if args.plot:
        result["plots"] = plot(runs, args.plot)
    _print(result, args.json, table)
    return 0


@subcommand("tune", "successive loop closure on the linear model: gains and margins; --search: "
            "gains searched for the paper's step table on the nonlinear closed loop",
            arg("--search", action="store_true",
                help="search the seven loops' gains for the paper's step-response table (analysis/tune_search.py)"),
            arg("--budget", help="--search: evaluations (default 900, about 5 min) or seconds as '300s'"),
            arg("--seed", type=int, help="--search: seed of the sampling stage (default 0)"),
            arg("--out", metavar="FILE.param",
                help="--search: write the found gains here (default tune-search.param; MAVProxy format)"),
            JSON)
def tune(args) -> int:
    if args.search:
        return _tune_search(args)
    for option in ("budget", "seed", "out"):
        if getattr(args, option) is not None:
            print(f"uav-gcs tune: error: --{option} is an option of --search", file=sys.stderr)
            return 2
    from dataclasses import asdict
    from sitl.airframe import load_airframe
    from analysis.tune import design, inner_loop_margins, rounded
    af = load_airframe()
    gains, report = design(af)
    gains = rounded(gains)
    result = {"gains": asdict(gains), "design": {k: v for k, v in report.items() if k != "coefficients"},
              "coefficients": {k: float(v) for k, v in report["coefficients"].items()},
              "margins": {str(v): inner_loop_margins(af, gains, v) for v in (14.0, 18.0, 24.0)}}

    def text(r):
        lines = [f"{k:<11} kp={v['kp']:<9g} ki={v['ki']:<9g} kd={v['kd']:g}" for k, v in r["gains"].items()]
        for v, m in r["margins"].items():
            lines.append(f"at {float(v):.0f} m/s: " + ", ".join(
                f"{loop} PM {x['phase_margin_deg']:.0f} deg GM {x['gain_margin_db']:.1f} dB" for loop, x in m.items()))
        return "\n".join(lines)
    _print(result, args.json, text)
    return 0


def _tune_search(args) -> int:
    """`tune --search`: the found gains, a table against the paper's and the defaults, the margins;
    the gains written as a parameter file (fly it with `--param NAME=VALUE` per line)."""
    from pathlib import Path
    from autopilot.persistence import format_param_file
    from analysis import tune_search as ts
    from sitl.airframe import load_airframe
    try:
        budget = ts.parse_budget(args.budget) if args.budget is not None else ts.Budget(ts.DEFAULT_BUDGET)
    except ValueError as e:
        print(f"uav-gcs tune: error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out or "tune-search.param")
    if out.is_dir() or not out.parent.is_dir():
        print(f"uav-gcs tune: error: --out {out}: not a file in an existing directory", file=sys.stderr)
        return 2
    seed = 0 if args.seed is None else args.seed
    progress = (lambda line: print(line, file=sys.stderr, flush=True)) if not args.json else None
    result = ts.as_dict(ts.search(load_airframe(), budget=budget, seed=seed, progress=progress))
    found = {"CTRL_GAIN_SET": 1, **result["found"]["gains"]}   # the gains act only in gain set 1
    out.write_text(format_param_file(found, comment=(
        f"uav-gcs tune --search --seed {seed} --budget {args.budget or ts.DEFAULT_BUDGET}: the seven loops' gains; "
        f"cost {result['found']['cost']:.3f}, margins {'kept' if result['found']['feasible'] else 'NOT kept'}")))
    result["param_file"] = str(out)
    result["fly_args"] = " ".join(f"--param {n}={v:g}" for n, v in found.items())
    _print(result, args.json, lambda r: ts.text(r) + f"\nwrote {r['param_file']}; fly it: uav-gcs fly MISSION {r['fly_args']}")
    return 0


@subcommand("compare-paths", "the paper's path manager vs fillets on a square mission", JSON)
def compare_paths(args) -> int:
    from analysis.compare import compare_path_managers
    result = compare_path_managers()

    def text(r):
        return "\n".join([r["mission"]] + [
            f"{k:<20} corner overshoot {r[k]['corner_overshoot_m']:6.1f} m, cross-track RMS "
            f"{r[k]['xtrack_rms_m']:5.1f} m, max {r[k]['xtrack_max_m']:5.1f} m"
            for k in ("paper_radius_switch", "fillet_half_plane")])
    _print(result, args.json, text)
    return 0


@subcommand("bench", "closed-loop in-process real-time factor",
            arg("--seconds", type=float, default=120.0, help="simulated seconds per repeat"),
            arg("--repeats", type=int, default=3), JSON)
def bench(args) -> int:
    from analysis.bench import bench as measure
    result = measure(args.seconds, args.repeats)
    _print(result, args.json, lambda r: (
        f"in-process closed loop: {r['in_process_realtime_factor']:.1f}x real time (median of {r['repeats']}); "
        f"flight model alone: {r['physics_only_realtime_factor']:.1f}x; two processes over UDP in lockstep: "
        f"{r['udp_realtime_factor']:.1f}x"
        + (f"; JSBSim c172x (C++) alone: {r['jsbsim_c172x_realtime_factor']:.1f}x"
           if r["jsbsim_c172x_realtime_factor"] else "")
        + f"\nat 1x: control period p50 {r['realtime_1x']['control_period_p50_ms']:.2f} ms, "
        f"p99 {r['realtime_1x']['control_period_p99_ms']:.2f} ms; CPU autopilot "
        f"{r['realtime_1x']['autopilot_cpu_pct']:.1f} %, simulator {r['realtime_1x']['simulator_cpu_pct']:.1f} %"
        + (f"; in-process / JSBSim {r['in_process_vs_jsbsim']:.2f}" if r["in_process_vs_jsbsim"] else "")
        + f"\nan in-process exchange takes {r['in_process_exchange_us']:.0f} us, of which the MAVLink codec alone "
        f"(parsing and packing this mission's frames again) {r['mavlink_us_per_exchange']['total']:.0f} us "
        f"({100 * r['mavlink_share_of_exchange']:.0f} %; pymavlink's alone would take "
        f"{r['mavlink_us_per_exchange']['pymavlink_total']:.0f} us)"
        + f"\nuav-gcs fly {r['fly']['mission']} --speedup max: {r['fly']['sim_s']:.0f} s of flight in "
        f"{r['fly']['wall_s']:.1f} s, start-up included: {r['fly']['realtime_factor']:.1f}x"
        + f"\nMonte Carlo step responses: {r['montecarlo']['runs']} runs on {r['montecarlo']['workers']} workers in "
        f"{r['montecarlo']['wall_s']:.1f} s ({r['montecarlo']['runs_per_s']:.2f} runs/s; 1000 runs: "
        f"{r['montecarlo']['projected_1000_runs_s']:.0f} s)"))
    return 0


# --- flying missions ------------------------------------------------------------------------------

@subcommand("fly", "fly a mission file and report (exit 1 when it did not complete)",
            arg("file", nargs="+", help="QGC WPL 110 .waypoints or QGroundControl .plan (with --count N: "
                                        "one, moved to each vehicle's home, or N, one each)"),
            arg("--count", type=int, default=1, metavar="N",
                help="N vehicles at once, each its own simulator and autopilot (ids from --sysid-start)"),
            arg("--sysid-start", type=_sysid, default=1, metavar="K", help="--count: the first system id"),
            arg("--speedup", default="max", help="real time x N, or 'max' (lockstep)"),
            arg("--wind", help="SPEED,FROM_DEG[,TURBULENCE_W20]"),
            arg("--seed", type=int),
            arg("--connect", help="fly on a running stack at this URL instead of starting one"),
            arg("--check", nargs="?", const="auto", help="expectations file (default: FILE's .expect.toml)"),
            arg("--param", action="append", default=[], metavar="NAME=VALUE",
                help="set a vehicle parameter before the flight (repeatable; over the file's [params])"),
            arg("--sim", action="append", default=[], metavar="NAME=VALUE",
                help="set a SIM_ parameter of the simulated world before the flight, e.g. SIM_WIND_SPD=5 or "
                     "WIND_SPD=5 (repeatable; over the file's [sim])"),
            arg("--terrain", metavar="DIR",
                help="SRTM .hgt tiles the started simulator and autopilot fly over (by default level ground at home)"),
            JSON, arg("--plot", metavar="FILE.png"))
def fly(args) -> int:
    from pathlib import Path
    from .fly import check, expectations_for, fly as fly_mission, load_expectations, plot_report, vehicle_params
    from .missionfile import MissionFileError
    if args.count != 1 or len(args.file) > 1:
        return _fly_fleet(args)
    mission = Path(args.file[0])
    try:
        doc = {}
        if args.check:
            exp = expectations_for(mission) if args.check == "auto" else Path(args.check)
            if exp is None:
                raise ValueError(f"{mission}: no expectations file {mission.with_suffix('.expect.toml')}")
            doc = load_expectations(exp)
        cond = doc.get("conditions", {})
        wind = _wind(args.wind) if args.wind else cond.get("wind")
        seed = args.seed if args.seed is not None else cond.get("seed")
        progress = None if args.json else (lambda line: print(line, flush=True))
        params = {**vehicle_params(doc), **_settings(args.param, args.sim)}
        sim_args = []
        if args.terrain:
            if args.connect:
                raise ValueError("--terrain is for the stack fly starts: the one at --connect has its own")
            from uavmath.terrain import SrtmTerrain
            SrtmTerrain(args.terrain)   # a directory without usable tiles is refused before anything starts
            sim_args = ["--terrain", args.terrain]
        report = fly_mission(mission, args.speedup, wind, seed, args.connect, cond.get("max_sim_s", 1800.0),
                     progress=progress, signing_key=args.key, params=params, sim_args=sim_args)
    except (MissionFileError, ValueError, RuntimeError) as e:
        print(f"uav-gcs fly: error: {e}", file=sys.stderr)
        return 2
    result = report.as_dict()
    if doc:
        result["check_failures"] = check(report, doc)
    if args.plot:
        result["plot"] = plot_report(report, args.plot)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k in ("completed", "crashed", "landed", "waypoints_reached", "waypoints_total", "xtrack_rms_m",
                  "xtrack_max_m", "alt_err_rms_m", "airspeed_err_rms_mps", "sim_time_s", "wall_time_s",
                  "battery_used_mAh", "battery_remaining_pct", "end_reason", "geotag_count", "capture_worst_m",
                  "legs_uncaptured", "xtrack_mid_rms_m", "overshoot_worst_m"):
            v = result[k]
            print(f"{k:<24} {v:.2f}" if isinstance(v, float) else f"{k:<24} {v}")
        if report.legs:
            from .legs import Leg, table
            print("\nper waypoint leg, from the flown track:\n" + table([Leg(**d) for d in report.legs]))
        for f in result.get("check_failures", []):
            print(f"CHECK FAILED: {f}")
    ok = report.completed if "completed" not in doc.get("expect", {}) else True
    return 0 if ok and not result.get("check_failures") else 1


def _fly_fleet(args) -> int:
    """`fly FILE... --count N` (gcs_tools/fleet_fly.py): per vehicle its file's expectations
    (--check), conditions and parameters, as a single `fly` takes them; exit 1 unless every
    vehicle completed and passed."""
    from pathlib import Path
    from .fleet_fly import assign, expecting, fleet_summary, fly_fleet, judged
    from .fly import expectations_for, load_expectations
    from .missionfile import MissionFileError
    try:
        for option, given in (("--connect", args.connect), ("--plot", args.plot), ("--terrain", args.terrain)):
            if given:
                raise ValueError(f"{option} flies one vehicle: leave out --count")
        paths = [Path(f) for f in args.file]
        assignments = assign(paths, args.count, args.sysid_start, args.seed if args.seed is not None else 0)
        extra = _settings(args.param, args.sim)
        for a in assignments:
            doc = {}
            if args.check:
                exp = expectations_for(a.path) if args.check == "auto" else Path(args.check)
                if exp is None:
                    raise ValueError(f"{a.path}: no expectations file {a.path.with_suffix('.expect.toml')}")
                doc = load_expectations(exp)
            expecting(a, doc, _wind(args.wind) if args.wind else None, args.seed, extra)
    except (MissionFileError, ValueError) as e:
        print(f"uav-gcs fly: error: {e}", file=sys.stderr)
        return 2
    progress = None if args.json else (lambda line: print(line, flush=True))
    reports = fly_fleet(assignments, args.speedup, progress)
    vehicles, passed = judged(assignments, reports)
    result = {"fleet": {**fleet_summary(assignments, reports), "passed": passed}, "vehicles": vehicles}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        f = _f
        print("| sysid | mission | completed | landed | waypoints | xtrack RMS m | sim s | wall s | battery left % |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for d in vehicles:
            print(f"| {d['sysid']} | {Path(d['mission']).name} | {d['completed']} | {d['landed']} | "
                  f"{d['waypoints_reached']}/{d['waypoints_total']} | {f(d['xtrack_rms_m'])} | {f(d['sim_time_s'], 0)} | "
                  f"{f(d['wall_time_s'])} | {f(d['battery_remaining_pct'], 0)} |")
            for failure in d.get("check_failures", []):
                print(f"CHECK FAILED (sysid {d['sysid']}): {failure}")
        s = result["fleet"]
        print(f"fleet: {s['completed']}/{s['vehicles']} completed, {s['crashed']} crashed, {s['landed']} landed; "
              f"{'passed' if passed else 'FAILED'}")
    return 0 if passed else 1


@subcommand("montecarlo", "robustness campaign over the seed's 95 %% bounds, wind, noise, battery",
            arg("--runs", type=int, default=100),
            arg("--seed", type=int, default=0),
            arg("--scenario", default="step-response", help="step-response, or a mission file to fly"),
            arg("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: all cores)"),
            arg("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://HOST:8786)"),
            arg("--distribution", choices=("normal", "uniform"), default="normal",
                help="normal: the bounds are +-1.96 sigma; uniform: within the bounds"),
            arg("--replay", type=int, metavar="K", help="fly run K of the campaign alone and show it"),
            arg("--wind-max", type=float, metavar="M_S", help="steady wind drawn in [0, M_S]"),
            arg("--turbulence-max", type=float, metavar="W20", help="Dryden W20 drawn in [0, W20] m/s"),
            arg("--noise-scale", metavar="LO,HI", help="sensor error scale range (x the data file's)"),
            arg("--battery", metavar="LO,HI", help="initial charge range, percent"),
            arg("--time-margin", type=float, default=20.0, help="percent over the paper's times allowed"),
            arg("--pct-margin", type=float, default=5.0,
                help="percentage points over the paper's overshoot and steady-state error allowed"),
            arg("--max-sim-s", type=float, default=1800.0, help="mission scenario: simulated time limit"),
            arg("--sim", action="append", default=[], metavar="NAME=LO:HI",
                help="draw a SIM_ parameter uniform in [LO, HI] for each run (NAME=VALUE: fixed), "
                     "e.g. SIM_GPS_LAG_MS=100:400, SIM_BARO_DRIFT=-0.05:0.05"),
            arg("--param", action="append", default=[], metavar="NAME=VALUE",
                help="a vehicle parameter for every run (a mission: AHRS_EKF_TYPE=10 flies the truth; the step tests: the loops' gains)"),
            JSON, arg("--plot", metavar="DIR", help="histograms and tornado charts (a replay: its step responses)"))
def montecarlo(args) -> int:
    from analysis import montecarlo as mc
    from .missionfile import MissionFileError
    try:
        campaign = _campaign(args)
    except (MissionFileError, ValueError) as e:   # (ParamError is a ValueError)
        print(f"uav-gcs montecarlo: error: {e}", file=sys.stderr)
        return 2
    if args.replay is not None:
        record = mc.fly_run(campaign, args.replay, keep_series=bool(args.plot) and not campaign.is_mission)
        if args.plot and "series" in record:
            from analysis.mc_plots import plot_replay
            record["plots"] = plot_replay(record, args.plot)
        record.pop("series", None)
        _print(record, args.json, mc.replay_text)
        return 0 if record["ok"] else 1
    return _run_campaign(args, campaign)


def _campaign(args):
    """The campaign the arguments describe, checked before anything flies."""
    from dataclasses import replace
    from analysis import montecarlo as mc
    if args.runs < 1:
        raise ValueError(f"--runs {args.runs}: at least 1 run")
    if args.workers < 1:
        raise ValueError(f"--workers {args.workers}: at least 1")
    if args.replay is not None and args.replay < 0:
        raise ValueError(f"--replay {args.replay}: run numbers start at 0")
    campaign = mc.campaign_for(args.scenario, args.seed, args.distribution, args.max_sim_s)
    env = campaign.env
    if args.wind_max is not None:
        env = replace(env, wind_max_mps=_nonnegative(args.wind_max, "--wind-max"))
    if args.turbulence_max is not None:
        env = replace(env, turbulence_max_w20_mps=_nonnegative(args.turbulence_max, "--turbulence-max"))
    env = replace(env, noise_scale=_pair(args.noise_scale, "--noise-scale") or env.noise_scale,
                  battery_charge=_pair(args.battery, "--battery", 0.01) or env.battery_charge)
    if not (0.0 < env.battery_charge[0] and env.battery_charge[1] <= 1.0):
        raise ValueError(f"--battery {args.battery}: charges within (0, 100] %")
    env = replace(env, sim=tuple(mc.sim_range(s) for s in args.sim))
    params = _settings(args.param, [])
    if any(name.startswith("SIM_") for name in params):
        raise ValueError("--param: the SIM_ parameters are drawn with --sim NAME=LO:HI (or --sim NAME=VALUE)")
    from autopilot.params import Params
    Params(params)   # ParamError naming an unknown name or a refused value
    return replace(campaign, env=env, params=params)


def _run_campaign(args, campaign) -> int:
    import time
    from pathlib import Path
    from analysis import montecarlo as mc
    progress = mc.Progress(args.runs)
    t0 = time.perf_counter()
    try:
        records = mc.run_campaign(campaign, args.runs, args.workers, args.scheduler, progress)
    except (RuntimeError, OSError) as e:
        print(f"uav-gcs montecarlo: error: {e}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    workers = "dask" if args.scheduler else args.workers
    if campaign.is_mission:
        report = mc.mission_report(campaign, records, wall, workers)
        text = mc.mission_text
    else:
        report = mc.step_report(campaign, records, mc.fly_run(campaign, None), wall, workers,
                                args.time_margin / 100.0, args.pct_margin)
        text = mc.step_text
    if args.plot:
        from analysis.mc_plots import plot_campaign
        report["plots"] = plot_campaign(report, records, Path(args.plot))
    if args.json:
        report["records"] = records
    _print(report, args.json, text)
    return 0


def _pair(text: str | None, name: str, scale: float = 1.0) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(v) * scale for v in text.split(","))
    except ValueError:
        raise ValueError(f"{name} {text!r}: expected LO,HI") from None
    if not (0.0 <= lo <= hi and math.isfinite(hi)):
        raise ValueError(f"{name} {text!r}: expected finite 0 <= LO <= HI")
    return lo, hi


def _nonnegative(v: float, name: str) -> float:
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"{name} {v!r}: expected a finite number >= 0")
    return v


# --- a vehicle: its plans, parameters and commands ------------------------------------------------

@subcommand("mission", "upload, download or clear the mission, fence and rally points; "
            "check a mission file offline",
            arg("action", choices=("upload", "download", "clear", "check")),
            arg("file", nargs="?", help=".waypoints or .plan"),
            *CONNECT,
            arg("--wind", help="check: SPEED,FROM_DEG[,TURBULENCE_W20] as uav-gcs fly takes it"),
            arg("--battery", type=float, metavar="PCT", default=100.0, help="check: initial charge, percent"),
            arg("--seed", type=int, default=0, help="check: seed of the predicting flight"),
            arg("--clearance", type=float, default=20.0, metavar="M",
                help="check: lowest height above the ground below which an item is a warning"),
            arg("--terrain", metavar="DIR", help="check: SRTM .hgt tiles for the ground (by default level with home)"),
            JSON)
def mission(args) -> int:
    return _mission_check(args) if args.action == "check" else _mission_transfer(args)


@_reported
def _mission_transfer(args) -> int:
    from . import commands
    if args.action == "upload":
        from .missionfile import load
        if not args.file:
            raise ValueError("mission upload needs a FILE")
        load(args.file)  # a malformed file is refused before connecting
        return commands.mission_upload(_client(args), args.file)
    c = _client(args)
    if args.action == "download":
        if not args.file:
            raise ValueError("mission download needs a FILE (.waypoints or .plan)")
        return commands.mission_download(c, args.file)
    return commands.mission_clear(c)


def _mission_check(args) -> int:
    from analysis.mission_check import check, text
    from .missionfile import MissionFileError
    try:
        if not args.file:
            raise ValueError("mission check needs a FILE (.waypoints or .plan)")
        wind = _wind(args.wind)
        if not 0.0 < args.battery <= 100.0:
            raise ValueError(f"--battery {args.battery:g}: percent within (0, 100]")
        if not args.clearance >= 0.0:
            raise ValueError(f"--clearance {args.clearance:g}: metres >= 0")
        terrain = None
        if args.terrain:
            from uavmath.terrain import SrtmTerrain
            terrain = SrtmTerrain(args.terrain)
        result = check(args.file, wind=wind, battery_pct=args.battery, seed=args.seed, clearance_m=args.clearance,
                       terrain=terrain)
    except (MissionFileError, ValueError) as e:
        print(f"uav-gcs mission check: error: {e}", file=sys.stderr)
        return 2
    _print(result, args.json, text)
    return 0 if result["feasible"] else 1


def _wind(text: str | None) -> tuple[float, float, float]:
    """--wind SPEED,FROM_DEG[,TURBULENCE_W20]; calm when not given."""
    from sitl.wind import parse_wind
    return (0.0, 0.0, 0.0) if text is None else parse_wind(text)


PARAM_ARGUMENTS = {"list": 0, "get": None, "set": 2, "save": 1, "load": 1}  # None: any number


@subcommand("param", "list, get, set, save or load parameters",
            arg("action", choices=tuple(PARAM_ARGUMENTS)), arg("args", nargs="*"), *CONNECT, JSON)
@_reported
def param(args) -> int:
    from . import commands
    c = _client(args)
    need = PARAM_ARGUMENTS[args.action]
    if need is not None and len(args.args) != need:
        raise ValueError(f"param {args.action} takes {need} argument(s)")
    return commands.param(c, args.action, args.args, args.json)


@subcommand("arm", "arm (with the arming checks)", FORCE, *CONNECT)
@_reported
def arm(args) -> int:
    from . import commands
    return commands.arm(_client(args), args.force)


@subcommand("disarm", "disarm", FORCE, *CONNECT)
@_reported
def disarm(args) -> int:
    from . import commands
    return commands.disarm(_client(args), args.force)


@subcommand("mode", "change mode (MANUAL, FBWA, AUTO, RTL, LOITER, TAKEOFF, GUIDED, ...)", arg("name"), *CONNECT)
@_reported
def mode(args) -> int:
    from . import commands
    return commands.mode(_client(args), args.name)


@subcommand("rtl", "return to launch", *CONNECT)
@_reported
def rtl(args) -> int:
    from . import commands
    return commands.rtl(_client(args))


@subcommand("takeoff", "hand-launch takeoff to ALT metres", arg("alt", type=float), *CONNECT)
@_reported
def takeoff(args) -> int:
    from . import commands
    return commands.takeoff(_client(args), args.alt)


@subcommand("goto", "fly to and orbit LAT LON at ALT metres above home (GUIDED)",
            arg("lat", type=float), arg("lon", type=float), arg("alt", type=float), *CONNECT)
@_reported
def goto(args) -> int:
    from . import commands
    return commands.goto(_client(args), args.lat, args.lon, args.alt)


# --- logs -----------------------------------------------------------------------------------------

@subcommand("record", "record telemetry to a .tlog (Ctrl-C stops)",
            arg("file"), CONNECT[0], arg("--duration", type=float, help="stop after this many seconds"))
@_reported
def record(args) -> int:
    from . import logs
    return logs.record(args.connect, args.file, args.duration, args.key)


@subcommand("plot", "ground track, altitude, airspeed, battery and modes from a .tlog or an onboard .BIN",
            arg("log", help="a .tlog (uav-gcs record) or a DataFlash .BIN (uav-gcs logs download)"), arg("--out", required=True, help="PNG file"),
            arg("--mission", help="mission file whose waypoints to draw (if the log has no upload)"))
@_reported
def plot(args) -> int:
    from . import logs
    return logs.plot(args.log, args.out, args.mission)


@subcommand("watch", "live view: mode, position, altitude, airspeed, battery, waypoint",
            *CONNECT, arg("--once", action="store_true", help="print one view and exit"),
            arg("--all", action="store_true", help="every vehicle on the link, a line each (a fleet)"))
@_reported
def watch(args) -> int:
    from . import logs
    if args.all:
        return logs.watch_fleet(args.connect, args.once, args.key)
    return logs.watch(args.connect, args.once, args.key, args.sysid)


@subcommand("logs", "the vehicle's onboard logs (DataFlash .BIN): list them, download one",
            arg("action", choices=["list", "download"]), arg("id", nargs="?", type=int, help="log id (download)"),
            arg("file", nargs="?", help="where to write it (download)"), *CONNECT, JSON)
@_reported
def logs(args) -> int:
    from . import logs as onboard
    if args.action == "download" and (args.id is None or args.file is None):
        raise ValueError("download needs a log id and a file: uav-gcs logs download ID FILE")
    c = _client(args)
    try:
        if args.action == "list":
            return onboard.onboard_list(c, args.json)
        return onboard.onboard_download(c, args.id, args.file)
    finally:
        c.close()


# --- many flights ---------------------------------------------------------------------------------

def _settings(params: list[str], sims: list[str]) -> dict[str, float]:
    """--param NAME=VALUE and --sim NAME=VALUE (SIM_ optional) as the vehicle's parameters."""
    from uavlink.sim_params import sim_name
    out = {}
    for option, settings in (("--param", params), ("--sim", sims)):
        for setting in settings:
            name, _, value = setting.partition("=")
            try:
                out[sim_name(name) if option == "--sim" else name.strip()] = float(value)
            except ValueError:
                raise ValueError(f"{option} {setting!r}: expected NAME=VALUE with a number") from None
    return out


@subcommand("regress", "fly every mission in a directory against its expectations; a table",
            arg("directory", nargs="?", default="missions"),
            arg("--param", action="append", default=[], metavar="NAME=VALUE",
                help="set a vehicle parameter before every flight, over each file's [params] "
                     "(e.g. AHRS_EKF_TYPE=10: fly on the simulator's truth)"),
            arg("--sim", action="append", default=[], metavar="NAME=VALUE",
                help="set a SIM_ parameter before every flight, over each file's [sim]"),
            arg("--count", type=int, default=1, metavar="N",
                help="fly each mission with N vehicles at once on one clock (as fly --count N: the file "
                     "moved to each vehicle's home, seed + i each); a mission passes when every vehicle does"),
            JSON)
def regress(args) -> int:
    from pathlib import Path
    from .fly import expectations_for, load_expectations
    try:
        extra = _settings(args.param, args.sim)
        if args.count != 1:
            from harness.fleet import check_count
            check_count(args.count, 1)
    except ValueError as e:
        print(f"uav-gcs regress: {e}", file=sys.stderr)
        return 2
    missions = [m for m in sorted(Path(args.directory).iterdir())
                if m.suffix in (".waypoints", ".plan") and expectations_for(m) is not None]
    if args.count == 1:
        return _regress_one(missions, extra, args.json)
    from .fleet_fly import assign, expecting, fleet_summary, fly_fleet, judged
    rows = []
    for m in missions:
        doc = load_expectations(expectations_for(m))
        assignments = [expecting(a, doc, extra=extra) for a in assign([m], args.count)]
        reports = fly_fleet(assignments, "max")
        vehicles, passed = judged(assignments, reports)
        rows.append({"mission": m.name, "passed": passed, "fleet": fleet_summary(assignments, reports),
                     "vehicles": vehicles})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"| mission | result | vehicles passed (of {args.count}) | completed | landed | worst xtrack RMS m | "
              "worst capture m | worst alt err RMS m | worst estimate err: pos m | sim s max | wall s |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in rows:
            vs, s = r["vehicles"], r["fleet"]
            ok = sum(not v.get("check_failures") and v["completed"] for v in vs)
            print(f"| {r['mission']} | {'pass' if r['passed'] else 'FAIL'} | {ok} | {s['completed']} | {s['landed']} | "
                  f"{_f(s['xtrack_rms_m_worst'])} | {_f(s['capture_worst_m_worst'], 0)} | "
                  f"{_f(s['alt_err_rms_m_worst'])} | {_f(s['position_err_max_m_worst'])} | "
                  f"{_f(s['sim_time_s_max'], 0)} | {_f(s['wall_time_s'])} |")
            for v in vs:
                for failure in v.get("check_failures", []):
                    print(f"  {r['mission']} sysid {v['sysid']}: {failure}")
    return 0 if all(r["passed"] for r in rows) else 1


def _f(v, digits: int = 1) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def _regress_one(missions, extra: dict, as_json: bool) -> int:
    from .fly import expectations_for, fly_with_expectations
    rows, failed = [], 0
    for m in missions:
        report, failures = fly_with_expectations(m, expectations_for(m), extra_params=extra)
        failed += bool(failures)
        rows.append({**report.as_dict(), "mission": m.name, "passed": not failures, "failures": failures})
    if as_json:
        print(json.dumps(rows, indent=2))
    else:
        print("| mission | result | completed | landed | waypoints | xtrack RMS / max m | legs: worst capture m | "
              "legs: mean mid-80 % RMS m | legs: worst overshoot m | alt err RMS m | estimate err max: att deg / pos m / wind m/s | "
              "sim s | wall s | battery left % |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        f = _f
        for r in rows:
            never = f" ({r['legs_uncaptured']}/{len(r['legs'])} never)" if r["legs_uncaptured"] else ""
            est = r["estimation"]
            print(f"| {r['mission']} | {'pass' if r['passed'] else 'FAIL'} | {r['completed']} | {r['landed']} | "
                  f"{r['waypoints_reached']}/{r['waypoints_total']} | {f(r['xtrack_rms_m'])} / {f(r['xtrack_max_m'])} | "
                  f"{f(r['capture_worst_m'], 0)}{never} | {f(r['xtrack_mid_rms_m'])} | {f(r['overshoot_worst_m'])} | "
                  f"{f(r['alt_err_rms_m'])} | {f(est.get('attitude_err_max_deg'))} / {f(est.get('position_err_max_m'))} / "
                  f"{f(est.get('wind_err_max_mps'))} | "
                  f"{f(r['sim_time_s'], 0)} | {f(r['wall_time_s'])} | "
                  f"{f(r['battery_remaining_pct'], 0)} |")
    return 1 if failed else 0


@subcommand("soak", "simulated hours of missions and mode changes in lockstep: memory, loop timing drift, "
            "waypoints (exit 1 on failure)",
            arg("--hours", type=float, default=2.0, help="simulated hours"), arg("--seed", type=int, default=1), JSON)
def soak(args) -> int:
    from analysis.soak import soak as soak_run, text
    result = soak_run(args.hours, args.seed, progress=None if args.json else (lambda s: print(s, flush=True)))
    _print(result, args.json, text)
    return 0 if result["passed"] else 1


# --- the parameter reference and the stack ------------------------------------------------------------------------------------

@subcommand("params-doc", "write docs/parameters.md from the parameter table",
            arg("--out", default="docs/parameters.md"))
def params_doc(args) -> int:
    from autopilot.params import markdown_table
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(markdown_table())
    print(f"wrote {args.out}")
    return 0


@subcommand("up", "start simulator and autopilot; ground stations connect",
            arg("--speedup", default="1", help="real time x N, or 'max' (lockstep)"),
            arg("--gcs", action="append", help="ground-station URL for the autopilot, repeatable "
                "(default udpout:127.0.0.1:14550 and tcpin:127.0.0.1:5760)"),
            arg("--state-dir", default=".uav-state", help="where the autopilot keeps parameters and plans"),
            arg("--hil-port", type=_port, default=HIL_PORT, metavar="PORT",
                help="UDP port on loopback for the simulator-autopilot link (another stack beside "
                     f"this one needs another; default {HIL_PORT}; vehicle i of a fleet: PORT+10*i)"),
            arg("--count", type=int, default=1, metavar="N",
                help="N vehicles, as sim_vehicle.py --count N --auto-sysid: system ids from --sysid-start, "
                     "STATE_DIR/vehicle-ID each, listening links (tcpin, udpin) on port+10*i, udpout links "
                     "shared (QGroundControl on UDP 14550 sees them all)"),
            arg("--sysid-start", type=_sysid, metavar="K",
                help="the first vehicle's SYSID_THISMAV (default 1; one vehicle: the state directory's)"),
            arg("--home-offset", type=_offset, metavar="EAST,NORTH",
                help="metres from one vehicle's home to the next (default 20,0: a line abreast, eastwards)"),
            arg("--swarm", metavar="FILE",
                help="homes from a swarm file in ArduPilot's format: INSTANCE=EAST,NORTH,UP,HEADING lines, "
                     "instances from 0 (the others stay on the --home-offset line)"),
            arg("sim_args", nargs=argparse.REMAINDER,
                help="after --: uav-sitl options (--home LAT,LON,ALT --wind SPEED,FROM[,TURB] --seed N "
                     "--terrain DIR; the autopilot gets the same --terrain)"))
def up(args) -> int:
    from harness.stack import up as start_stack
    if args.sim_args and args.sim_args[0] == "--":
        args.sim_args = args.sim_args[1:]
    return start_stack(args)


if __name__ == "__main__":
    sys.exit(main())
