"""Telemetry streams as ArduPlane groups them, and the per-message intervals that override them.

ArduPilot streams messages in groups (GCS_MAVLink_Parameters.cpp, `STREAM_*_msgs`); each group's
rate is an SRn_ parameter (ArduPlane's defaults: 1 Hz, parameters 10 Hz), REQUEST_DATA_STREAM sets
a group's rate (and Plane saves it: `persist_streamrates`), and MAV_CMD_SET_MESSAGE_INTERVAL sets
one message's interval. `STREAMS` lists the groups with the messages this vehicle can fill
honestly from what it has; `StreamSchedule` is one link's schedule, on simulator time (as in
ArduPilot SITL, a flight at 10x speed streams ten times the messages per wall second).

Each ground-station link has its set of stream parameters, as each ArduPilot MAVLink channel has:
the n-th `--gcs` link's are SRn_ (`uav-gcs up`: TCP 5760 is link 0, SR0_, as SERIAL0 in ArduPilot
SITL; UDP 14550 link 1). A session takes its rates from its SRn_ when it starts (ArduPilot reads
them at boot: "reboot required"), and keeps its own from then on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

def sr_prefix(link: int) -> str:
    """The stream parameters' prefix of ground-station link `link` (0 .. params.GCS_LINKS - 1)."""
    return f"SR{link}_"


MAX_RATE_HZ = 50
# GCS_MAVLINK::cap_message_interval: no interval shorter than 1/(0.8 x the main loop rate);
# ArduPlane's loop (SCHED_LOOP_RATE) and this autopilot's control step both run at 50 Hz.
MIN_INTERVAL_MS = 25
MAX_INTERVAL_MS = 60_000


@dataclass(frozen=True)
class Stream:
    name: str           # the SRn_ parameter's suffix
    data_stream: int    # its REQUEST_DATA_STREAM id
    messages: tuple[str, ...]
    default_hz: int     # ArduPlane's default (AP_MAV_DEFAULT_STREAM_RATE_*)
    has_parameter: bool = True


# ArduPlane's groups, in ArduPilot's order, with the messages of each that this vehicle has.
# Left out, as this vehicle has nothing honest to put in them: SCALED_IMU2/3 and SCALED_PRESSURE2/3
# (one IMU, one barometer), MEMINFO (no heap to report), FENCE_STATUS and
# POSITION_TARGET_GLOBAL_INT (the breach count and the target location are not kept), RPM,
# AOA_SSA, PID_TUNING, DISTANCE_SENSOR, and the RAW_CTRL and ADSB groups (empty here, so they have
# no parameter). TERRAIN_REPORT (MSG_TERRAIN) goes out while TERRAIN_ENABLE is 1, saying
# spacing 0 while there is no data, with a TERRAIN_REQUEST when grids are to be asked for.
# GIMBAL_DEVICE_ATTITUDE_STATUS goes out only with a gimbal (MNT1_TYPE 1), as AP_Mount's.
STREAMS: tuple[Stream, ...] = (
    # The readings reach the services only when the driver hands them over (VehicleHub.take_hil);
    # until autopilot/process.py does, the group sends nothing there, so it has no SR0_ parameter
    # (one that did nothing): REQUEST_DATA_STREAM sets it for the link, unsaved.
    Stream("RAW_SENS", mavlink.MAV_DATA_STREAM_RAW_SENSORS, ("RAW_IMU", "SCALED_PRESSURE"), 1, has_parameter=False),
    Stream("EXT_STAT", mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
           ("SYS_STATUS", "POWER_STATUS", "MISSION_CURRENT", "GPS_RAW_INT", "NAV_CONTROLLER_OUTPUT"), 1),
    Stream("RC_CHAN", mavlink.MAV_DATA_STREAM_RC_CHANNELS, ("SERVO_OUTPUT_RAW", "RC_CHANNELS"), 1),
    Stream("POSITION", mavlink.MAV_DATA_STREAM_POSITION, ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"), 1),
    Stream("EXTRA1", mavlink.MAV_DATA_STREAM_EXTRA1, ("ATTITUDE", "SIMSTATE", "AHRS2"), 1),
    Stream("EXTRA2", mavlink.MAV_DATA_STREAM_EXTRA2, ("VFR_HUD",), 1),
    Stream("EXTRA3", mavlink.MAV_DATA_STREAM_EXTRA3,
           ("AHRS", "WIND", "SYSTEM_TIME", "TERRAIN_REPORT", "BATTERY_STATUS", "GIMBAL_DEVICE_ATTITUDE_STATUS",
            "EKF_STATUS_REPORT", "VIBRATION"), 1),
)
BY_DATA_STREAM = {s.data_stream: s for s in STREAMS}
# The parameter-list stream: how often a batch of PARAM_VALUEs goes out during a download.
PARAMS_STREAM = "PARAMS"
PARAMS_DEFAULT_HZ = 10


def interval_ms_for_rate(hz: float) -> int:
    """GCS_MAVLINK::get_interval_for_stream: 1000/rate ms, 0 for off, at most 60 s."""
    if hz <= 0:
        return 0
    return cap_interval_ms(min(MAX_INTERVAL_MS, int(1000 // hz)))


def cap_interval_ms(interval_ms: int) -> int:
    return 0 if interval_ms == 0 else max(interval_ms, MIN_INTERVAL_MS)


def params_batch_interval_s(hz: float) -> float:
    """ArduPilot forces parameters always to stream (set_ap_message_interval of MSG_NEXT_PARAM):
    an interval of 0 becomes 100 ms, one over 1 s becomes 1 s."""
    ms = int(1000 // hz) if hz > 0 else 0
    ms = 100 if ms == 0 else min(ms, 1000)
    return cap_interval_ms(ms) / 1000.0


def group_of(message: str) -> Stream | None:
    for s in STREAMS:
        if message in s.messages:
            return s
    return None


class StreamSchedule:
    """One link's message intervals (ms, 0 = not sent) and when each is next due (simulator s)."""

    def __init__(self, group_rates_hz: dict[str, float]) -> None:
        self.group_hz = {s.name: float(group_rates_hz.get(s.name, s.default_hz)) for s in STREAMS}
        self.interval_ms: dict[str, int] = {}
        self.next_due: dict[str, float] = {}
        self._earliest = 0.0  # no message is due before this (simulator s)
        for s in STREAMS:
            self.set_group_rate(s, self.group_hz[s.name])

    def set_group_rate(self, stream: Stream, hz: float) -> None:
        """REQUEST_DATA_STREAM's effect (initialise_message_intervals_for_stream): every message
        of the group at the group's rate, whatever SET_MESSAGE_INTERVAL said before."""
        self.group_hz[stream.name] = float(hz)
        for name in stream.messages:
            self.set_interval_ms(name, interval_ms_for_rate(hz))

    def default_interval_ms(self, message: str) -> int:
        """The interval SET_MESSAGE_INTERVAL 0 resets to: the group's, or not sent if in none."""
        group = group_of(message)
        return interval_ms_for_rate(self.group_hz[group.name]) if group else 0

    def set_interval_ms(self, message: str, interval_ms: int) -> None:
        if interval_ms <= 0:
            self.interval_ms.pop(message, None)
            self.next_due.pop(message, None)
            return
        self.interval_ms[message] = interval_ms
        self.next_due[message] = 0.0  # the first one at once, then at the new interval
        self._earliest = 0.0

    def due(self, sim_t: float) -> list[str]:
        """The messages due at simulator time sim_t, each rescheduled to the next multiple of its
        interval: messages of one interval go out together (as ArduPilot's deferred-message
        buckets send them), and one that fell behind does not catch up in a burst."""
        if sim_t < self._earliest:  # most steps: nothing is due (called after every step)
            return []
        out = []
        for name, ms in self.interval_ms.items():
            due = self.next_due[name]
            if sim_t >= due:
                period = ms / 1000.0
                out.append(name)
                self.next_due[name] = (math.floor(sim_t / period + 1e-6) + 1) * period - 1e-6
        self._earliest = min(self.next_due.values(), default=math.inf)
        return out

    def interval_us(self, message: str) -> int:
        """For MESSAGE_INTERVAL: the interval in us, -1 when it is not sent."""
        ms = self.interval_ms.get(message, 0)
        return ms * 1000 if ms else -1
