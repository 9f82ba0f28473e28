"""The simple `uav-gcs` commands against a running stack: missions, parameters, arming, modes."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.persistence import StoreError, format_param_file, parse_param_file
from uavlink.param_types import float32

from . import missionfile
from .client import Client

KINDS = {"mission": mavlink.MAV_MISSION_TYPE_MISSION, "fence": mavlink.MAV_MISSION_TYPE_FENCE,
         "rally": mavlink.MAV_MISSION_TYPE_RALLY}


def _result_name(enum: str, value: int) -> str:
    e = mavlink.enums[enum].get(value)
    return e.name if e else str(value)


def mission_upload(c: Client, path: str) -> int:
    plan = missionfile.load(path)  # refused here, before anything is sent
    for name, items in (("fence", plan.fence), ("rally", plan.rally), ("mission", plan.mission)):
        if not items and name != "mission":
            continue
        result = c.upload(items, KINDS[name])
        print(f"{name}: {len(items)} items: {_result_name('MAV_MISSION_RESULT', result)}")
        if result != mavlink.MAV_MISSION_ACCEPTED:
            return 1
    return 0


def mission_download(c: Client, path: str) -> int:
    plan = missionfile.Plan(c.download(KINDS["mission"]), c.download(KINDS["fence"]), c.download(KINDS["rally"]))
    text = (missionfile.format_plan_json(plan) if path.endswith(".plan")
            else missionfile.format_waypoints(plan.mission))
    Path(path).write_text(text)
    print(f"wrote {path}: {len(plan.mission)} mission items, {len(plan.fence)} fence, {len(plan.rally)} rally")
    return 0


def mission_clear(c: Client) -> int:
    result = c.clear(mavlink.MAV_MISSION_TYPE_ALL)
    print(f"clear: {_result_name('MAV_MISSION_RESULT', result)}")
    return 0 if result == mavlink.MAV_MISSION_ACCEPTED else 1


def param(c: Client, action: str, args: list[str], as_json: bool) -> int:
    if action == "list":
        values = c.params()
        print(json.dumps(values, indent=2) if as_json else "\n".join(f"{k:<17}{v:g}" for k, v in values.items()))
        return 0
    if action == "get":
        values = c.params()
        missing = [n for n in args if n not in values]
        if missing:
            print(f"uav-gcs: unknown parameter(s): {', '.join(missing)}", file=sys.stderr)
            return 2
        for n in args:
            print(f"{n:<17}{values[n]:g}")
        return 0
    if action == "set":
        name, value = args
        got = c.set_param(name, float(value))
        if got != float32(float(value)):   # (the wire's float32)
            print(f"{name} refused, still {got:g}: " + "; ".join(c.statustexts[-1:]), file=sys.stderr)
            return 1
        print(f"{name} = {got:g}")
        return 0
    if action == "save":
        Path(args[0]).write_text(format_param_file(c.params()))
        print(f"wrote {args[0]}")
        return 0
    if action == "load":
        try:
            values = parse_param_file(Path(args[0]).read_text(), args[0])
        except (OSError, StoreError) as e:
            print(f"uav-gcs: {e}", file=sys.stderr)
            return 2
        known = c.params()
        bad = 0
        for name, value in values.items():
            if name not in known:
                print(f"skipped {name}: not a parameter of this vehicle")
                continue
            if c.set_param(name, value) != float32(value):
                print(f"refused {name} = {value:g}")
                bad += 1
        print(f"loaded {len(values) - bad} of {len(values)}")
        return 1 if bad else 0
    return 2


def arm(c: Client, force: bool) -> int:
    return _acknowledged(c, c.arm(force))


def disarm(c: Client, force: bool) -> int:
    return _acknowledged(c, c.disarm(force))


def mode(c: Client, name: str) -> int:
    return _acknowledged(c, c.set_mode(M.parse_mode(name)))


def rtl(c: Client) -> int:
    return _acknowledged(c, c.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH))


def takeoff(c: Client, alt: float) -> int:
    return _acknowledged(c, c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt))


def goto(c: Client, lat: float, lon: float, alt: float) -> int:
    return _acknowledged(c, c.command(mavlink.MAV_CMD_DO_REPOSITION, -1, mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
                                      0, 0, lat, lon, alt))


def _acknowledged(c: Client, result: int) -> int:
    """Print a command's MAV_RESULT, with the vehicle's last words when it was refused."""
    accepted = result == mavlink.MAV_RESULT_ACCEPTED
    print(_result_name("MAV_RESULT", result) + ("" if accepted else ": " + "; ".join(c.statustexts[-2:])))
    return 0 if accepted else 1
