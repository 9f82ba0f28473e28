"""A small ground-station client on pymavlink's mavutil: what the CLI commands and the end-to-end
tests use to talk to a running autopilot, the way a user's script would."""
from __future__ import annotations

import os
import socket
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import MissionItem

GCS_SYSID = 255
# A receive buffer for seconds of telemetry at --speedup max, not a fraction of one: a client
# descheduled on a loaded machine otherwise loses frames (the kernel caps it at net.core.rmem_max).
RECV_BUFFER_BYTES = 4 << 20


class ClientError(RuntimeError):
    pass


def load_key(path: str) -> bytes:
    """A signing key file as the autopilot reads it (32 raw bytes, 64 hex digits or a passphrase)."""
    from autopilot.persistence import StoreError, load_signing_key
    key = load_signing_key(path)
    if key is None:
        raise StoreError(f"{path}: no such signing key file")
    return key


class Client:
    def __init__(self, url: str, timeout: float = 10.0, signing_key: bytes | None = None,
                 connect_timeout: float | None = None, sysid: int | None = None) -> None:
        """`signing_key`: sign everything sent (MAVLink 2 signing, pymavlink's own), and accept
        only frames signed with the same key. `connect_timeout` (default `timeout`): how long to
        wait for the autopilot's first heartbeat (a stack just started on a loaded machine may
        take many seconds). `sysid`: the vehicle to talk to when several share the link (a fleet
        on UDP 14550); without it, the first autopilot heard. Either way, messages from other
        systems are then ignored: every wait, command and transfer is about this one vehicle."""
        if signing_key is not None and "MAVLINK20" not in os.environ:
            # mavutil starts in MAVLink 1 and, on the first MAVLink 2 frame, makes a new MAVLink
            # object without the signing set up: start in MAVLink 2 (signing needs it anyway)
            os.environ["MAVLINK20"] = "1"
            mavutil.set_dialect("ardupilotmega")
        self.m = mavutil.mavlink_connection(url, source_system=GCS_SYSID, source_component=mavlink.MAV_COMP_ID_MISSIONPLANNER)
        if signing_key is not None:
            self.m.setup_signing(signing_key, sign_outgoing=True)
        sock = getattr(self.m, "port", None)
        if isinstance(sock, socket.socket):
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECV_BUFFER_BYTES)
            except OSError:
                pass  # the default buffer, then
        self.timeout = timeout
        self.retry_s = 1.5  # how long a transfer waits for an answer before asking again
        self._hb_next = 0.0
        self.statustexts: list[str] = []
        self.camera_feedback: list = []  # every CAMERA_FEEDBACK received (a shot each)
        self.terrain = None  # a terrain model (uavmath.terrain) to answer TERRAIN_REQUEST from; None: not answered
        self.sysid = sysid  # None until the first autopilot's heartbeat names it
        self.heartbeat()
        connect_timeout = timeout if connect_timeout is None else connect_timeout
        hb = self.wait("HEARTBEAT", connect_timeout,
                       cond=lambda m: m.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1)
        if hb is None:
            hint = " (signed with another key?)" if signing_key is not None else ""
            which = "an autopilot" if sysid is None else f"system {sysid}'s autopilot"
            raise ClientError(f"no heartbeat from {which} on {url} within {connect_timeout:.0f} s{hint}")
        self.sysid = hb.get_srcSystem()
        self.target = (hb.get_srcSystem(), hb.get_srcComponent())
        self.last_heartbeat = hb

    def close(self) -> None:
        self.m.close()

    def wait_ready(self, timeout: float = 60.0):
        """Wait until the vehicle has a position (its first GLOBAL_POSITION_INT): from then on it
        has home and takes AUTO, GUIDED and a mission download holding home. Returns the message."""
        msg = self.wait("GLOBAL_POSITION_INT", timeout)
        if msg is None:
            raise ClientError(f"no position from the vehicle within {timeout:.0f} s (is the simulator running?)")
        return msg

    def wait_ready_to_arm(self, timeout: float = 120.0) -> bool:
        """Wait until SYS_STATUS says the prearm checks pass (what QGroundControl shows as "Ready
        To Fly", and ArduPilot's autotest waits for: wait_ready_to_arm), asking for it each second
        (a link may have turned its stream off). False if they never do within `timeout` s."""
        bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            asked = time.monotonic()
            self.m.mav.command_long_send(*self.target, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                         mavlink.MAVLINK_MSG_ID_SYS_STATUS, 0, 0, 0, 0, 0, 0)
            s = self.wait("SYS_STATUS", 1.0)
            if s is not None and (not s.onboard_control_sensors_enabled & bit
                                  or s.onboard_control_sensors_health & bit):
                return True
            self.wait("SYS_STATUS", max(0.0, asked + 1.0 - time.monotonic()),
                      cond=lambda m: False)   # the rest of the second, still answering what comes
        return False

    def heartbeat(self) -> None:
        self.m.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)
        self._hb_next = time.monotonic() + 1.0

    def wait(self, types, timeout: float | None = None, cond=None):
        """The next message of the given type(s) meeting cond, keeping our heartbeat going."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        types = [types] if isinstance(types, str) else list(types)
        while time.monotonic() < deadline:
            if time.monotonic() >= self._hb_next:
                self.heartbeat()
            msg = self.m.recv_match(blocking=True, timeout=0.1)
            if msg is None or not self._ours(msg):
                continue
            self._note(msg)
            if msg.get_type() in types and (cond is None or cond(msg)):
                return msg
        return None

    def _ours(self, msg) -> bool:
        """From our vehicle (any of its components), or any system while we have none yet."""
        return self.sysid is None or msg.get_srcSystem() == self.sysid

    def _note(self, msg) -> None:
        """Keep what every reader must see, whichever wait happened to read it."""
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            self.statustexts.append(msg.text)
        elif kind == "CAMERA_FEEDBACK":  # each shot once, whoever reads it (the geotags)
            self.camera_feedback.append(msg)
        elif kind == "HEARTBEAT" and msg.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1:
            self.last_heartbeat = msg
        elif kind == "TERRAIN_REQUEST" and self.terrain is not None:  # as MAVProxy's terrain module
            from .terrain_server import terrain_data
            for data in terrain_data(msg, self.terrain):
                self.m.mav.send(data)

    def latest(self, kind: str, timeout: float = 5.0):
        """The newest message of a type: drain what is queued, else wait for the next one."""
        newest = None
        while True:
            msg = self.m.recv_match(blocking=False)
            if msg is None:
                break
            if not self._ours(msg):
                continue
            self._note(msg)
            if msg.get_type() == kind:
                newest = msg
        return newest or self.wait(kind, timeout)

    # --- commands ---
    def command(self, cmd: int, *params: float, timeout: float = 5.0) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        for _ in range(3):
            self.m.mav.command_long_send(*self.target, cmd, 0, *p)
            ack = self.wait("COMMAND_ACK", timeout / 3, cond=lambda m: m.command == cmd)
            if ack is not None:
                return ack.result
        raise ClientError(f"no COMMAND_ACK for command {cmd}")

    def arm(self, force: bool = False) -> int:
        return self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196 if force else 0)

    def disarm(self, force: bool = False) -> int:
        return self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196 if force else 0)

    def set_mode(self, mode: int) -> int:
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

    # --- parameters ---
    def params(self, timeout: float = 30.0) -> dict[str, float]:
        self.m.mav.param_request_list_send(*self.target)
        got: dict[int, tuple[str, float]] = {}
        count = None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and (count is None or len(got) < count):
            msg = self.wait("PARAM_VALUE", self.retry_s * 4 / 3)
            if msg is None:  # the spec's way: ask for the missing ones by index
                if count is None:
                    self.m.mav.param_request_list_send(*self.target)
                for i in range(count or 0):
                    if i not in got:
                        self.m.mav.param_request_read_send(*self.target, b"", i)
                continue
            count = msg.param_count
            got[msg.param_index] = (msg.param_id, msg.param_value)
        if count is None or len(got) < count:
            raise ClientError(f"parameter download incomplete: {len(got)} of {count}")
        return {name: value for name, value in got.values()}

    def _param_answer(self, send, name: str, timeout: float) -> float | None:
        """`send()` up to three times until a PARAM_VALUE for `name` answers; its value, or None."""
        for _ in range(3):
            send()
            msg = self.wait("PARAM_VALUE", timeout / 3, cond=lambda m: m.param_id == name)
            if msg is not None:
                return msg.param_value
        return None

    def get_param(self, name: str, timeout: float = 5.0) -> float | None:
        """One parameter's value (PARAM_REQUEST_READ by name); None when the vehicle does not answer."""
        return self._param_answer(lambda: self.m.mav.param_request_read_send(*self.target, name.encode(), -1),
                                  name, timeout)

    def set_param(self, name: str, value: float, timeout: float = 5.0) -> float:
        got = self._param_answer(lambda: self.m.mav.param_set_send(
            *self.target, name.encode(), float(value), mavlink.MAV_PARAM_TYPE_REAL32), name, timeout)
        if got is None:
            raise ClientError(f"no PARAM_VALUE answering the set of {name}")
        return got

    # --- missions ---
    def upload(self, items: list[MissionItem], kind: int = mavlink.MAV_MISSION_TYPE_MISSION, timeout: float = 30.0) -> int:
        """Upload; returns the MAV_MISSION_RESULT of the vehicle's final MISSION_ACK. When the link
        goes quiet the last message is sent again (the spec's sender retry)."""
        count = mavlink.MAVLink_mission_count_message(*self.target, len(items), kind)
        last = count
        self.m.mav.send(count)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.wait(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], self.retry_s * 4 / 3,
                            cond=lambda m: m.mission_type == kind)
            if msg is None:
                self.m.mav.send(last)
                continue
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            if not 0 <= msg.seq < len(items):
                continue
            last = items[msg.seq].to_mission_item_int(*self.target, self.m.mav)
            self.m.mav.send(last)
        raise ClientError("mission upload timed out")

    def download(self, kind: int = mavlink.MAV_MISSION_TYPE_MISSION, timeout: float = 30.0) -> list[MissionItem]:
        """Download a plan, asking again whenever the link goes quiet, until `timeout`. The vehicle
        refuses downloads of a type while an upload of it is in progress: if that upload is our
        own stale one (a delayed duplicate of our MISSION_COUNT restarted it after it finished),
        we cancel it and ask again."""
        deadline = time.monotonic() + timeout
        count = None
        while count is None and time.monotonic() < deadline:
            self.m.mav.mission_request_list_send(*self.target, kind)
            msg = self._download_answer("MISSION_COUNT", kind, lambda m: True)
            if msg is not None:
                count = msg.count
        if count is None:
            raise ClientError("mission download: no MISSION_COUNT")
        items: list[MissionItem] = []
        while len(items) < count and time.monotonic() < deadline:
            self.m.mav.mission_request_int_send(*self.target, len(items), kind)
            it = self._download_answer("MISSION_ITEM_INT", kind, lambda m, k=len(items): m.seq == k)
            if it is not None:
                items.append(MissionItem.from_mavlink(it))
        if len(items) < count:
            raise ClientError(f"mission download incomplete: {len(items)} of {count}")
        self.m.mav.mission_ack_send(*self.target, mavlink.MAV_MISSION_ACCEPTED, kind)
        return items

    def _download_answer(self, wanted: str, kind: int, cond):
        """The answer to one download request, or None after `retry_s`. A DENIED ack or a request
        for an item (the vehicle thinks we are uploading) is answered with the spec's cancel."""
        msg = self.wait([wanted, "MISSION_ACK", "MISSION_REQUEST_INT", "MISSION_REQUEST"], self.retry_s,
                        cond=lambda m: m.mission_type == kind and (m.get_type() != wanted or cond(m)))
        if msg is None or msg.get_type() == wanted:
            return msg
        if msg.get_type() != "MISSION_ACK" or msg.type == mavlink.MAV_MISSION_DENIED:
            self.m.mav.mission_ack_send(*self.target, mavlink.MAV_MISSION_OPERATION_CANCELLED, kind)
            time.sleep(0.1)  # another GCS's upload is not ours to cancel: do not spin on its refusals
        return None

    def clear(self, kind: int = mavlink.MAV_MISSION_TYPE_MISSION) -> int:
        self.m.mav.mission_clear_all_send(*self.target, kind)
        ack = self.wait("MISSION_ACK", 5.0)
        if ack is None:
            raise ClientError("no MISSION_ACK for the clear")
        return ack.type

    # --- onboard logs (LOG_REQUEST_LIST / LOG_REQUEST_DATA, as MAVProxy's `log list`, `log download`) ---
    def log_list(self, timeout: float = 10.0) -> list:
        """The vehicle's LOG_ENTRY messages (id, num_logs, last_log_num, time_utc, size), by id;
        empty when it has no logs (its one entry then has id 0)."""
        entries: dict[int, object] = {}
        deadline = time.monotonic() + timeout
        total = None
        while time.monotonic() < deadline and (total is None or len(entries) < total):
            self.m.mav.log_request_list_send(*self.target, 0, 0xFFFF)
            while True:
                msg = self.wait("LOG_ENTRY", self.retry_s)
                if msg is None:
                    break
                total = msg.num_logs
                if msg.id == 0 and msg.num_logs == 0:
                    return []
                entries[msg.id] = msg
                if len(entries) >= total:
                    break
        if total is None or len(entries) < total:
            raise ClientError(f"log list incomplete: {len(entries)} of {total}")
        return [entries[k] for k in sorted(entries)]

    def log_download(self, log_id: int, size: int, timeout: float = 120.0, progress=None) -> bytes:
        """Log `log_id`'s `size` bytes, asking again for what did not arrive (as MAVProxy fills gaps),
        then LOG_REQUEST_END."""
        chunks: dict[int, bytes] = {}
        have = 0
        deadline = time.monotonic() + timeout
        missing = [(0, size)] if size else []
        while missing and time.monotonic() < deadline:
            ofs, count = missing[0]
            self.m.mav.log_request_data_send(*self.target, log_id, ofs, count)
            while True:
                msg = self.wait("LOG_DATA", self.retry_s, cond=lambda m: m.id == log_id)
                if msg is None:
                    break
                if msg.ofs not in chunks and msg.count:
                    chunks[msg.ofs] = bytes(msg.data[:msg.count])
                    have += msg.count
                    if progress is not None:
                        progress(have, size)
                if msg.count < 90 or msg.ofs + msg.count >= ofs + count:
                    break
            missing = self._log_gaps(chunks, size)
        self.m.mav.log_request_end_send(*self.target)
        if missing:
            raise ClientError(f"log {log_id} download incomplete: {have} of {size} bytes")
        return b"".join(chunks[k] for k in sorted(chunks))

    @staticmethod
    def _log_gaps(chunks: dict[int, bytes], size: int) -> list[tuple[int, int]]:
        gaps, at = [], 0
        for ofs in sorted(chunks):
            if ofs > at:
                gaps.append((at, ofs - at))
            at = max(at, ofs + len(chunks[ofs]))
        if at < size:
            gaps.append((at, size - at))
        return gaps

    def log_erase(self) -> None:
        self.m.mav.log_erase_send(*self.target)
