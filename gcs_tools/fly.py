"""`uav-gcs fly FILE`: start the stack (or use --connect), upload, arm, AUTO, follow the flight
from telemetry, and report; `--check EXPECT` compares the report with an expectations file.

The report is computed only from what a ground station receives (MAVLink telemetry), so it means
the same against any autopilot that speaks this protocol.
"""
from __future__ import annotations

import math
import tempfile
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M
from autopilot.mission import NAV_COMMANDS
from uavmath.geodesy import Home, geodetic_to_ned

from . import missionfile
from .client import Client
from harness.stack import Stack, free_port

NAV = NAV_COMMANDS


FAILSAFE_TEXTS = ("Battery low", "Battery critical", "GCS heartbeat lost", "Fence breach")


@dataclass
class Report:
    mission: str
    completed: bool = False
    crashed: bool = False
    landed: bool = False
    waypoints_total: int = 0
    waypoints_reached: int = 0
    reached_sequence: list[int] = field(default_factory=list)
    xtrack_rms_m: float = math.nan
    xtrack_max_m: float = math.nan
    alt_err_rms_m: float = math.nan
    airspeed_err_rms_mps: float = math.nan
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    battery_used_mAh: float = 0.0
    battery_remaining_pct: float = math.nan
    landed_distance_from_home_m: float | None = None
    end_reason: str = ""
    telemetry_lost_frames: int = 0   # sequence gaps seen on the link (none on a healthy loopback)
    statustext: list[str] = field(default_factory=list)
    track: list[tuple[float, float, float, float]] = field(default_factory=list, repr=False)  # t, n, e, alt

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("track")
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


def load_expectations(path: str | Path) -> dict:
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{path}: cannot read expectations: {e}") from None
    for key in doc:
        if key not in ("description", "conditions", "expect"):
            raise ValueError(f"{path}: unknown table or key {key!r} (expected description, [conditions], [expect])")
    return doc


def fly(path: str | Path, speedup: str = "max", wind=None, seed: int | None = None, connect: str | None = None,
        max_sim_s: float = 1800.0, max_wall_s: float = 900.0, progress=None,
        signing_key: bytes | None = None) -> Report:
    plan = missionfile.load(path)  # refused before anything starts
    report = Report(mission=str(path))
    nav_seqs = [it.seq for it in plan.mission if it.command in NAV and it.seq > 0]
    report.waypoints_total = len(nav_seqs)
    lat, lon, alt = plan.home
    home = Home(lat, lon, alt)
    stack = None
    tmp = None
    if connect is None:
        gcs_port, hil_port = free_port(), free_port()
        sim_args = [f"--home={lat},{lon},{alt}"]  # '=': a negative latitude is not an option
        if wind is not None:
            sim_args += ["--wind=" + ",".join(f"{v:g}" for v in wind)]
        if seed is not None:
            sim_args += ["--seed", str(seed)]
        tmp = tempfile.TemporaryDirectory()
        stack = Stack(speedup, [f"udpin:127.0.0.1:{gcs_port}"], sim_args, tmp.name, hil_port=hil_port, quiet=True)
        connect = f"udpout:127.0.0.1:{gcs_port}"
        time.sleep(0.5)
    t_wall0 = time.monotonic()
    try:
        c = Client(connect, signing_key=signing_key)
        if c.wait("GLOBAL_POSITION_INT", 20.0) is None:  # the autopilot has a state estimate
            raise RuntimeError("no position from the vehicle within 20 s")
        for kind, items in ((mavlink.MAV_MISSION_TYPE_FENCE, plan.fence), (mavlink.MAV_MISSION_TYPE_RALLY, plan.rally),
                            (mavlink.MAV_MISSION_TYPE_MISSION, plan.mission)):
            if items or kind == mavlink.MAV_MISSION_TYPE_MISSION:
                result = c.upload(items, kind)
                if result != mavlink.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"upload refused: {mavlink.enums['MAV_MISSION_RESULT'][result].name}")
        for msg_id in (mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                       mavlink.MAVLINK_MSG_ID_VFR_HUD, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT):
            c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 100_000)  # 10 Hz of simulator time
        # Off on this connection, what the report does not read: at --speedup max the streams run
        # hundreds of times faster than at 1x, and these would be most of them.
        for name in UNREAD_STREAMS:
            c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(mavlink, f"MAVLINK_MSG_ID_{name}"), -1)
        if c.set_mode(M.AUTO) != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError("AUTO refused: " + "; ".join(c.statustexts[-3:]))
        if c.arm() != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError("arming refused: " + "; ".join(c.statustexts[-3:]))
        _follow(c, report, home, plan, max_sim_s, t_wall0 + max_wall_s, progress)
        c.close()
    finally:
        report.wall_time_s = time.monotonic() - t_wall0
        if stack is not None:
            stack.stop()
            tmp.cleanup()
    return report


UNREAD_STREAMS = ("ATTITUDE", "LOCAL_POSITION_NED", "GPS_RAW_INT", "SERVO_OUTPUT_RAW", "WIND",
                  "EXTENDED_SYS_STATE", "SYSTEM_TIME", "SYS_STATUS", "HOME_POSITION")


def _follow(c: Client, r: Report, home: Home, plan, max_sim_s: float, wall_deadline: float, progress) -> None:
    xt, ae, se = [], [], []
    # (the HEARTBEAT that showed the arming may have been read while waiting for the arm's ACK)
    armed_seen = bool(c.last_heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    current = 0
    item_cmd = {it.seq: it.command for it in plan.mission}
    last_pos = None
    t0_sim = None
    last_print = 0.0
    seen_text = 0
    lost = c.m.mav_loss
    while time.monotonic() < wall_deadline:
        msg = c.wait(["HEARTBEAT", "NAV_CONTROLLER_OUTPUT", "GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED",
                      "MISSION_CURRENT", "BATTERY_STATUS", "STATUSTEXT", "VFR_HUD"], 5.0)
        if c.m.mav_loss != lost:
            # Frames were lost (a sequence gap): a MISSION_CURRENT may have been among them, so
            # which leg the samples belong to is unknown until the next one.
            r.telemetry_lost_frames += c.m.mav_loss - lost
            lost = c.m.mav_loss
            current = None
        for text in c.statustexts[seen_text:]:
            r.statustext.append(text)
            if "crash" in text.lower():
                r.crashed = True
        seen_text = len(c.statustexts)
        if msg is None:
            r.end_reason = "telemetry stopped"
            return
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed:
                armed_seen = True
            elif armed_seen:
                r.landed = any(t.startswith("Landed") for t in r.statustext)
                r.end_reason = "disarmed"
                break
        elif kind == "MISSION_ITEM_REACHED":
            r.reached_sequence.append(msg.seq)
            current = None  # the next item is unknown until MISSION_CURRENT says: no samples meanwhile
        elif kind == "MISSION_CURRENT":
            current = msg.seq
        elif kind == "NAV_CONTROLLER_OUTPUT":
            if item_cmd.get(current) == mavlink.MAV_CMD_NAV_WAYPOINT and armed_seen:
                xt.append(abs(msg.xtrack_error))
                ae.append(msg.alt_error)
                se.append(msg.aspd_error)
        elif kind == "BATTERY_STATUS":
            r.battery_used_mAh = float(msg.current_consumed)
            r.battery_remaining_pct = float(msg.battery_remaining)
        elif kind == "GLOBAL_POSITION_INT":
            t = msg.time_boot_ms / 1000.0
            t0_sim = t if t0_sim is None else t0_sim
            r.sim_time_s = t - t0_sim
            n, e, _ = geodetic_to_ned(home, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0)
            last_pos = (n, e)
            r.track.append((t, n, e, msg.relative_alt / 1000.0))
            if progress is not None and time.monotonic() - last_print > 1.0:
                last_print = time.monotonic()
                progress(f"t={r.sim_time_s:6.0f} s  item {current:>2}  reached {len(set(r.reached_sequence))}/"
                         f"{r.waypoints_total}  alt {msg.relative_alt / 1000.0:5.1f} m  "
                         f"battery {r.battery_remaining_pct:.0f} %")
            if r.sim_time_s > max_sim_s:
                r.end_reason = f"simulated time limit {max_sim_s:.0f} s"
                break
        if any(t.startswith("Mission complete") for t in r.statustext):
            r.end_reason = "mission complete"
            break
        if r.crashed:
            r.end_reason = "crashed"
            break
    else:
        r.end_reason = r.end_reason or "wall-time limit"
    # what was already sent when the flight ended (MISSION_ITEM_REACHED follows its STATUSTEXT)
    drain_until = time.monotonic() + 1.0
    while time.monotonic() < drain_until:
        msg = c.wait(["MISSION_ITEM_REACHED", "BATTERY_STATUS"], 0.3)
        if msg is None:
            break
        if msg.get_type() == "MISSION_ITEM_REACHED":
            r.reached_sequence.append(msg.seq)
        else:
            r.battery_used_mAh = float(msg.current_consumed)
            r.battery_remaining_pct = float(msg.battery_remaining)
    reached = set(r.reached_sequence)
    r.waypoints_reached = len(reached & set(s for s, cmd in item_cmd.items() if cmd in NAV and s > 0))
    failsafe = any(t.startswith(FAILSAFE_TEXTS) for t in r.statustext)
    r.completed = (not r.crashed and not failsafe and r.waypoints_reached == r.waypoints_total
                   and r.end_reason in ("disarmed", "mission complete"))
    if xt:
        r.xtrack_rms_m = math.sqrt(sum(v * v for v in xt) / len(xt))
        r.xtrack_max_m = max(xt)
        r.alt_err_rms_m = math.sqrt(sum(v * v for v in ae) / len(ae))
        r.airspeed_err_rms_mps = math.sqrt(sum(v * v for v in se) / len(se))
    if r.landed and last_pos is not None:
        r.landed_distance_from_home_m = math.hypot(*last_pos)


def check(report: Report, expect_doc: dict) -> list[str]:
    """Failures of the report against the [expect] table (empty: it passed)."""
    exp = expect_doc.get("expect", {})
    fails = []
    d = report.as_dict()
    def need(cond: bool, text: str) -> None:
        if not cond:
            fails.append(text)
    for key in ("completed", "landed", "crashed"):
        if key in exp:
            need(d[key] == exp[key], f"{key}: expected {exp[key]}, got {d[key]}")
    if "crashed" not in exp:
        need(not report.crashed, "crashed")
    if exp.get("waypoints") == "all":
        need(report.waypoints_reached == report.waypoints_total,
             f"waypoints: reached {report.waypoints_reached} of {report.waypoints_total}")
    elif isinstance(exp.get("waypoints"), list):
        missing = set(exp["waypoints"]) - set(report.reached_sequence)
        need(not missing, f"waypoints not reached: {sorted(missing)}")
    if "reached_sequence" in exp:
        need(report.reached_sequence == exp["reached_sequence"],
             f"reached sequence {report.reached_sequence}, expected {exp['reached_sequence']}")
    for key, metric in (("xtrack_max_m", "xtrack_max_m"), ("xtrack_rms_m", "xtrack_rms_m"),
                        ("alt_err_rms_m", "alt_err_rms_m"),
                        ("sim_time_max_s", "sim_time_s"), ("battery_remaining_max_pct", "battery_remaining_pct"),
                        ("landed_within_m_of_home", "landed_distance_from_home_m")):
        if key in exp:
            v = d[metric]
            need(v is not None and v <= exp[key], f"{metric} = {v} exceeds {exp[key]}")
    if "battery_remaining_min_pct" in exp:
        v = d["battery_remaining_pct"]
        need(v is not None and v >= exp["battery_remaining_min_pct"],
             f"battery_remaining_pct = {v} below {exp['battery_remaining_min_pct']}")
    for text in exp.get("statustext", []):
        need(any(text in t for t in report.statustext), f"no STATUSTEXT containing {text!r}")
    return fails


def fly_with_expectations(mission: Path, expect: Path | None = None, speedup: str = "max", progress=None):
    doc = load_expectations(expect) if expect else {}
    cond = doc.get("conditions", {})
    report = fly(mission, speedup, wind=cond.get("wind"), seed=cond.get("seed"),
                 max_sim_s=cond.get("max_sim_s", 1800.0), progress=progress)
    return report, check(report, doc) if doc else []


def expectations_for(mission: Path) -> Path | None:
    p = mission.with_suffix(".expect.toml")
    return p if p.exists() else None


def plot_report(report: Report, out: str | Path) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plan = missionfile.load(report.mission)
    h = plan.home
    home = Home(*h)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5.5))
    a1.plot([p[2] for p in report.track], [p[1] for p in report.track], "-", lw=1.2, label="flown")
    wps = [geodetic_to_ned(home, it.lat_deg, it.lon_deg, home.alt_m) for it in plan.mission[1:]
           if it.command in NAV and not (it.lat_deg == 0 and it.lon_deg == 0)]
    a1.plot([w[1] for w in wps], [w[0] for w in wps], "o--", color="tab:red", ms=5, lw=0.8, label="mission")
    a1.plot([0], [0], "k^", label="home")
    a1.set_aspect("equal", adjustable="datalim")
    a1.set_xlabel("east (m)")
    a1.set_ylabel("north (m)")
    a1.legend()
    a1.grid(alpha=0.3)
    a1.set_title(Path(report.mission).name)
    a2.plot([p[0] - report.track[0][0] for p in report.track], [p[3] for p in report.track])
    a2.set_xlabel("simulated time (s)")
    a2.set_ylabel("altitude above home (m)")
    a2.grid(alpha=0.3)
    a2.set_title("completed" if report.completed else f"NOT completed: {report.end_reason}")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return str(out)
