"""Ground-station side of the autopilot, sans I/O: one `GcsSession` per connected client.

A session owns its MAVLink object (sequence numbers, parser state), its mission, parameter and
FTP transfers and its stream schedule (ArduPlane's groups and per-message intervals: `streams`).
`receive(bytes, now)` returns the replies; `tick(now)` returns what is due by wall time
(heartbeat, transfer retries, the services' STATUSTEXTs); `stream(sim_t)` what is due by
simulator time (telemetry streams, STATUSTEXT, MISSION_ITEM_REACHED), so that, as in ArduPilot
SITL, a flight at 10x speed streams ten times the messages per wall second and a log has the same
detail. All the unit conversion between the autopilot's SI state and MAVLink's integers for
telemetry lives in `telemetry`; who the vehicle says it is, in `firmware`.
"""
from __future__ import annotations

import math
from collections import Counter, deque

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink.datagrams import pack_frame, parse_datagram
from uavlink.hil_types import HilState, SensorReadings
from uavmath.geodesy import ned_to_geodetic

from .. import modes as M
from ..mission import MISSION, MissionItem
from ..params import Params
from ..mount import LOCATION_COMMANDS
from ..payload import PAYLOAD_COMMANDS
from ..vehicle import Autopilot
from . import firmware, ftp, log_service
from .mission_service import MissionService, is_guided_request
from .param_service import ParamService
from .signing import Signing
from .streams import (BY_DATA_STREAM, MAX_RATE_HZ, MAX_INTERVAL_MS, MIN_INTERVAL_MS, PARAMS_STREAM, sr_prefix,
                      STREAMS, StreamSchedule, params_batch_interval_s)
from .telemetry import SENDERS, camera_feedback, terrain_report
from .vibration import VibrationMonitor

# MAV_CMD_COMPONENT_ARM_DISARM param2 that skips the checks (GCS.h): 2989 forces arming, 21196
# arming or disarming.
FORCE_ARM, FORCE_ARM_DISARM = 2989.0, 21196.0
INPUT_WARNING_S = 10.0  # at most one STATUSTEXT per session this often about refused or broken input

# What MAV_CMD_REQUEST_MESSAGE and SET_MESSAGE_INTERVAL can name: every message with a sender.
MSG_NAMES = {getattr(mavlink, f"MAVLINK_MSG_ID_{name}"): name for name in SENDERS}
HEARTBEAT_S = 1.0  # wall time: a ground station's link timeout is wall time


def _statustext(severity: int, text: str):
    return mavlink.MAVLink_statustext_message(severity, text.encode()[:50])


def _command_int_xyz(msg, kind: str) -> tuple[int, int, float]:
    """A command's x, y, z as COMMAND_INT carries them. A COMMAND_LONG's param5 and param6 become
    1e7 degrees for a command that stores a location, else their integer part (NaN: 0)."""
    if kind == "COMMAND_INT":
        return msg.x, msg.y, msg.z
    scale = 1e7 if msg.command in LOCATION_COMMANDS else 1.0
    return (*(int(v * scale) if math.isfinite(v) else 0 for v in (msg.param5, msg.param6)), msg.param7)


def _message_id(param: float) -> int:
    """A message id from a command's float parameter (a NaN or infinity is no id)."""
    return int(param) if math.isfinite(param) and 0 <= param < 1 << 24 else -1


class VehicleHub:
    """What every session shares: the autopilot, its parameters and plans, the event log."""

    def __init__(self, autopilot: Autopilot, boot_wall: float, on_param_set=None, on_plans_changed=None,
                 signing: Signing | None = None, on_signing_key=None, on_input_dropped=None,
                 logs=None) -> None:
        """`logs`: the onboard logs' LogStore (autopilot.log_store), served by LOG_* and MAVFTP
        (None: no onboard logs; LOG_* requests are not answered). `on_signing_key(key or None)`:
        persist a key set by SETUP_SIGNING (raise OSError to refuse it). `on_input_dropped(kind,
        error)`: a session dropped a message of type `kind` because handling it raised `error`."""
        self.ap = autopilot
        self.boot_wall = boot_wall
        self.statustexts: deque[tuple[int, int, str]] = deque(maxlen=200)  # (serial, severity, text)
        self.reached: deque[tuple[int, int]] = deque(maxlen=200)            # (serial, seq)
        self.shots: deque[tuple[int, object]] = deque(maxlen=200)           # (serial, camera.Shot)
        self._shot_idx = autopilot.payload.camera.image_index               # the last shot collected
        self._serial = 0
        self.on_param_set = on_param_set or (lambda name, value: None)
        self.on_plans_changed = on_plans_changed or (lambda kind: None)
        self.last_gcs_heartbeat: float | None = None
        self.sim_link_ok = False
        self.actuators = None  # last Actuators sent to the simulator, for SERVO_OUTPUT_RAW
        # What the HIL link decoded last, for the messages that report it (take_hil)
        self.truth: HilState | None = None           # SIMSTATE
        self.sensors: SensorReadings | None = None   # RAW_IMU, SCALED_PRESSURE
        self.vibration = VibrationMonitor()          # VIBRATION
        self.signing = signing or Signing(None, 0.0, boot_wall)
        self.on_signing_key = on_signing_key or (lambda key: None)
        self.on_input_dropped = on_input_dropped or (lambda kind, error: None)
        self.boot_problems: list[tuple[int, str]] = []  # told to every session when it starts
        self.logs = logs
        self.log_transfer = log_service.LogTransfer(logs) if logs is not None else None

    def take_hil(self, truth: HilState | None, sensors: SensorReadings | None) -> None:
        """The driver hands over each exchange's ground truth and the latest sensor readings (as
        it hands over the actuators): SIMSTATE reports the truth, RAW_IMU and SCALED_PRESSURE the
        readings, VIBRATION what the accelerometer's readings show."""
        if truth is not None:
            self.truth = truth
        if sensors is not None:
            self.sensors = sensors
            self.vibration.add(sensors.time_s, sensors.accel)

    def problem_at_boot(self, severity: int, text: str) -> None:
        """A problem found at start-up (a refused file): every ground station that connects hears it."""
        self.boot_problems.append((severity, text))
        self.say(severity, text)

    @property
    def params(self) -> Params:
        return self.ap.params

    def collect(self) -> None:
        """Move the autopilot's new events into the shared logs the sessions send from."""
        for sev, text in self.ap.events:
            self._serial += 1
            self.statustexts.append((self._serial, sev, text))
        self.ap.events.clear()
        for seq in self.ap.reached:
            self._serial += 1
            self.reached.append((self._serial, seq))
        self.ap.reached.clear()
        camera = self.ap.payload.camera
        if camera.image_index != self._shot_idx:  # each shot's CAMERA_FEEDBACK, to every link
            for shot in camera.since(self._shot_idx):
                self._serial += 1
                self.shots.append((self._serial, shot))
            self._shot_idx = camera.image_index

    def say(self, severity: int, text: str) -> None:
        self.ap.say(severity, text)
        self.collect()

    def check_gcs_failsafe(self, now: float) -> None:
        p = self.params
        if not p["FS_GCS_ENABL"] or self.last_gcs_heartbeat is None:
            return
        if now - self.last_gcs_heartbeat > p["FS_LONG_TIMEOUT"]:
            self.ap.gcs_lost()
        else:
            self.ap.gcs_regained()
        self.collect()

    def home_item(self) -> MissionItem | None:
        h = self.ap.home
        if h is None:
            return None
        return MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL, lat_deg=h.lat_deg,
                           lon_deg=h.lon_deg, alt_m=h.alt_m)

    def plans_changed(self, kind: int) -> None:
        """A mission changed in flight in AUTO goes on at the same seq; one changed on the ground
        starts from the beginning (after a landing the old runner's seq is the landing's)."""
        ap = self.ap
        if kind == MISSION and not ap.armed:
            ap.runner = None
        elif kind == MISSION and ap.mode == M.AUTO and ap.runner is not None and ap.plans.get(MISSION):
            seq = min(ap.runner.current, len(ap.plans.get(MISSION)) - 1)
            ap.runner = None
            ap.set_current(max(1, seq))
        self.on_plans_changed(kind)


class GcsSession:
    def __init__(self, hub: VehicleHub, now: float, name: str = "gcs", datagram: bool = True, link: int = 0) -> None:
        """`datagram`: each receive() is one UDP datagram, parsed on its own (TCP: a byte stream).
        `link`: which ground-station link it came in on, whose SRn_ stream rates it takes."""
        self.hub = hub
        self.sr = sr_prefix(link)
        self.name = name
        self.datagram = datagram
        p = hub.params
        self.sysid = int(p["SYSID_THISMAV"])
        self.compid = mavlink.MAV_COMP_ID_AUTOPILOT1
        self.mav = mavlink.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
        self.mav.robust_parsing = True
        hub.signing.attach(self.mav)
        self.params_svc = ParamService(p, self.sysid, self.compid, on_set=hub.on_param_set,
                                       batch_interval_s=params_batch_interval_s(p[self.sr + PARAMS_STREAM]))
        self.ftp = ftp.FtpServer(p, logs=hub.logs)
        self.mission_svc = MissionService(hub.ap.plans, self.sysid, self.compid, hub.home_item,
                                          on_changed=hub.plans_changed, set_current=hub.ap.set_current,
                                          mission_state=self._mission_state, max_retries=10)
        self.streams = StreamSchedule({st.name: p[self.sr + st.name] for st in STREAMS if st.has_parameter})
        self.heartbeat_s: float | None = HEARTBEAT_S  # None: stopped by SET_MESSAGE_INTERVAL -1
        self.next_heartbeat = now
        self.sent_home = hub.ap.home  # as the last HOME_POSITION on this link said
        self.sent_serial = hub._serial  # events before the session started are not replayed
        self.sent_current = hub.ap.mission_current
        self.sent_control = hub.ap.payload.mount.control  # the gimbal's primary control, as last told
        self.sent_mode = (hub.ap.armed, hub.ap.mode)  # as the last HEARTBEAT on this link said
        self.terrain_asked: float | None = None  # when this link last sent a TERRAIN_REQUEST (AP_Terrain's per channel)
        self.bad_frames = 0  # frames that did not parse
        self.refused = 0  # frames refused by signing
        self.dropped: Counter[str] = Counter()  # decoded messages whose handling raised, by type
        self.received = 0
        self.created = now
        self.last_rx: float | None = None
        self.peer_sysid: int | None = None
        self._next_input_warning = now
        # What a ground station listening at boot hears from ArduPilot (the banner), then the
        # problems found at start-up: one that connects later hears the same.
        self._pending_notes: list = self._banner() + [_statustext(sev, text) for sev, text in hub.boot_problems]

    # --- receiving ----------------------------------------------------------------------------
    def receive(self, data: bytes, now: float) -> bytes:
        """The replies to one datagram (TCP: one read). This is the link's one catch-all: a frame
        that does not parse is counted in `bad_frames`, a decoded message whose handling raised
        in `dropped` (by message type) and told to the hub; either is dropped, the link goes on."""
        counts = self.hub.signing.counts
        refused_before = counts.refused
        out: list = []
        broken = None
        for msg in self._decode(data):
            kind = msg.get_type()
            self.received += 1
            self.last_rx = now
            try:
                out += self._dispatch(msg, kind, now)
            except Exception as e:  # a bug to fix where the message is validated, never fatal here
                self.dropped[kind] += 1
                self.hub.on_input_dropped(kind, e)
                broken = f"{kind} dropped: {type(e).__name__}"
        refused = counts.refused - refused_before
        self.refused += refused
        self.bad_frames -= refused  # pymavlink hands a refused frame over as BAD_DATA: not malformed
        # Why input was dropped, to this ground station only and at most every INPUT_WARNING_S:
        # a flood of bad frames must not become a flood of STATUSTEXT.
        if (refused or broken) and now >= self._next_input_warning:
            self._next_input_warning = now + INPUT_WARNING_S
            text = f"Signing: {self.refused} unsigned/bad frames refused" if refused else broken
            out.append(_statustext(mavlink.MAV_SEVERITY_WARNING, text))
        return self._pack(out)

    def _decode(self, data: bytes) -> list:
        """The messages in `data` that parse; the frames that do not are counted in bad_frames."""
        msgs, bad = parse_datagram(self.mav, data, stream=not self.datagram)
        self.bad_frames += bad
        return msgs

    @property
    def handler_errors(self) -> int:
        """Messages dropped because handling them raised."""
        return sum(self.dropped.values())

    def _for_us(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        return ts in (0, self.sysid)

    def _dispatch(self, msg, kind: str, now: float) -> list:
        hub, ap = self.hub, self.hub.ap
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS:
                self.peer_sysid = msg.get_srcSystem()
                # with signing on, only a signed heartbeat says the ground station is there
                trusted = msg._signed or not hub.signing.enabled
                if msg.get_srcSystem() == int(hub.params["SYSID_MYGCS"]) and trusted:
                    hub.last_gcs_heartbeat = now
            return []
        if kind == "SETUP_SIGNING":
            return self._setup_signing(msg) if self._for_us(msg) else []
        if kind in self.params_svc.OWNED:
            # "requesting parameters is a convenient way to get extra information" (ArduPilot
            # sends its banner on PARAM_REQUEST_LIST)
            banner = self._banner() if kind == "PARAM_REQUEST_LIST" and self._for_us(msg) else []
            return banner + self.params_svc.handle(msg, now)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and is_guided_request(msg) and self._for_us(msg):
            return self._guided_item(msg)
        if kind in self.mission_svc.OWNED:
            return self.mission_svc.handle(msg, now)
        if not self._for_us(msg):
            return []
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return self._command(msg, kind)
        if kind in log_service.OWNED:
            transfer = hub.log_transfer
            return transfer.handle(msg, self, ap.armed) if transfer is not None else []
        if kind == "FILE_TRANSFER_PROTOCOL":  # (after the _for_us check above: ours only)
            return self.ftp.handle(msg, now) if msg.target_component in (0, self.compid) else []
        if kind == "SET_MODE":
            ap.set_mode(int(msg.custom_mode))  # a refusal is said by the vehicle, in ArduPlane's words
            hub.collect()
            return []
        if kind == "REQUEST_DATA_STREAM":
            self._request_data_stream(msg)
            return []
        if kind == "TERRAIN_CHECK":  # AP_Terrain::handle_terrain_check: the report for that place
            return [terrain_report(ap, msg.lat, msg.lon)]
        if kind == "TERRAIN_DATA":   # AP_Terrain::handle_terrain_data: a 4x4 grid asked for (else ignored)
            take = getattr(ap.terrain, "take", None) if ap.params["TERRAIN_ENABLE"] == 1 else None
            if take is not None:
                take(msg.lat, msg.lon, msg.grid_spacing, msg.gridbit, msg.data)
            return []
        if kind in ("MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE"):
            # RC input (autopilot/rc_input.py), from our ground station only, as ArduPilot's
            # handle_rc_channels_override and handle_manual_control ("Only accept control from our gcs")
            if msg.get_srcSystem() == int(hub.params["SYSID_MYGCS"]):
                t = ap.state_time or 0.0
                if kind == "MANUAL_CONTROL":
                    ap.rc.manual_control(t, msg.x, msg.y, msg.z, msg.r, hub.params)
                else:
                    ap.rc.override(t, [getattr(msg, f"chan{i}_raw", 0) for i in range(1, 19)], hub.params)
            return []
        return []

    def _request_data_stream(self, msg) -> None:
        """GCS_MAVLINK::handle_request_data_stream: a group's rate (ALL: every group but the
        parameters') for this link, saved as its link's SRn_ parameter (Plane persists stream rates).
        An unknown stream or start_stop is ignored, as ArduPilot does: the message has no answer."""
        if msg.start_stop not in (0, 1):
            return
        hz = float(msg.req_message_rate) if msg.start_stop == 1 else 0.0
        groups = STREAMS if msg.req_stream_id == mavlink.MAV_DATA_STREAM_ALL else \
            [g for g in (BY_DATA_STREAM.get(msg.req_stream_id),) if g is not None]
        for group in groups:
            self.streams.set_group_rate(group, hz)
            if group.has_parameter:
                self._save_stream_rate(self.sr + group.name, hz)

    def _save_stream_rate(self, name: str, hz: float) -> None:
        params = self.hub.params
        value = float(min(MAX_RATE_HZ, max(0, int(hz))))  # AP_Int16, within the parameter's range
        if params[name] != value:
            params.set(name, value)
            self.hub.on_param_set(name, value)

    def _setup_signing(self, msg) -> list:
        hub = self.hub
        r = hub.signing.setup_request(msg.secret_key, msg.initial_timestamp, msg._signed)
        if r.ok:
            try:
                hub.on_signing_key(r.key)  # persisted first: a key we could not keep is not used
            except OSError as e:
                r.ok, r.reason = False, f"Signing setup failed: {type(e).__name__}"
        if r.ok:
            hub.signing.set_key(r.key, r.timestamp)
        hub.say(mavlink.MAV_SEVERITY_INFO if r.ok else mavlink.MAV_SEVERITY_WARNING, r.reason)
        return self._events()

    def _guided_item(self, msg) -> list:
        item = MissionItem.from_mavlink(msg)
        alt = item.alt_m if item.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT else item.alt_m - (self.hub.ap.home.alt_m if self.hub.ap.home else 0)
        ok, why = self.hub.ap.guided_goto(item.lat_deg, item.lon_deg, alt)
        if not ok:
            self.hub.say(mavlink.MAV_SEVERITY_WARNING, f"Guided: {why}")
        self.hub.collect()
        result = mavlink.MAV_MISSION_ACCEPTED if ok else mavlink.MAV_MISSION_ERROR
        return self._events() + [mavlink.MAVLink_mission_ack_message(
            msg.get_srcSystem(), msg.get_srcComponent(), result, mavlink.MAV_MISSION_TYPE_MISSION)]

    # --- commands -----------------------------------------------------------------------------
    def _command(self, msg, kind: str) -> list:
        cmd = msg.command
        try:
            result, extra = self._run_command(msg, kind)
        except (ValueError, TypeError, OverflowError) as e:
            result, extra = mavlink.MAV_RESULT_DENIED, []
            self.hub.say(mavlink.MAV_SEVERITY_WARNING, f"Command {cmd} refused: {e}")
        self.hub.collect()
        ack = mavlink.MAVLink_command_ack_message(cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        return self._events() + [ack] + extra  # the reason (STATUSTEXT) before the ack, as ArduPilot

    def _run_command(self, msg, kind: str) -> tuple[int, list]:
        ap, C = self.hub.ap, mavlink
        cmd = msg.command
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if kind == "COMMAND_INT":
            x, y, z = msg.x / 1e7, msg.y / 1e7, msg.z
            frame = msg.frame
        else:
            x, y, z = msg.param5, msg.param6, msg.param7
            frame = C.MAV_FRAME_GLOBAL_RELATIVE_ALT
        def ok(r: tuple[bool, str], refused: int = C.MAV_RESULT_FAILED) -> tuple[int, list]:
            # The vehicle says what ArduPlane says on a refusal (or nothing, where ArduPlane is
            # silent); the ack is ArduPilot's: FAILED when arming, a mode or a speed is refused.
            return (C.MAV_RESULT_ACCEPTED if r[0] else refused), []
        def bad_input(why: str, result: int) -> tuple[int, list]:
            # Parameters no vehicle could take: ArduPilot's code, and what was wrong (ArduPilot
            # is silent here; a user's script is better told which parameter).
            self.hub.say(C.MAV_SEVERITY_WARNING, why)
            return result, []
        if cmd == C.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] not in (0.0, 1.0):  # ArduPilot: param1 is 1 (arm) or 0 (disarm), else unsupported
                return C.MAV_RESULT_UNSUPPORTED, []
            if p[0] == 1.0:
                return ok(ap.arm(force=p[1] in (FORCE_ARM, FORCE_ARM_DISARM)))
            return ok(ap.disarm(force=p[1] == FORCE_ARM_DISARM))
        if cmd == C.MAV_CMD_DO_SET_MODE:
            return ok(ap.set_mode(int(p[1])))
        if cmd == C.MAV_CMD_MISSION_START:
            if int(p[0]) > 0:
                ap.set_current(int(p[0]))
            return ok(ap.set_mode(M.AUTO))
        if cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ok(ap.set_mode(M.RTL))
        if cmd == C.MAV_CMD_DO_LAND_START:
            return ok(ap.start_landing_sequence())
        if cmd == C.MAV_CMD_DO_GO_AROUND:  # param1: the altitude to climb to, m above home (0: the default)
            return ok(ap.go_around(p[0]))
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            if math.isfinite(z) and z > 0:
                ap.params.set("TKOFF_ALT", z)
            return ok(ap.set_mode(M.TAKEOFF))
        if cmd == C.MAV_CMD_DO_REPOSITION:
            if not (math.isfinite(x) and math.isfinite(y)) or (x == 0 and y == 0):
                return bad_input(f"Reposition refused: position {x}, {y}", C.MAV_RESULT_DENIED)
            if math.isinf(z):
                return bad_input(f"Reposition refused: altitude {z}", C.MAV_RESULT_DENIED)
            home_alt = ap.home.alt_m if ap.home else 0.0
            alt = z if frame in (C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) else z - home_alt
            if math.isnan(alt):  # MAVLink's NaN: keep the present altitude
                alt = ap.state.altitude if ap.state else 50.0
            done, why = ap.guided_goto(x, y, alt)
            return (C.MAV_RESULT_ACCEPTED, []) if done else bad_input(f"Guided: {why}", C.MAV_RESULT_DENIED)
        if cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            if not (math.isfinite(p[0]) and math.isfinite(p[1])):
                return bad_input(f"Change speed refused: type {p[0]}, speed {p[1]}", C.MAV_RESULT_FAILED)
            return ok(ap.change_speed(p[1], p[0]))  # param1 the speed type, param2 the speed
        if cmd == C.MAV_CMD_DO_SET_HOME:
            from uavmath.geodesy import Home
            if p[0] >= 0.5:
                if ap.state is None or ap.home is None:
                    return C.MAV_RESULT_DENIED, []
                lat, lon, alt = ned_to_geodetic(ap.home, *ap.state.pos)
                ap.set_home(Home(lat, lon, alt))
            else:
                if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
                        and -90 <= x <= 90 and -180 <= y <= 180) or (x == 0 and y == 0):
                    return bad_input(f"Set home refused: {x}, {y}, {z}", C.MAV_RESULT_FAILED)
                ap.set_home(Home(x, y, z))
            return C.MAV_RESULT_ACCEPTED, []
        if cmd == C.MAV_CMD_DO_SET_MISSION_CURRENT:
            return ok(ap.set_current(int(p[0])))
        if cmd == C.MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(p)
        if cmd == C.MAV_CMD_DO_SEND_BANNER:
            return C.MAV_RESULT_ACCEPTED, self._banner()
        if cmd == C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            if p[0] != 1:  # ArduPilot: param1 must be 1 ("request autopilot version")
                return C.MAV_RESULT_FAILED, []
            return C.MAV_RESULT_ACCEPTED, [self._message("AUTOPILOT_VERSION")]
        if cmd in PAYLOAD_COMMANDS:
            # servos, relays, the camera, the gimbal (autopilot/payload.py), as COMMAND_INT carries
            # them (GCS_MAVLINK::convert_COMMAND_LONG_to_COMMAND_INT)
            x_int, y_int, z_param = _command_int_xyz(msg, kind)
            return ap.payload_command(cmd, p, x_int, y=y_int, z=z_param, frame=frame,
                                      source=(msg.get_srcSystem(), msg.get_srcComponent())), []
        if cmd == C.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_message_interval(p), []
        if cmd == C.MAV_CMD_GET_MESSAGE_INTERVAL:
            return self._get_message_interval(p[0])
        return C.MAV_RESULT_UNSUPPORTED, []

    def _request_message(self, p) -> tuple[int, list]:
        """GCS_MAVLINK::handle_command_request_message: the message once, after the ACK; one with
        nothing to say yet (no home) is still ACCEPTED and sends nothing, as ArduPilot's."""
        msg_id = _message_id(p[0])
        if msg_id == mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            return self._get_message_interval(p[1])
        name = MSG_NAMES.get(msg_id)
        if name is None:
            return mavlink.MAV_RESULT_FAILED, []
        m = self._message(name)
        return mavlink.MAV_RESULT_ACCEPTED, m if isinstance(m, list) else [m]

    def _set_message_interval(self, p) -> int:
        """GCS_MAVLINK::handle_command_set_message_interval, with ArduPilot's answers: an unknown
        message, param3 not 0 or an interval under -1 DENIED; 0 the default (the group's rate);
        -1 stop; under 1 ms 1 ms; over 60 s 60 s; faster than the loop allows DENIED. Every
        refusal says why (ArduPilot SITL does for the unknown message and the too fast one)."""
        C = mavlink
        msg_id, us = _message_id(p[0]), p[1]
        name = MSG_NAMES.get(msg_id)
        if name is None:
            return self._interval_refused(f"No ap_message for mavlink id ({msg_id})")  # (ArduPilot SITL's)
        if p[2] != 0:
            return self._interval_refused(f"Message interval refused: param3 {p[2]} (must be 0)")
        if not math.isfinite(us) or us < -1:
            return self._interval_refused(f"Message interval refused: {us} us")
        us = int(us)
        ms = (self._default_interval_ms(name) if us == 0 else 0 if us == -1 else 1 if us < 1000
              else MAX_INTERVAL_MS if us > MAX_INTERVAL_MS * 1000 else us // 1000)
        if 0 < ms < MIN_INTERVAL_MS:
            return self._interval_refused(f"Requested rate for message ID {msg_id} too fast. Increase SCHED_LOOP_RATE")
        if name == "HEARTBEAT":
            self.heartbeat_s = ms / 1000.0 if ms else None
        else:
            self.streams.set_interval_ms(name, ms)
        return C.MAV_RESULT_ACCEPTED

    def _interval_refused(self, why: str) -> int:
        self.hub.say(mavlink.MAV_SEVERITY_INFO, why)
        return mavlink.MAV_RESULT_DENIED

    def _default_interval_ms(self, name: str) -> int:
        return int(HEARTBEAT_S * 1000) if name == "HEARTBEAT" else self.streams.default_interval_ms(name)

    def _get_message_interval(self, param) -> tuple[int, list]:
        """GCS_MAVLINK::handle_command_get_message_interval: MESSAGE_INTERVAL with the interval
        (-1 when not sent; 0 and FAILED for a message this vehicle does not know)."""
        msg_id = _message_id(param)
        name = MSG_NAMES.get(msg_id) if 0 <= msg_id < 1 << 16 else None
        if name is None:
            return mavlink.MAV_RESULT_FAILED, [mavlink.MAVLink_message_interval_message(msg_id & 0xFFFF, 0)]
        if name == "HEARTBEAT":
            us = int(self.heartbeat_s * 1e6) if self.heartbeat_s else -1
        else:
            us = self.streams.interval_us(name)
        return mavlink.MAV_RESULT_ACCEPTED, [mavlink.MAVLink_message_interval_message(msg_id, us)]

    # --- sending ------------------------------------------------------------------------------
    def tick(self, now: float) -> bytes:
        """Wall-time duties: heartbeat, transfer retries, and events when no simulator runs."""
        out = self._pending_notes + self._events()  # the reason first, then the heartbeat showing it
        self._pending_notes = []
        if self.heartbeat_s is not None and now >= self.next_heartbeat:
            out.append(self._message("HEARTBEAT"))
            self.sent_mode = (self.hub.ap.armed, self.hub.ap.mode)
            if not self.hub.sim_link_ok:  # no simulator steps, no streams: say the sensors are out
                out.append(self._message("SYS_STATUS"))
            self.next_heartbeat = now + self.heartbeat_s
        out += self.params_svc.poll(now)
        out += self.mission_svc.poll(now)
        if self.hub.log_transfer is not None:  # a log download's next burst, if it is on this link
            out += self.hub.log_transfer.poll(self, self.hub.ap.armed)
        for svc in (self.params_svc, self.mission_svc, self.ftp):
            for sev, text in svc.events:
                out.append(_statustext(sev, text))
            svc.events.clear()
        return self._pack(out)

    def stream(self, sim_t: float) -> bytes:
        """Telemetry due at simulator time sim_t (called after every autopilot step)."""
        # This step's events first: telemetry after them already shows their consequence (a
        # NAV_CONTROLLER_OUTPUT for the next leg must not arrive before that leg's MISSION_CURRENT).
        out: list = self._events()
        if self.hub.ap.state is not None:
            for name in self.streams.due(sim_t):
                m = self._message(name)
                out += m if isinstance(m, list) else [m]   # (MSG_TERRAIN is a report and a request)
        return self._pack(out) if out else b""

    def _events(self) -> list:
        out = []
        if self.sent_serial != self.hub._serial:
            for serial, sev, text in self.hub.statustexts:
                if serial > self.sent_serial:
                    out.append(_statustext(sev, text))
            for serial, seq in self.hub.reached:
                if serial > self.sent_serial:
                    out.append(mavlink.MAVLink_mission_item_reached_message(seq))
            for serial, shot in self.hub.shots:
                if serial > self.sent_serial:
                    out.append(camera_feedback(shot))
            self.sent_serial = self.hub._serial
        current = self.hub.ap.mission_current
        if current != self.sent_current:  # as ArduPilot: MISSION_CURRENT at once when it changes
            self.sent_current = current
            out.append(self._message("MISSION_CURRENT"))
        control = self.hub.ap.payload.mount.control
        if control != self.sent_control:  # AP_Mount_Backend: GIMBAL_MANAGER_STATUS to every link on a change
            self.sent_control = control
            out.append(self._message("GIMBAL_MANAGER_STATUS"))
        mode = (self.hub.ap.armed, self.hub.ap.mode)
        armed_now = mode[0] and not self.sent_mode[0]
        if self.hub.ap.home != self.sent_home or (armed_now and self.hub.ap.home is not None):
            # ArduPilot sends HOME_POSITION when home is set and when it arms; it does not
            # stream it (QGroundControl asks for it with SET_MESSAGE_INTERVAL)
            self.sent_home = self.hub.ap.home
            out.append(self._message("HOME_POSITION"))
        if mode != self.sent_mode:
            # Armed, disarmed or a new mode: a HEARTBEAT at once, not at the next 1 Hz one (of wall
            # time: at --speedup max that is minutes of flight later).
            self.sent_mode = mode
            out.append(self._message("HEARTBEAT"))
        return out

    @staticmethod
    def _banner() -> list:
        return [_statustext(mavlink.MAV_SEVERITY_INFO, line) for line in firmware.banner()]

    def _pack(self, msgs: list) -> bytes:
        return b"".join(pack_frame(self.mav, m) for m in msgs if m is not None)

    def _mission_state(self) -> int:
        ap = self.hub.ap
        if len(ap.plans.get(MISSION)) <= 1:
            return mavlink.MISSION_STATE_NO_MISSION
        if ap.mode == M.AUTO and ap.armed:
            return mavlink.MISSION_STATE_ACTIVE
        if ap.runner is not None and ap.runner.finished:
            return mavlink.MISSION_STATE_COMPLETE
        return mavlink.MISSION_STATE_NOT_STARTED

    def _message(self, name: str):
        return SENDERS[name](self)
