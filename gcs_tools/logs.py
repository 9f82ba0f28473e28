"""`uav-gcs record`, `plot` and `watch`: telemetry to a .tlog, a .tlog or .BIN to a figure, a live view;
`uav-gcs logs list|download`: the vehicle's onboard DataFlash logs (.BIN) over LOG_* messages.

Logs are .tlog as MAVProxy and QGroundControl write them (8-byte big-endian microsecond timestamp
before each raw frame), written and read by pymavlink's mavutil, so mavlogdump.py reads them too.
Plotting reads logs, one series reader per format (`read_tlog`, `read_bin`: the onboard DataFlash
log, with pymavlink's DFReader) filling the same series for one plot; it never sits inside a
flight loop.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot import modes as M

from .client import Client


def record(connect: str, path: str, duration: float | None = None, signing_key: bytes | None = None) -> int:
    c = Client(connect, signing_key=signing_key)
    c.m.setup_logfile(path)
    c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    t0 = time.monotonic()
    n = 0
    print(f"recording {connect} to {path}; Ctrl-C stops", flush=True)
    try:
        while duration is None or time.monotonic() - t0 < duration:
            if c.wait(["HEARTBEAT", "GLOBAL_POSITION_INT"], 1.0) is not None:
                n += 1
    except KeyboardInterrupt:
        pass
    c.m.logfile.close()
    print(f"{path}: {time.monotonic() - t0:.0f} s recorded")
    return 0


DATAFLASH_HEAD = b"\xa3\x95"       # every DataFlash message starts so, the first FMT too
MAVLINK_STX = (0xFE, 0xFD)         # MAVLink 1 and 2: a .tlog's 9th byte, after the timestamp


def log_kind(path: str) -> str:
    """"bin" or "tlog", from the file's first bytes (not its name)."""
    with open(path, "rb") as f:
        head = f.read(9)
    if head[:2] == DATAFLASH_HEAD:
        return "bin"
    if len(head) == 9 and head[8] in MAVLINK_STX:
        return "tlog"
    raise ValueError(f"{path}: neither a DataFlash log (.BIN: starts with 0xA3 0x95) nor a telemetry log "
                     f"(.tlog: an 8-byte timestamp, then a MAVLink frame starting 0xFE or 0xFD)")


def _series() -> dict:
    """What the plot draws, whichever log it came from: times in seconds since boot, altitude above
    home, waypoints by mission sequence number, mode changes as (time, name)."""
    return {"t": [], "lat": [], "lon": [], "alt": [], "as_t": [], "airspeed": [], "batt_t": [], "batt": [],
            "volt": [], "home": None, "wps": {}, "modes": []}


def _mode_change(out: dict, t: float, mode: int) -> None:
    name = M.mode_name(mode)
    if not out["modes"] or out["modes"][-1][1] != name:
        out["modes"].append((t, name))


def read_tlog(path: str) -> dict:
    """Series from a .tlog: track, altitude, airspeed, battery, waypoints seen in mission uploads,
    the vehicle's mode from its HEARTBEAT."""
    m = mavutil.mavlink_connection(path)
    out = _series()
    mode = None  # the vehicle's mode from its last HEARTBEAT, placed at the next position's time
    while True:
        msg = m.recv_match(blocking=False)
        if msg is None:
            break
        kind = msg.get_type()
        if kind == "GLOBAL_POSITION_INT":
            if mode is not None:
                _mode_change(out, msg.time_boot_ms / 1000.0, mode)
                mode = None
            out["t"].append(msg.time_boot_ms / 1000.0)
            out["lat"].append(msg.lat / 1e7)
            out["lon"].append(msg.lon / 1e7)
            out["alt"].append(msg.relative_alt / 1000.0)
        elif kind == "VFR_HUD" and out["t"]:
            out["as_t"].append(out["t"][-1])
            out["airspeed"].append(msg.airspeed)
        elif kind == "BATTERY_STATUS" and out["t"]:
            out["batt_t"].append(out["t"][-1])
            out["batt"].append(msg.battery_remaining)
            out["volt"].append(msg.voltages[0] / 1000.0 if msg.voltages[0] != 0xFFFF else math.nan)
        elif kind == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS \
                and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
            mode = msg.custom_mode
        elif kind == "HOME_POSITION":
            out["home"] = (msg.latitude / 1e7, msg.longitude / 1e7)
        elif kind == "MISSION_ITEM_INT" and msg.mission_type == mavlink.MAV_MISSION_TYPE_MISSION and msg.seq > 0:
            if msg.x or msg.y:
                out["wps"][msg.seq] = (msg.x / 1e7, msg.y / 1e7)
    if not out["t"]:
        raise ValueError(f"{path}: no GLOBAL_POSITION_INT in the log: nothing to plot")
    return out


# ArduPlane logs its airspeed estimate as CTUN.As (the airspeed sensor's own reading as ARSP.Airspeed,
# which a log from a vehicle without CTUN.As may still have); this autopilot wrote CTUN.Aspd before
# it used ArduPlane's column names
_AIRSPEED = (("CTUN", "As"), ("CTUN", "Aspd"), ("ARSP", "Airspeed"))


def read_bin(path: str) -> dict:
    """Series from a DataFlash log (.BIN) as ArduPlane and this autopilot write them: GPS (track,
    altitude above home), CTUN.As (airspeed), BAT (remaining, voltage), CMD (the mission: item 0
    is home; "New mission" starts a new one) and MODE."""
    from pymavlink.DFReader import DFReader_binary
    r = DFReader_binary(path)
    out = _series()
    home_alt = None
    gps_alt: list[float] = []
    airspeed_source = None  # the first of _AIRSPEED the log has, so two sources never interleave
    while True:
        msg = r.recv_match(type=["GPS", "CTUN", "ARSP", "BAT", "CMD", "MODE", "MSG"])
        if msg is None:
            break
        kind, t = msg.get_type(), msg.TimeUS / 1e6
        if kind == "GPS":
            if msg.Status >= 3 and (msg.Lat or msg.Lng):  # a 3D fix; ArduPilot logs the fixless too
                out["t"].append(t)
                out["lat"].append(msg.Lat)
                out["lon"].append(msg.Lng)
                gps_alt.append(msg.Alt)
        elif kind in ("CTUN", "ARSP"):
            if airspeed_source is None:
                airspeed_source = next(((k, col) for k, col in _AIRSPEED
                                        if k == kind and col in msg.get_fieldnames()), None)
            if airspeed_source is not None and airspeed_source[0] == kind:
                out["as_t"].append(t)
                out["airspeed"].append(getattr(msg, airspeed_source[1]))
        elif kind == "BAT":
            if getattr(msg, "Inst", getattr(msg, "Instance", 0)) == 0:
                out["batt_t"].append(t)
                out["batt"].append(msg.RemPct)
                out["volt"].append(msg.Volt)
        elif kind == "MODE":
            _mode_change(out, t, msg.ModeNum if "ModeNum" in msg.get_fieldnames() else msg.Mode)
        elif kind == "MSG" and msg.Message == "New mission":
            out["wps"] = {}
        elif kind == "CMD":
            if msg.CNum == 0:
                out["home"] = (msg.Lat, msg.Lng)
                home_alt = msg.Alt
            elif msg.Lat or msg.Lng:
                out["wps"][msg.CNum] = (msg.Lat, msg.Lng)
    if not out["t"]:
        raise ValueError(f"{path}: no GPS fix in the log: nothing to plot")
    base = home_alt if home_alt is not None else gps_alt[0]
    out["alt"] = [a - base for a in gps_alt]
    return out


def read_log(path: str) -> dict:
    """The plot's series from a .tlog or a .BIN, told apart by their first bytes."""
    return read_bin(path) if log_kind(path) == "bin" else read_tlog(path)


def plot(path: str, out_png: str, mission: str | None = None) -> int:
    from analysis.plotting import pyplot
    plt = pyplot()
    d = read_log(path)
    if mission:  # the mission's waypoints, when the upload is not in the log
        from .missionfile import load
        d["wps"] = {it.seq: (it.lat_deg, it.lon_deg) for it in load(mission).mission[1:]
                    if it.placed}
    lat0, lon0 = d["home"] or (d["lat"][0], d["lon"][0])
    k_n = 111_320.0
    k_e = 111_320.0 * math.cos(math.radians(lat0))
    north = [(la - lat0) * k_n for la in d["lat"]]
    east = [(lo - lon0) * k_e for lo in d["lon"]]
    t0 = d["t"][0]
    fig, ax = plt.subplots(2, 2, figsize=(12, 9))
    ax[0][0].plot(east, north, lw=1.2, label="flown")
    if d["wps"]:
        wps = [d["wps"][k] for k in sorted(d["wps"])]
        ax[0][0].plot([(w[1] - lon0) * k_e for w in wps], [(w[0] - lat0) * k_n for w in wps], "o--",
                      color="tab:red", lw=0.8, ms=5, label="mission")
    ax[0][0].plot([0], [0], "k^", label="home")
    for t, name in d["modes"]:  # where each mode began, on the track
        k = min(range(len(d["t"])), key=lambda i: abs(d["t"][i] - t))
        ax[0][0].annotate(name, (east[k], north[k]), fontsize=8, color="tab:purple",
                          xytext=(4, 4), textcoords="offset points")
        ax[0][0].plot([east[k]], [north[k]], "d", color="tab:purple", ms=4)
    ax[0][0].set_aspect("equal", adjustable="datalim")
    ax[0][0].set(xlabel="east (m)", ylabel="north (m)", title="ground track")
    ax[0][0].legend()
    ax[0][1].plot([t - t0 for t in d["t"]], d["alt"])
    ax[0][1].set(xlabel="time (s)", ylabel="altitude above home (m)", title="altitude")
    ax[1][0].plot([t - t0 for t in d["as_t"]], d["airspeed"])
    ax[1][0].set(xlabel="time (s)", ylabel="airspeed (m/s)", title="airspeed")
    ax[1][1].plot([t - t0 for t in d["batt_t"]], d["batt"])
    ax[1][1].set(xlabel="time (s)", ylabel="battery remaining (%)", title="battery")
    if any(math.isfinite(v) for v in d["volt"]):
        volts = ax[1][1].twinx()
        volts.plot([t - t0 for t in d["batt_t"]], d["volt"], color="tab:orange", lw=0.8)
        volts.set_ylabel("voltage (V)", color="tab:orange")
    for a in (ax[0][1], ax[1][0], ax[1][1]):  # mode changes on the time plots
        for t, name in d["modes"]:
            a.axvline(t - t0, color="tab:purple", lw=0.6, ls=":")
    for t, name in d["modes"]:
        ax[0][1].annotate(name, (t - t0, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -3),
                          textcoords="offset points", fontsize=8, color="tab:purple", rotation=90,
                          ha="left", va="top")
    for a in ax.flat:
        a.grid(alpha=0.3)
    fig.suptitle(Path(path).name)
    fig.tight_layout()
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
    print(f"wrote {out_png}")
    return 0


def watch(connect: str, once: bool = False, signing_key: bytes | None = None, sysid: int | None = None) -> int:
    c = Client(connect, signing_key=signing_key, sysid=sysid)
    state: dict = {}
    last = time.monotonic() + (2.0 if once else 0.0)  # --once: collect a moment of telemetry first
    try:
        while True:
            msg = c.wait(["HEARTBEAT", "GLOBAL_POSITION_INT", "VFR_HUD", "BATTERY_STATUS", "MISSION_CURRENT",
                          "NAV_CONTROLLER_OUTPUT"], 2.0)
            if msg is not None:
                state[msg.get_type()] = msg
            if time.monotonic() - last >= 0.5 and "GLOBAL_POSITION_INT" in state:
                last = time.monotonic()
                hb, p = c.last_heartbeat, state["GLOBAL_POSITION_INT"]
                hud, b = state.get("VFR_HUD"), state.get("BATTERY_STATUS")
                mc, nav = state.get("MISSION_CURRENT"), state.get("NAV_CONTROLLER_OUTPUT")
                armed = "ARMED" if hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED else "disarmed"
                lines = [
                    f"mode {M.mode_name(hb.custom_mode):<9} {armed}",
                    f"position {p.lat / 1e7:.6f} {p.lon / 1e7:.6f}   altitude {p.relative_alt / 1000:6.1f} m",
                    f"airspeed {hud.airspeed:5.1f} m/s  groundspeed {hud.groundspeed:5.1f} m/s  "
                    f"throttle {hud.throttle:3d} %" if hud else "airspeed -",
                    f"battery {b.voltages[0] / 1000:5.2f} V  {b.current_battery / 100:5.1f} A  "
                    f"{b.battery_remaining:3d} %" if b else "battery -",
                    f"waypoint {mc.seq if mc else '-'}  distance {nav.wp_dist if nav else '-'} m  "
                    f"cross-track {nav.xtrack_error if nav else 0:5.1f} m",
                    "last: " + (c.statustexts[-1] if c.statustexts else ""),
                ]
                if sys.stdout.isatty():
                    print("\x1b[H\x1b[2J", end="")
                print("\n".join(lines), flush=True)
                if once:
                    return 0
    except KeyboardInterrupt:
        return 0


FLEET_TYPES = ("HEARTBEAT", "GLOBAL_POSITION_INT", "VFR_HUD", "BATTERY_STATUS", "MISSION_CURRENT")


def fleet_line(sysid: int, state: dict) -> str:
    """One vehicle's line of `uav-gcs watch --all`, from its newest messages by type."""
    hb, p, hud = state.get("HEARTBEAT"), state.get("GLOBAL_POSITION_INT"), state.get("VFR_HUD")
    b, mc = state.get("BATTERY_STATUS"), state.get("MISSION_CURRENT")
    mode = M.mode_name(hb.custom_mode) if hb else "-"
    armed = "ARMED" if hb and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED else "disarmed"
    where = f"{p.lat / 1e7:.6f} {p.lon / 1e7:.6f} alt {p.relative_alt / 1000:6.1f} m" if p else "position -"
    return (f"sysid {sysid:<3} {mode:<9} {armed:<8} {where}  airspeed "
            + (f"{hud.airspeed:5.1f} m/s" if hud else "-")
            + (f"  battery {b.battery_remaining:3d} %" if b else "  battery -")
            + f"  waypoint {mc.seq if mc else '-'}")


def watch_fleet(connect: str, once: bool = False, signing_key: bytes | None = None) -> int:
    """`uav-gcs watch --all`: every autopilot heard on the link, a line each by system id (a fleet
    on one UDP port). Our heartbeat goes out once a second, as a ground station's."""
    m = mavutil.mavlink_connection(connect, source_system=255, source_component=mavlink.MAV_COMP_ID_MISSIONPLANNER)
    if signing_key is not None:
        m.setup_signing(signing_key, sign_outgoing=True)
    vehicles: dict[int, dict] = {}
    start = last = beat = time.monotonic()
    try:
        while True:
            now = time.monotonic()
            if now >= beat:
                m.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                beat = now + 1.0
            msg = m.recv_match(type=list(FLEET_TYPES), blocking=True, timeout=0.2)
            if msg is not None and msg.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1:
                vehicles.setdefault(msg.get_srcSystem(), {})[msg.get_type()] = msg
            if time.monotonic() - last < (3.0 if once else 0.5):  # --once: three heartbeats of each first
                continue
            last = time.monotonic()
            if sys.stdout.isatty():
                print("\x1b[H\x1b[2J", end="")
            lines = [fleet_line(k, vehicles[k]) for k in sorted(vehicles)]
            print("\n".join(lines) or f"no vehicle heard on {connect} for {last - start:.0f} s", flush=True)
            if once and vehicles:
                return 0
            if once and last - start > 10.0:
                return 1
    except KeyboardInterrupt:
        return 0
    finally:
        m.close()


# --- the vehicle's onboard logs -----------------------------------------------------------------

def onboard_list(c: Client, as_json: bool = False) -> int:
    """`uav-gcs logs list`: the vehicle's onboard logs, as MAVProxy's `log list` shows them."""
    entries = c.log_list()
    if as_json:
        import json
        print(json.dumps([{"id": e.id, "size": e.size, "time_utc": e.time_utc} for e in entries], indent=2))
        return 0
    if not entries:
        print("no onboard logs")
    for e in entries:
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(e.time_utc)) if e.time_utc else "-"
        print(f"log {e.id:<4} {e.size:>10} bytes  {when} UTC")
    return 0


def onboard_download(c: Client, log_id: int, path: str) -> int:
    """`uav-gcs logs download ID FILE`: one log (by its list id) to FILE (.BIN, for MAVExplorer
    or mavlogdump.py)."""
    entries = {e.id: e for e in c.log_list()}
    if log_id not in entries:
        raise ValueError(f"no log {log_id} on the vehicle (it has {sorted(entries) or 'none'})")
    size = entries[log_id].size
    t0 = time.monotonic()
    data = c.log_download(log_id, size)
    Path(path).write_bytes(data)
    dt = time.monotonic() - t0
    print(f"wrote {path}: log {log_id}, {len(data)} bytes in {dt:.1f} s ({len(data) / 1024 / max(dt, 1e-3):.0f} kB/s)")
    return 0
