"""`uav-sitl`: the simulator process and its analysis commands (trim, modes, bench)."""
from __future__ import annotations

import argparse
import json
import math
import sys

from .airframe import AirframeError, load_airframe


def _trim_table(d: dict) -> str:
    rows = [
        ("airspeed", f"{d['airspeed_mps']:.2f} m/s"), ("climb", f"{d['climb_deg']:.2f} deg"),
        ("turn radius", "straight" if d["turn_radius_m"] is None else f"{d['turn_radius_m']:.1f} m"),
        ("alpha", f"{d['alpha_deg']:.3f} deg"), ("beta", f"{d['beta_deg']:.3f} deg"),
        ("roll", f"{d['roll_deg']:.3f} deg"), ("pitch", f"{d['pitch_deg']:.3f} deg"),
        ("elevator (+ nose down)", f"{d['elevator_deg']:.3f} deg"), ("aileron", f"{d['aileron_deg']:.3f} deg"),
        ("throttle", f"{d['throttle']:.3f}"), ("thrust", f"{d['thrust_N']:.3f} N"),
        ("motor", f"{d['motor_rad_s']:.1f} rad/s ({d['motor_rpm']:.0f} rpm)"),
        ("battery", f"{d['current_A']:.2f} A at {d['voltage_V']:.2f} V, {d['power_W']:.1f} W"),
        ("shaft power", f"{d['shaft_power_W']:.1f} W"),
        ("CL, CD, L/D", f"{d['CL']:.4f}, {d['CD']:.4f}, {d['lift_to_drag']:.2f}"),
        ("endurance", f"{d['endurance_min']:.1f} min to {d['endurance_reserve_pct']:.0f} % reserve"),
        ("residual", f"{d['residual']:.1e}"),
        ("feasible", "yes" if d["feasible"] else "NO: " + "; ".join(d["problems"])),
    ]
    w = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{w}}  {v}" for k, v in rows)


def _modes_table(d: dict) -> str:
    lines = [f"modes at {d['airspeed_mps']:.1f} m/s (stick fixed, thrust constant)",
             f"{'mode':<13}{'eigenvalue':>24}{'wn rad/s':>10}{'damping':>9}{'period s':>10}{'T s':>8}  stability"]
    for name, m in d["modes"].items():
        ev = m["eigenvalue"]
        lam = f"{ev['real']:.4f}" + (f" +/- {ev['imag']:.4f}j" if ev["imag"] > 0 else "")
        per = f"{m['period_s']:.2f}" if "period_s" in m else "-"
        tc = f"{m['time_constant_s']:.2f}" if "time_constant_s" in m else "-"
        st = "stable" if m["stable"] else f"UNSTABLE (doubles in {m['time_to_double_s']:.1f} s)"
        lines.append(f"{name:<13}{lam:>24}{m['natural_frequency_rad_s']:>10.3f}{m['damping']:>9.3f}{per:>10}{tc:>8}  {st}")
    return "\n".join(lines)


def _condition(args):
    from .trim import TrimCondition
    radius = math.inf if args.turn_radius in (None, 0) else args.turn_radius
    return TrimCondition(args.airspeed, math.radians(args.climb_deg), radius)


def _speedup(text: str) -> float | None:
    if text == "max":
        return None
    v = float(text)
    if not (v > 0 and v < 1e4):
        raise argparse.ArgumentTypeError(f"speedup {text!r}: a positive factor or 'max'")
    return v


def _home(text: str):
    from .locations import resolve
    try:
        return resolve(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _wind(text: str):
    from .wind import parse_wind
    try:
        return parse_wind(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="uav-sitl", description=__doc__)
    parser.add_argument("--airframe", help="airframe TOML file (default: the paper's aircraft)")
    parser.add_argument("--autopilot", default="udpout:127.0.0.1:14560",
                        help="where the autopilot's HIL link listens (udpout:HOST:PORT)")
    parser.add_argument("--speedup", type=_speedup, default=1.0, help="real time x N, or 'max' for lockstep")
    parser.add_argument("--home", "-L", "--location", type=_home, default=None, dest="home",
                        help="LAT,LON,ALT[,HEADING] of the launch point (any sign), or a name from "
                             "sitl/data/locations.txt as sim_vehicle.py -L takes it (CMAC, Kingaroy, ...)")
    parser.add_argument("--wind", type=_wind, default=(0.0, 0.0, 0.0), help="SPEED,FROM_DEG[,TURBULENCE_W20]")
    parser.add_argument("--terrain", metavar="DIR",
                        help="SRTM .hgt tiles (S36E149.hgt, SRTM1 or SRTM3) for the ground under the aircraft; "
                             "without it the ground is level at home's altitude")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=None, help="stop after this many simulated seconds")
    parser.add_argument("--clock", metavar="udpout:HOST:PORT",
                        help="a fleet's one clock (uav-gcs up/fly --count N give it): each step waits for its leave")
    parser.add_argument("-v", "--verbose", action="store_true")
    sub = parser.add_subparsers(dest="command")
    p_trim = sub.add_parser("trim", help="trimmed steady flight at an airspeed, climb and turn radius")
    p_modes = sub.add_parser("modes", help="linearise about trim and print the modes of motion")
    for p in (p_trim, p_modes):
        p.add_argument("--airspeed", type=float, required=True, help="m/s")
        p.add_argument("--climb-deg", type=float, default=0.0, help="flight-path angle, deg (+ climbing)")
        p.add_argument("--turn-radius", type=float, default=None, help="m, + right turn, - left; default straight")
        p.add_argument("--json", action="store_true", help="print JSON")
    p_bench = sub.add_parser("bench", help="physics steps per second and real-time factor")
    p_bench.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per repeat")
    p_bench.add_argument("--repeats", type=int, default=5)
    p_bench.add_argument("--json", action="store_true")
    from .locations import join_negative_values
    args = parser.parse_args(join_negative_values(sys.argv[1:] if argv is None else list(argv),
                                                  ("--home", "-L", "--location")))
    try:
        af = load_airframe(args.airframe)
        if args.command is None:
            return _run(af, args)
        if args.command == "trim":
            from .trim import trim
            result = trim(af, _condition(args)).as_dict()
            print(json.dumps(result, indent=2) if args.json else _trim_table(result))
            return 0 if result["feasible"] else 1
        if args.command == "modes":
            from .modes import modes
            result = modes(af, _condition(args))
            print(json.dumps(result, indent=2) if args.json else _modes_table(result))
            return 0
        if args.command == "bench":
            from .bench import bench
            result = bench(args.seconds, args.repeats)
            if args.json:
                print(json.dumps(result, indent=2))
            else:
                print(f"physics {result['physics_rate_hz']:.0f} Hz: {result['steps_per_s']:.0f} steps/s "
                      f"(median of {result['repeats']}), {result['realtime_factor']:.1f}x real time"
                      + (f"; JSBSim c172x (C++) at 120 Hz in the same run: "
                         f"{result['jsbsim_c172x_realtime_factor']:.1f}x" if "jsbsim_c172x_realtime_factor" in result
                         else ""))
            return 0
    except (AirframeError, ValueError) as e:
        print(f"uav-sitl: error: {e}", file=sys.stderr)
        return 2
    return 2


def _run(af, args) -> int:
    import logging
    import random
    from uavlink.urls import parse_url
    from .process import run
    from .simulator import DEFAULT_HOME, Simulator
    from .wind import WindModel
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s uav-sitl %(levelname)s %(message)s")
    url = parse_url(args.autopilot)
    if url.kind != "udpout":
        raise ValueError(f"--autopilot {args.autopilot}: the HIL link is udpout:HOST:PORT")
    clock = parse_url(args.clock) if args.clock else None
    if clock is not None and clock.kind != "udpout":
        raise ValueError(f"--clock {args.clock}: the fleet's clock is udpout:HOST:PORT")
    from uavmath.terrain import SrtmTerrain
    speed, from_deg, w20 = args.wind
    wind = WindModel(random.Random(f"{args.seed}/wind"), WindModel.steady_from(speed, from_deg), w20_mps=w20)
    home = DEFAULT_HOME if args.home is None else args.home.home
    heading = 0.0 if args.home is None else math.radians(args.home.heading_deg)
    terrain = SrtmTerrain(args.terrain) if args.terrain else None
    sim = Simulator(af, home=home, seed=args.seed, wind=wind, heading_rad=heading, terrain=terrain)
    print(f"uav-sitl: terrain: {terrain.describe()}" if terrain else
          f"uav-sitl: terrain: none given, level ground at home altitude {home.alt_m:g} m", file=sys.stderr)
    return run(sim, url, args.speedup, args.duration, clock)


if __name__ == "__main__":
    from uavlink.lifetime import exit_now
    exit_now(main())
