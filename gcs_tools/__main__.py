"""`uav-gcs`: ground tools for the simulated flying wing."""
from __future__ import annotations

import argparse
import json
import sys


def _print(result, as_json: bool, text) -> None:
    print(json.dumps(result, indent=2) if as_json else text(result))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="uav-gcs", description=__doc__)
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
    p = sub.add_parser("params-doc", help="write docs/parameters.md from the parameter table")
    p.add_argument("--out", default="docs/parameters.md")
    p = sub.add_parser("up", help="start simulator and autopilot; ground stations connect")
    p.add_argument("--speedup", default="1", help="real time x N, or 'max' (lockstep)")
    p.add_argument("--gcs", action="append", help="ground-station URL for the autopilot, repeatable "
                   "(default udpout:127.0.0.1:14550 and tcpin:127.0.0.1:5760)")
    p.add_argument("--state-dir", default=".uav-state", help="where the autopilot keeps parameters and plans")
    p.add_argument("sim_args", nargs=argparse.REMAINDER,
                   help="after --: uav-sitl options (--home LAT,LON,ALT --wind SPEED,FROM[,TURB] --seed N)")
    args = parser.parse_args(argv)

    if args.command == "step-response":
        from .step_response import plot, step_responses, table
        result, runs = step_responses()
        if args.plot:
            result["plots"] = plot(runs, args.plot)
        _print(result, args.json, table)
        return 0
    if args.command == "tune":
        from dataclasses import asdict
        from sitl.airframe import load_airframe
        from .tune import design, inner_loop_margins, rounded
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
        from .compare import compare_path_managers
        result = compare_path_managers()
        def text(r):
            return "\n".join([r["mission"]] + [
                f"{k:<20} corner overshoot {r[k]['corner_overshoot_m']:6.1f} m, cross-track RMS "
                f"{r[k]['xtrack_rms_m']:5.1f} m, max {r[k]['xtrack_max_m']:5.1f} m"
                for k in ("paper_radius_switch", "fillet_half_plane")])
        _print(result, args.json, text)
        return 0
    if args.command == "bench":
        from .bench import bench
        result = bench(args.seconds, args.repeats)
        _print(result, args.json, lambda r: (
            f"in-process closed loop: {r['in_process_realtime_factor']:.1f}x real time (median of {r['repeats']}); "
            f"flight model alone: {r['physics_only_realtime_factor']:.1f}x"))
        return 0
    if args.command == "params-doc":
        from autopilot.params import markdown_table
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(markdown_table())
        print(f"wrote {args.out}")
        return 0
    if args.command == "up":
        from .stack import up
        if args.sim_args and args.sim_args[0] == "--":
            args.sim_args = args.sim_args[1:]
        return up(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
