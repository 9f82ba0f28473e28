"""`uav-gcs`: ground tools for the simulated flying wing."""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

from uavlink.urls import parse_port

from harness.stack import HIL_PORT


def _print(result, as_json: bool, text) -> None:
    print(json.dumps(result, indent=2) if as_json else text(result))



def _port(text: str) -> int:
    try:
        return parse_port(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="uav-gcs", description=__doc__)
    parser.add_argument("--signing-key", metavar="FILE", help="sign what is sent to a vehicle with this MAVLink 2 "
                        "key (32 raw bytes, 64 hex digits or a passphrase), as `uav-autopilot --signing-key`")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("step-response", help="the paper's step tests, in-process, beside the paper's table")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", metavar="DIR", help="write one PNG per loop into DIR")
    p = sub.add_parser("tune", help="successive loop closure on the linear model: gains and margins")
    p.add_argument("--json", action="store_true")
    p = sub.add_parser("compare-paths", help="the paper's path manager vs fillets on a square mission")
    p.add_argument("--json", action="store_true")
    p = sub.add_parser("bench", help="closed-loop in-process real-time factor")
    p.add_argument("--seconds", type=float, default=120.0, help="simulated seconds per repeat")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    p = sub.add_parser("fly", help="fly a mission file and report (exit 1 when it did not complete)")
    p.add_argument("file", help="QGC WPL 110 .waypoints or QGroundControl .plan")
    p.add_argument("--speedup", default="max", help="real time x N, or 'max' (lockstep)")
    p.add_argument("--wind", help="SPEED,FROM_DEG[,TURBULENCE_W20]")
    p.add_argument("--seed", type=int)
    p.add_argument("--connect", help="fly on a running stack at this URL instead of starting one")
    p.add_argument("--check", nargs="?", const="auto", help="expectations file (default: FILE's .expect.toml)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", metavar="FILE.png")
    connect_default = "tcp:127.0.0.1:5760"
    p = sub.add_parser("montecarlo", help="robustness campaign over the seed's 95 %% bounds, wind, noise, battery")
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scenario", default="step-response", help="step-response, or a mission file to fly")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://HOST:8786)")
    p.add_argument("--distribution", choices=("normal", "uniform"), default="normal",
                   help="normal: the bounds are +-1.96 sigma; uniform: within the bounds")
    p.add_argument("--replay", type=int, metavar="K", help="fly run K of the campaign alone and show it")
    p.add_argument("--wind-max", type=float, metavar="M_S", help="steady wind drawn in [0, M_S]")
    p.add_argument("--turbulence-max", type=float, metavar="W20", help="Dryden W20 drawn in [0, W20] m/s")
    p.add_argument("--noise-scale", metavar="LO,HI", help="sensor error scale range (x the data file's)")
    p.add_argument("--battery", metavar="LO,HI", help="initial charge range, percent")
    p.add_argument("--time-margin", type=float, default=20.0, help="percent over the paper's times allowed")
    p.add_argument("--pct-margin", type=float, default=5.0,
                   help="percentage points over the paper's overshoot and steady-state error allowed")
    p.add_argument("--max-sim-s", type=float, default=1800.0, help="mission scenario: simulated time limit")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", metavar="DIR", help="histograms and tornado charts (a replay: its step responses)")
    p = sub.add_parser("mission", help="upload, download or clear the mission, fence and rally points; "
                       "check a mission file offline")
    p.add_argument("action", choices=("upload", "download", "clear", "check"))
    p.add_argument("file", nargs="?", help=".waypoints or .plan")
    p.add_argument("--connect", default=connect_default)
    p.add_argument("--wind", help="check: SPEED,FROM_DEG[,TURBULENCE_W20] as uav-gcs fly takes it")
    p.add_argument("--battery", type=float, metavar="PCT", default=100.0, help="check: initial charge, percent")
    p.add_argument("--seed", type=int, default=0, help="check: seed of the predicting flight")
    p.add_argument("--clearance", type=float, default=20.0, metavar="M",
                   help="check: lowest altitude above home allowed (terrain clearance; the ground is level with home)")
    p.add_argument("--json", action="store_true")
    p = sub.add_parser("param", help="list, get, set, save or load parameters")
    p.add_argument("action", choices=("list", "get", "set", "save", "load"))
    p.add_argument("args", nargs="*")
    p.add_argument("--connect", default=connect_default)
    p.add_argument("--json", action="store_true")
    for name, helptext in (("arm", "arm (with the arming checks)"), ("disarm", "disarm")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("--force", action="store_true")
        p.add_argument("--connect", default=connect_default)
    p = sub.add_parser("mode", help="change mode (MANUAL, FBWA, AUTO, RTL, LOITER, TAKEOFF, GUIDED, ...)")
    p.add_argument("name")
    p.add_argument("--connect", default=connect_default)
    p = sub.add_parser("rtl", help="return to launch")
    p.add_argument("--connect", default=connect_default)
    p = sub.add_parser("takeoff", help="hand-launch takeoff to ALT metres")
    p.add_argument("alt", type=float)
    p.add_argument("--connect", default=connect_default)
    p = sub.add_parser("goto", help="fly to and orbit LAT LON at ALT metres above home (GUIDED)")
    p.add_argument("lat", type=float)
    p.add_argument("lon", type=float)
    p.add_argument("alt", type=float)
    p.add_argument("--connect", default=connect_default)
    p = sub.add_parser("record", help="record telemetry to a .tlog (Ctrl-C stops)")
    p.add_argument("file")
    p.add_argument("--connect", default=connect_default)
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p = sub.add_parser("plot", help="ground track, altitude, airspeed and battery from a .tlog")
    p.add_argument("log")
    p.add_argument("--out", required=True, help="PNG file")
    p.add_argument("--mission", help="mission file whose waypoints to draw (if the log has no upload)")
    p = sub.add_parser("watch", help="live view: mode, position, altitude, airspeed, battery, waypoint")
    p.add_argument("--connect", default=connect_default)
    p.add_argument("--once", action="store_true", help="print one view and exit")
    p = sub.add_parser("regress", help="fly every mission in a directory against its expectations; a table")
    p.add_argument("directory", nargs="?", default="missions")
    p.add_argument("--json", action="store_true")
    p = sub.add_parser("soak", help="simulated hours of missions and mode changes in lockstep: memory, loop "
                       "timing drift, waypoints (exit 1 on failure)")
    p.add_argument("--hours", type=float, default=2.0, help="simulated hours")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--json", action="store_true")
    p = sub.add_parser("params-doc", help="write docs/parameters.md from the parameter table")
    p.add_argument("--out", default="docs/parameters.md")
    p = sub.add_parser("up", help="start simulator and autopilot; ground stations connect")
    p.add_argument("--speedup", default="1", help="real time x N, or 'max' (lockstep)")
    p.add_argument("--gcs", action="append", help="ground-station URL for the autopilot, repeatable "
                   "(default udpout:127.0.0.1:14550 and tcpin:127.0.0.1:5760)")
    p.add_argument("--state-dir", default=".uav-state", help="where the autopilot keeps parameters and plans")
    p.add_argument("--hil-port", type=_port, default=HIL_PORT, metavar="PORT",
                   help="UDP port on loopback for the simulator-autopilot link (another stack beside "
                        f"this one needs another; default {HIL_PORT})")
    p.add_argument("sim_args", nargs=argparse.REMAINDER,
                   help="after --: uav-sitl options (--home LAT,LON,ALT --wind SPEED,FROM[,TURB] --seed N)")
    args = parser.parse_args(argv)
    try:
        from .client import load_key
        args.key = load_key(args.signing_key) if args.signing_key else None
    except ValueError as e:
        print(f"uav-gcs: error: {e}", file=sys.stderr)
        return 2

    if args.command == "step-response":
        from analysis.step_response import plot, step_responses, table
        result, runs = step_responses()
        if args.plot:
            result["plots"] = plot(runs, args.plot)
        _print(result, args.json, table)
        return 0
    if args.command == "tune":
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
    if args.command == "compare-paths":
        from analysis.compare import compare_path_managers
        result = compare_path_managers()
        def text(r):
            return "\n".join([r["mission"]] + [
                f"{k:<20} corner overshoot {r[k]['corner_overshoot_m']:6.1f} m, cross-track RMS "
                f"{r[k]['xtrack_rms_m']:5.1f} m, max {r[k]['xtrack_max_m']:5.1f} m"
                for k in ("paper_radius_switch", "fillet_half_plane")])
        _print(result, args.json, text)
        return 0
    if args.command == "bench":
        from analysis.bench import bench
        result = bench(args.seconds, args.repeats)
        _print(result, args.json, lambda r: (
            f"in-process closed loop: {r['in_process_realtime_factor']:.1f}x real time (median of {r['repeats']}); "
            f"flight model alone: {r['physics_only_realtime_factor']:.1f}x; two processes over UDP in lockstep: "
            f"{r['udp_realtime_factor']:.1f}x"
            + (f"; JSBSim c172x (C++) alone: {r['jsbsim_c172x_realtime_factor']:.1f}x"
               if r["jsbsim_c172x_realtime_factor"] else "")
            + f"\nat 1x: control period p50 {r['realtime_1x']['control_period_p50_ms']:.2f} ms, "
            f"p99 {r['realtime_1x']['control_period_p99_ms']:.2f} ms; CPU autopilot "
            f"{r['realtime_1x']['autopilot_cpu_pct']:.1f} %, simulator {r['realtime_1x']['simulator_cpu_pct']:.1f} %"
            + f"\nan in-process exchange takes {r['in_process_exchange_us']:.0f} us, of which pymavlink alone "
            f"(parsing and packing this mission's frames again) {r['mavlink_us_per_exchange']['total']:.0f} us "
            f"({100 * r['mavlink_share_of_exchange']:.0f} %)"))
        return 0
    if args.command == "fly":
        return _fly(args)
    if args.command == "montecarlo":
        return _montecarlo(args)
    if args.command == "mission" and args.action == "check":
        return _mission_check(args)
    if args.command in ("mission", "param", "arm", "disarm", "mode", "rtl", "takeoff", "goto"):
        return _remote(args)
    if args.command in ("record", "plot", "watch"):
        from . import logs
        from .client import ClientError
        try:
            if args.command == "record":
                return logs.record(args.connect, args.file, args.duration, args.key)
            if args.command == "plot":
                return logs.plot(args.log, args.out, args.mission)
            return logs.watch(args.connect, args.once, args.key)
        except (ClientError, ValueError, OSError) as e:
            print(f"uav-gcs {args.command}: error: {e}", file=sys.stderr)
            return 2
    if args.command == "regress":
        return _regress(args)
    if args.command == "soak":
        from analysis.soak import soak, text
        result = soak(args.hours, args.seed, progress=None if args.json else (lambda s: print(s, flush=True)))
        _print(result, args.json, text)
        return 0 if result["passed"] else 1
    if args.command == "params-doc":
        from autopilot.params import markdown_table
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(markdown_table())
        print(f"wrote {args.out}")
        return 0
    if args.command == "up":
        from harness.stack import up
        if args.sim_args and args.sim_args[0] == "--":
            args.sim_args = args.sim_args[1:]
        return up(args)
    return 2


def _remote(args) -> int:
    from . import commands
    from .client import Client, ClientError
    from .missionfile import MissionFileError
    try:
        if args.command == "mission" and args.action == "upload":
            from .missionfile import load
            if not args.file:
                raise ValueError("mission upload needs a FILE")
            load(args.file)  # a malformed file is refused before connecting
        c = Client(args.connect, signing_key=args.key)
        if args.command == "mission":
            if args.action == "upload":
                return commands.mission_upload(c, args.file)
            if args.action == "download":
                if not args.file:
                    raise ValueError("mission download needs a FILE (.waypoints or .plan)")
                return commands.mission_download(c, args.file)
            return commands.mission_clear(c)
        if args.command == "param":
            need = {"list": 0, "get": None, "set": 2, "save": 1, "load": 1}[args.action]
            if need is not None and len(args.args) != need:
                raise ValueError(f"param {args.action} takes {need} argument(s)")
            return commands.param(c, args.action, args.args, args.json)
        return commands.simple(c, args.command, args)
    except (ClientError, MissionFileError, ValueError, OSError) as e:
        print(f"uav-gcs {args.command}: error: {e}", file=sys.stderr)
        return 2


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


def _montecarlo(args) -> int:
    import time
    from dataclasses import replace
    from pathlib import Path
    from analysis import montecarlo as mc
    from .missionfile import MissionFileError
    try:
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
        campaign = replace(campaign, env=env)
    except (MissionFileError, ValueError) as e:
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


def _nonnegative(v: float, name: str) -> float:
    import math
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"{name} {v!r}: expected a finite number >= 0")
    return v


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
        result = check(args.file, wind=wind, battery_pct=args.battery, seed=args.seed, clearance_m=args.clearance)
    except (MissionFileError, ValueError) as e:
        print(f"uav-gcs mission check: error: {e}", file=sys.stderr)
        return 2
    _print(result, args.json, text)
    return 0 if result["feasible"] else 1


def _wind(text: str | None) -> tuple[float, float, float]:
    """--wind SPEED,FROM_DEG[,TURBULENCE_W20]; calm when not given."""
    from sitl.wind import parse_wind
    return (0.0, 0.0, 0.0) if text is None else parse_wind(text)


def _regress(args) -> int:
    from pathlib import Path
    from .fly import expectations_for, fly_with_expectations
    rows, failed = [], 0
    for m in sorted(Path(args.directory).iterdir()):
        if m.suffix not in (".waypoints", ".plan") or expectations_for(m) is None:
            continue
        report, failures = fly_with_expectations(m, expectations_for(m))
        failed += bool(failures)
        rows.append({**report.as_dict(), "mission": m.name, "passed": not failures, "failures": failures})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print("| mission | result | completed | landed | waypoints | xtrack RMS / max m | alt err RMS m | "
              "sim s | wall s | battery left % |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        f = lambda v, d=1: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
        for r in rows:
            print(f"| {r['mission']} | {'pass' if r['passed'] else 'FAIL'} | {r['completed']} | {r['landed']} | "
                  f"{r['waypoints_reached']}/{r['waypoints_total']} | {f(r['xtrack_rms_m'])} / {f(r['xtrack_max_m'])} | "
                  f"{f(r['alt_err_rms_m'])} | {f(r['sim_time_s'], 0)} | {f(r['wall_time_s'])} | "
                  f"{f(r['battery_remaining_pct'], 0)} |")
    return 1 if failed else 0


def _fly(args) -> int:
    from pathlib import Path
    from .fly import check, expectations_for, fly, load_expectations, plot_report
    from .missionfile import MissionFileError
    mission = Path(args.file)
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
        report = fly(mission, args.speedup, wind, seed, args.connect, cond.get("max_sim_s", 1800.0),
                     progress=progress, signing_key=args.key)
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
                  "battery_used_mAh", "battery_remaining_pct", "end_reason"):
            v = result[k]
            print(f"{k:<24} {v:.2f}" if isinstance(v, float) else f"{k:<24} {v}")
        for f in result.get("check_failures", []):
            print(f"CHECK FAILED: {f}")
    ok = report.completed if "completed" not in doc.get("expect", {}) else True
    return 0 if ok and not result.get("check_failures") else 1


if __name__ == "__main__":
    sys.exit(main())
