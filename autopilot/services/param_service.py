"""The MAVLink parameter microservice, vehicle side, sans I/O.

https://mavlink.io/en/services/parameter.html. Decoded pymavlink messages go in through
`handle(msg, now)`; pymavlink message objects (PARAM_VALUE) come out, and the driver packs them for
each link. A list download is streamed by `poll(now)`: a batch of at most `burst` PARAM_VALUEs at
most every `batch_interval_s` (ArduPilot's SRn_PARAMS rate of queued_param_send), so a full list
never floods a link. Refusals and unknown names are reported in `events` as
(MAV_SEVERITY, text) pairs for STATUSTEXT; the driver drains the list.

Encoding (for AUTOPILOT_VERSION.capabilities: `PARAM_CAPABILITIES`)
    MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT, the bit ArduPilot sets (GCS_MAVLINK::capabilities), and
    ArduPilot's encoding: a parameter goes out with the MAV_PARAM_TYPE of its AP_Param type
    (GCS_MAVLINK::mav_param_type: AP_Int8 INT8, AP_Int16 INT16, AP_Int32 INT32, AP_Float REAL32;
    `params.TABLE` declares each one's type as ArduPlane does), an integer's value C-cast into the
    float `param_value` field (7 -> 7.0f, not the int's bytes). Ground stations know ArduPilot's C-cast encoding from the
    autopilot type (QGroundControl, MAVProxy), so the newer PARAM_ENCODE_C_CAST bit, which
    ArduPilot does not set, is not set either. On PARAM_SET the
    `param_type` field is not trusted: the float value is read the same way whatever it says,
    and the parameter table decides whether it must be an integer and what it can hold.

Wire precision
    `param_value` is a float32. A received value is taken as the shortest decimal that rounds to
    the same float32 (0.1f -> 0.1, not 0.100000001490116), i.e. what the user typed; so a limit
    such as max = 0.1 can be set exactly and a value echoed back unchanged does not drift.

Protocol decisions
    - Parameter order and param_index are the order of `params.TABLE`; param_count is its length.
    - PARAM_REQUEST_LIST (re)starts the stream from index 0; handle() answers nothing itself.
    - PARAM_REQUEST_READ: param_index == -1 reads by name, anything else by index. Unknown name
      or index: no PARAM_VALUE (as the spec says), an event "unknown parameter ...".
    - PARAM_SET accepted: PARAM_VALUE with the stored value and its real index; on_set(name, value)
      is called only when the value actually changed. Refused (unknown name, not a number,
      NaN/inf, out of range, non-integer for an integer parameter, beyond what its type holds,
      e.g. 200 for an AP_Int8): a known name is answered
      with its unchanged value (the spec's "refused"), an unknown one with nothing; the reason
      is in the event either way.
    - Names are case-sensitive, as in ArduPilot. A param_id is cut at its first NUL and decoded
      as ASCII with errors replaced, whether pymavlink hands over str or bytes.
    - Only messages for this system (target_system == system_id or 0) and this component
      (target_component == component_id or 0) are handled; others answer nothing.
    - Hostile field values are answered by validation, not by a catch-all: what cannot be
      understood answers nothing and leaves an event; an on_set callback that raises leaves the
      value set and an event. Anything else raising out of handle() is a bug, and the link's
      receive (GcsSession) drops and counts that message.
"""
from __future__ import annotations

import math
import struct
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.params import BY_NAME, TABLE, ApType, ParamError, Params
from uavlink.param_types import MAV_PARAM_TYPES

PARAM_CAPABILITIES = mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT

_SEV_WARNING = mavlink.MAV_SEVERITY_WARNING
_SEV_ERROR = mavlink.MAV_SEVERITY_ERROR


def normalise_name(raw) -> str:
    """A MAVLink param_id (str or bytes, NUL padded) as a parameter name."""
    if isinstance(raw, (bytes, bytearray, memoryview)):
        return bytes(raw).split(b"\x00", 1)[0].decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


def from_wire_float(value):
    """The decimal a float32 on the wire stands for: the shortest one that rounds to it.
    Non-numbers, non-finite and out-of-float32-range values are returned for check() to refuse."""
    try:
        f = float(value)
    except (TypeError, ValueError, OverflowError):
        return value
    if not math.isfinite(f):
        return f
    try:
        bits = struct.pack("<f", f)
    except (OverflowError, struct.error):
        return f
    for digits in range(1, 10):
        candidate = float(f"{f:.{digits}g}")
        try:
            if struct.pack("<f", candidate) == bits:
                return candidate
        except (OverflowError, struct.error):  # rounded past float32's largest: more digits
            continue
    return struct.unpack("<f", bits)[0]




def mav_param_type(name: str) -> int:
    """The MAV_PARAM_TYPE a parameter goes out with (REAL32 for a name not in the table)."""
    p = BY_NAME.get(name)
    return MAV_PARAM_TYPES[(p.type if p is not None else ApType.FLOAT).name]


class ParamService:
    OWNED = {"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"}

    def __init__(self, params: Params, system_id: int, component_id: int,
                 on_set: Callable[[str, float], None] = lambda n, v: None,
                 burst: int = 20, batch_interval_s: float = 0.0) -> None:
        self.params = params
        self.system_id = int(system_id)
        self.component_id = int(component_id)
        self.on_set = on_set
        self.burst = max(1, int(burst))
        self.batch_interval_s = batch_interval_s
        self._next_batch = -math.inf
        self.events: list[tuple[int, str]] = []
        self._names: tuple[str, ...] = tuple(p.name for p in TABLE)
        self._index: dict[str, int] = {n: i for i, n in enumerate(self._names)}
        self._next: int | None = None  # next index of the list download in progress
        self._notices_sent = len(params.notices)   # Params.set_and_notify's changes told so far

    @property
    def count(self) -> int:
        return len(self._names)

    @property
    def list_in_progress(self) -> bool:
        return self._next is not None

    # --- entry points ---

    def handle(self, msg, now: float) -> list:
        if not isinstance(msg, mavlink.MAVLink_message):
            self.events.append((_SEV_ERROR, f"parameter service: {type(msg).__name__} is not a MAVLink message"))
            return []
        kind = msg.get_type()
        if kind not in self.OWNED or not self._for_us(msg):
            return []
        if kind == "PARAM_REQUEST_LIST":
            self._next = 0
            return []
        if kind == "PARAM_REQUEST_READ":
            return self._read(msg)
        return self._set(msg)

    def poll(self, now: float) -> list:
        notices = self.params.notices
        told = [self._value(self._index[n]) for n in notices[self._notices_sent:]]
        self._notices_sent = len(notices)
        if self._next is None or now < self._next_batch:
            return told
        self._next_batch = now + self.batch_interval_s
        start = self._next
        stop = min(start + self.burst, self.count)
        out = told + [self._value(i) for i in range(start, stop)]
        self._next = stop if stop < self.count else None
        return out

    # --- the three requests ---

    def _for_us(self, msg) -> bool:
        ts = getattr(msg, "target_system", None)
        tc = getattr(msg, "target_component", None)
        return ts in (0, self.system_id) and tc in (0, self.component_id)

    def _read(self, msg) -> list:
        index = msg.param_index
        if index == -1:
            name = normalise_name(msg.param_id)
            i = self._index.get(name)
            if i is None:
                self.events.append((_SEV_WARNING, f"unknown parameter {name!r}"))
                return []
        else:
            i = index
            if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < self.count:
                self.events.append((_SEV_WARNING, f"unknown parameter index {index!r}"))
                return []
        return [self._value(i)]

    def _set(self, msg) -> list:
        name = normalise_name(msg.param_id)
        i = self._index.get(name)
        if i is None:
            self.events.append((_SEV_WARNING, f"PARAM_SET refused: unknown parameter {name!r}"))
            return []
        old = self.params[name]
        try:
            new = self.params.check(name, from_wire_float(msg.param_value))
        except ParamError as e:
            self.events.append((_SEV_WARNING, f"PARAM_SET refused: {e}"))
            return [self._value(i)]
        self.params.set(name, new)
        if new != old:
            try:
                self.on_set(name, new)
            except Exception as e:
                self.events.append((_SEV_ERROR, f"{name} set but not saved: {type(e).__name__}: {e}"))
        return [self._value(i)]

    def _value(self, i: int):
        name = self._names[i]
        return mavlink.MAVLink_param_value_message(
            param_id=name.encode("ascii"),
            param_value=float(self.params[name]),
            param_type=mav_param_type(name),
            param_count=self.count,
            param_index=i,
        )
