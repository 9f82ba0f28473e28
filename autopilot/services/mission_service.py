"""The MAVLink mission microservice, vehicle side, sans I/O: mission, fence and rally plans.

https://mavlink.io/en/services/mission.html, with ArduPilot's conventions (mission seq 0 is home).
Decoded pymavlink messages from one ground-station link go in through `handle(msg, now)`;
pymavlink message objects come out and the driver packs them with that link's MAVLink object.
`poll(now)` drives the upload timeouts and retries. `now` is wall-clock seconds handed in: this
module never reads a clock. Events worth a STATUSTEXT are appended to `events` as
(MAV_SEVERITY, text); the driver drains the list. One service per connection, one PlanStore
shared by all of them.

Upload (GCS -> vehicle), one transfer per mission type, owned by the sender that started it
    - MISSION_COUNT starts it; the vehicle asks for seq 0..count-1 in order with
      MISSION_REQUEST_INT and accepts MISSION_ITEM_INT or the legacy MISSION_ITEM (float x/y).
    - count > max_items: MISSION_ACK NO_SPACE at once. count 0: the plan is cleared, ACCEPTED.
    - A new MISSION_COUNT from the owner restarts the transfer; one from another sender while
      that type is being uploaded: DENIED (types are independent: two senders may upload a
      mission and a fence at the same time).
    - An item with the expected seq is taken; any other seq (a duplicate of a received one, or
      out of order) is dropped and the current request re-sent, unless it was sent less than
      `resend_guard_s` ago: a GCS that answers every request, on a link that duplicates, would
      otherwise double the traffic on each round.
    - Every re-send of the current request counts as a retry; a request unanswered for
      `timeout_s` is re-sent; when one is due after `max_retries` re-sends the transfer is
      cancelled with MISSION_ACK OPERATION_CANCELLED. Progress resets the count.
    - After the last item the plan is validated and stored all-or-nothing (PlanStore.replace):
      MISSION_ACK ACCEPTED (opaque_id = the plan version, where the dialect has the field), or
      the first problem's MAV_MISSION_RESULT, the problems' reasons (the first
      MAX_PROBLEM_EVENTS) going to `events`. The stored plan is untouched by any failed,
      refused or cancelled upload. Transfers are per connection: uploads on two connections at
      once both run, and the last one completed is the plan (each stored plan is whole).
    - The final ACK is remembered for a while: if the GCS, having lost it, re-sends one of the
      items, the same ACK is re-sent instead of an error.
    - An item that cannot even be read into a MissionItem (only possible for message objects
      not from the wire) cancels the transfer with MAV_MISSION_INVALID.
    - Mission types are independent (the spec's "stored and handled separately"), so an item
      whose mission_type has no upload in progress is answered MAV_MISSION_ERROR for that type
      and does not disturb the upload of another type; this is what ArduPilot does. An unknown
      mission type is answered MAV_MISSION_UNSUPPORTED.
    - An item from another sender than the owner: MAV_MISSION_DENIED to it, transfer untouched.
    - A MISSION_ACK with an error from the owner cancels the transfer (the spec's cancel).
    - MISSION_ITEM(_INT) for the mission with current = 2 or 3 is ArduPilot's guided-mode "fly
      to" / altitude change, not a mission upload: handle() answers [] (see `is_guided_request`).

Download (vehicle -> GCS): stateless for the GCS, consistent for the vehicle
    - MISSION_REQUEST_LIST answers MISSION_COUNT and takes a snapshot of the plan for that
      sender and type, which the following MISSION_REQUEST_INT / MISSION_REQUEST (both answered
      with MISSION_ITEM_INT, as the spec says) are served from, so a plan stored meanwhile by
      another connection does not mix two plans. The GCS's MISSION_ACK drops the snapshot;
      otherwise it expires. A request without a snapshot is served from the stored plan.
    - Re-requests just re-send (idempotent). Out-of-range seq: MISSION_ACK INVALID_SEQUENCE.
    - An empty stored mission with home_item() giving an item is reported as count 1 with that
      item as seq 0 (ArduPilot).
    - While an upload of that type is in progress, download requests are DENIED (ArduPilot).

Other messages
    - MISSION_CLEAR_ALL (one type or MAV_MISSION_TYPE_ALL): cleared, ACK ACCEPTED (echoing the
      request's mission_type). DENIED if another sender is uploading one of those types; the
      sender's own upload of it is abandoned.
    - MISSION_SET_CURRENT: out of range of the stored mission, or set_current() says no: an
      event and MISSION_ACK INVALID_SEQUENCE; else MISSION_CURRENT (`mission_current`).
    - MISSION_WRITE_PARTIAL_LIST / MISSION_REQUEST_PARTIAL_LIST: MISSION_ACK UNSUPPORTED and an
      event; nothing changes.
    - Only messages with target_system == system_id or 0 are handled (target_component is not
      checked: ground stations variously send 0, 1 or 190 there). Others, and types not in
      OWNED, answer [].
    - Hostile field values are answered by validation (an error ACK), not by a catch-all; a
      callback that raises leaves an event. Anything else raising out of handle() is a bug, and
      the link's receive (GcsSession) drops and counts that message.
"""
from __future__ import annotations

import dataclasses
import inspect
import numbers
from dataclasses import dataclass, field
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import (FENCE, KIND_NAMES, KINDS, MISSION, RALLY, MissionItem, PlanStore,
                               result_name)

OWNED = frozenset({
    "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST", "MISSION_REQUEST_PARTIAL_LIST",
})

ALL = mavlink.MAV_MISSION_TYPE_ALL
UINT16_MAX = 0xFFFF

_INFO = mavlink.MAV_SEVERITY_INFO
_WARNING = mavlink.MAV_SEVERITY_WARNING
_ERROR = mavlink.MAV_SEVERITY_ERROR

_RECEIVED_TEXT = {MISSION: "Flight plan received", FENCE: "Fence received",
                  RALLY: "Rally points received"}
_TITLE = {MISSION: "Mission", FENCE: "Fence", RALLY: "Rally"}
# At most this many problem reasons of one refused upload go to `events` (STATUSTEXT is slow).
MAX_PROBLEM_EVENTS = 5

_ctor_params: dict[type, frozenset[str]] = {}


def _build(cls, *args, **extensions):
    """A message object, passing only the extension fields this dialect's class has (MISSION_ACK's
    opaque_id, MISSION_CURRENT's plan ids, ... exist only in newer dialects)."""
    names = _ctor_params.get(cls)
    if names is None:
        names = frozenset(inspect.signature(cls.__init__).parameters)
        _ctor_params[cls] = names
    return cls(*args, **{k: v for k, v in extensions.items() if k in names})


def _int(value) -> int | None:
    """A field as an int, or None when it is not an integer (a message object not from the wire)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        return None
    return int(value)


def _u8(value: int) -> int:
    """An echoed uint8 field that fits the wire (garbage-in objects must not make us unpackable)."""
    return value if isinstance(value, int) and 0 <= value <= 0xFF else 0


def is_guided_request(msg) -> bool:
    """ArduPilot's guided-mode waypoint (current == 2) or altitude change (current == 3): a
    MISSION_ITEM(_INT) for the mission that is a command, not part of an upload."""
    return (msg.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM")
            and _int(getattr(msg, "mission_type", MISSION)) == MISSION
            and _int(getattr(msg, "current", 0)) in (2, 3))


@dataclass
class _Upload:
    kind: int
    src: tuple[int, int]
    count: int
    request_t: float  # when the current request was last sent
    items: list[MissionItem] = field(default_factory=list)
    retries: int = 0  # re-sends of the current request

    @property
    def next_seq(self) -> int:
        return len(self.items)


@dataclass
class _Finished:
    """A completed upload's final ACK, re-sent if the GCS re-sends an item having lost it."""
    src: tuple[int, int]
    count: int
    ack: object
    t: float


@dataclass
class _Download:
    items: tuple[MissionItem, ...]
    t: float  # last activity


class MissionService:
    OWNED = OWNED

    def __init__(self, plans: PlanStore, system_id: int, component_id: int,
                 home_item: Callable[[], MissionItem | None],
                 on_changed: Callable[[int], None] = lambda kind: None,
                 set_current: Callable[[int], tuple[bool, str]] = lambda seq: (True, ""),
                 timeout_s: float = 1.5, max_retries: int = 5,
                 mission_state: Callable[[], int] | None = None,
                 resend_guard_s: float = 0.2) -> None:
        """`home_item`: seq 0 to report when the stored mission is empty (None: report nothing).
        `on_changed(kind)`: after a plan is stored or cleared. `set_current(seq) -> (ok, text)`:
        MISSION_SET_CURRENT; text is the refusal reason. `mission_state()`: a MISSION_STATE for
        MISSION_CURRENT (default: NO_MISSION without one, else UNKNOWN). `resend_guard_s`: the
        minimum interval between re-sends of the same request triggered by a wrong item."""
        self.plans = plans
        self.system_id = system_id
        self.component_id = component_id
        self.home_item = home_item
        self.on_changed = on_changed
        self.set_current = set_current
        self.mission_state = mission_state
        self.timeout_s = float(timeout_s)
        self.max_retries = int(max_retries)
        self.resend_guard_s = float(resend_guard_s)
        # How long a finished upload's ACK and an idle download snapshot are kept.
        self.linger_s = self.timeout_s * (self.max_retries + 1)
        self.events: list[tuple[int, str]] = []
        # Kinds whose deprecated MISSION_REQUEST / MISSION_ITEM were warned about (once each).
        self._request_warned: set[int] = set()
        self._item_warned: set[int] = set()
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._uploads: dict[int, _Upload] = {}
        self._finished: dict[int, _Finished] = {}
        self._downloads: dict[tuple[tuple[int, int], int], _Download] = {}
        self._handlers = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_ACK": self._on_ack,
            "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
            "MISSION_WRITE_PARTIAL_LIST": self._on_partial,
            "MISSION_REQUEST_PARTIAL_LIST": self._on_partial,
        }

    # --- the driver's interface -----------------------------------------------------------

    def uploading(self, kind: int) -> bool:
        """An upload of this mission type is in progress on this connection."""
        return kind in self._uploads

    def handle(self, msg, now: float) -> list:
        """The replies to one decoded message from this link ([] for one this service does not
        own or that is not for this system)."""
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return []
        target = _int(getattr(msg, "target_system", None))
        if target is None or target not in (0, self.system_id):
            return []
        if is_guided_request(msg):
            return []
        src = (_u8(_int(msg.get_srcSystem())), _u8(_int(msg.get_srcComponent())))
        return handler(msg, src, now)

    def poll(self, now: float) -> list:
        """Timeouts: re-sent requests, cancelled uploads; expiry of remembered state."""
        out = []
        for kind, up in list(self._uploads.items()):
            if not now - up.request_t >= self.timeout_s:
                continue
            if up.retries >= self.max_retries:
                del self._uploads[kind]
                self._say(_WARNING, f"{_TITLE[kind]} upload timed out at item {up.next_seq} of {up.count}")
                out.append(self._ack(up.src, mavlink.MAV_MISSION_OPERATION_CANCELLED, kind))
            else:
                up.retries += 1
                out.append(self._request(up, now))
        for kind, fin in list(self._finished.items()):
            if not now - fin.t < self.linger_s:
                del self._finished[kind]
        for key, dl in list(self._downloads.items()):
            if not now - dl.t < self.linger_s:
                del self._downloads[key]
        return out

    def mission_current(self, seq: int):
        """MISSION_CURRENT for `seq`, with total (home excluded, UINT16_MAX without a mission),
        mission_state and the plan ids where the dialect has those fields."""
        n = len(self.plans.get(MISSION))
        total = n - 1 if n > 1 else UINT16_MAX
        state = mavlink.MISSION_STATE_NO_MISSION if n <= 1 else mavlink.MISSION_STATE_UNKNOWN
        if self.mission_state is not None:
            try:
                s = _int(self.mission_state())
                if s is not None and 0 <= s <= 0xFF:
                    state = s
            except Exception as e:
                self._say(_ERROR, f"mission_state callback failed: {e}")
        return _build(mavlink.MAVLink_mission_current_message, seq, total=total,
                      mission_state=state, mission_id=self._opaque(MISSION),
                      fence_id=self._opaque(FENCE), rally_points_id=self._opaque(RALLY))

    # --- upload ---------------------------------------------------------------------------

    def _on_count(self, msg, src, now):
        kind = self._kind_of(msg)
        if kind not in KINDS:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, kind)]
        up = self._uploads.get(kind)
        if up is not None:
            if up.src != src:
                self._say(_WARNING, f"{_TITLE[kind]} upload denied: another GCS is uploading")
                return [self._ack(src, mavlink.MAV_MISSION_DENIED, kind)]
            del self._uploads[kind]  # the owner restarts; whatever it says now replaces it
        self._finished.pop(kind, None)
        count = _int(getattr(msg, "count", None))
        if count is None or count < 0:
            return [self._ack(src, mavlink.MAV_MISSION_ERROR, kind)]
        cap = self.plans.max_items(kind)
        if count > cap:
            self._say(_WARNING, f"Only {cap} {KIND_NAMES[kind]} items are supported")
            return [self._ack(src, mavlink.MAV_MISSION_NO_SPACE, kind)]
        if count == 0:
            self._clear(kind)
            self._say(_INFO, f"{_TITLE[kind]} cleared")
            return [self._ack(src, mavlink.MAV_MISSION_ACCEPTED, kind, self._opaque(kind))]
        up = _Upload(kind=kind, src=src, count=count, request_t=now)
        self._uploads[kind] = up
        return [self._request(up, now)]

    def _on_item(self, msg, src, now):
        kind = self._kind_of(msg)
        if kind not in KINDS:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, kind)]
        seq = _int(getattr(msg, "seq", None))
        up = self._uploads.get(kind)
        if up is None:
            fin = self._finished.get(kind)
            if (fin is not None and fin.src == src and seq is not None and 0 <= seq < fin.count
                    and now - fin.t < self.linger_s):
                return [fin.ack]  # the GCS lost our final ACK and re-sent an item
            return [self._ack(src, mavlink.MAV_MISSION_ERROR, kind)]
        if up.src != src:
            return [self._ack(src, mavlink.MAV_MISSION_DENIED, kind)]
        if seq != up.next_seq:
            # A duplicate or an out-of-order item: dropped; ask again for the one we need,
            # unless we just did (the wrong item crossed our request on the link).
            if now - up.request_t >= self.resend_guard_s and up.retries < self.max_retries:
                up.retries += 1
                return [self._request(up, now)]
            return []
        if msg.get_type() == "MISSION_ITEM" and kind not in self._item_warned:
            self._item_warned.add(kind)  # taken, as ArduPilot takes it, with its one warning
            self._say(_WARNING, "got MISSION_ITEM; GCS should send MISSION_ITEM_INT")
        try:
            item = MissionItem.from_mavlink(msg)
        except (TypeError, ValueError, AttributeError, OverflowError) as e:
            del self._uploads[kind]
            self._say(_WARNING, f"{_TITLE[kind]} upload refused: seq {seq} unreadable: {e}")
            return [self._ack(src, mavlink.MAV_MISSION_INVALID, kind)]
        up.items.append(item)
        up.retries = 0
        if up.next_seq < up.count:
            return [self._request(up, now)]
        del self._uploads[kind]
        ack = self._store(up)
        self._finished[kind] = _Finished(src=src, count=up.count, ack=ack, t=now)
        return [ack]

    def _store(self, up: _Upload):
        kind = up.kind
        problems = self.plans.replace(kind, up.items)
        if problems:
            self._say(_WARNING, f"{_TITLE[kind]} refused: {result_name(problems[0].result)}")
            for p in problems[:MAX_PROBLEM_EVENTS]:
                self._say(_WARNING, p.reason)
            if len(problems) > MAX_PROBLEM_EVENTS:
                self._say(_WARNING, f"... and {len(problems) - MAX_PROBLEM_EVENTS} more problems")
            return self._ack(up.src, problems[0].result, kind)
        self._say(_INFO, _RECEIVED_TEXT[kind])
        self._changed(kind)
        return self._ack(up.src, mavlink.MAV_MISSION_ACCEPTED, kind, self._opaque(kind))

    def _request(self, up: _Upload, now: float):
        up.request_t = now
        # ArduPilot asks for an upload's items with the deprecated MISSION_REQUEST (MissionItemProtocol::
        # queued_request_send); QGroundControl, MAVProxy and MAVSDK answer MISSION_ITEM_INT all the
        # same, and dronekit answers nothing else.
        return mavlink.MAVLink_mission_request_message(up.src[0], up.src[1], up.next_seq, up.kind)

    # --- download -------------------------------------------------------------------------

    def _on_request_list(self, msg, src, now):
        kind = self._kind_of(msg)
        if kind not in KINDS:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, kind)]
        if kind in self._uploads:
            return [self._ack(src, mavlink.MAV_MISSION_DENIED, kind)]
        items = self._plan_to_send(kind)
        self._downloads[(src, kind)] = _Download(items=items, t=now)
        return [_build(mavlink.MAVLink_mission_count_message, src[0], src[1], len(items), kind,
                       opaque_id=self._opaque(kind))]

    def _on_request(self, msg, src, now):
        kind = self._kind_of(msg)
        if kind not in KINDS:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, kind)]
        if kind in self._uploads:
            return [self._ack(src, mavlink.MAV_MISSION_DENIED, kind)]
        dl = self._downloads.get((src, kind))
        if dl is not None:
            dl.t = now
            items = dl.items
        else:
            items = self._plan_to_send(kind)
        seq = _int(getattr(msg, "seq", None))
        if seq is None or not 0 <= seq < len(items):
            return [self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, kind)]
        try:
            if msg.get_type() == "MISSION_REQUEST":
                # ArduPilot answers the deprecated request with the deprecated MISSION_ITEM (as
                # dronekit needs), warning once per mission type in its words.
                reply = items[seq].to_mission_item(src[0], src[1], self._mav)
                if kind not in self._request_warned:
                    self._request_warned.add(kind)
                    self._say(_WARNING, "got MISSION_REQUEST; use MISSION_REQUEST_INT!")
                return [reply]
            return [items[seq].to_mission_item_int(src[0], src[1], self._mav)]
        except ValueError as e:  # a position that does not fit MISSION_ITEM_INT's 1e7 integers
            self._say(_ERROR, f"{_TITLE[kind]} seq {seq} cannot be sent: {e}")
            return [self._ack(src, mavlink.MAV_MISSION_ERROR, kind)]

    def _plan_to_send(self, kind: int) -> tuple[MissionItem, ...]:
        """The plan as a download gives it. The mission's seq 0 is the vehicle's home as it is now,
        whatever was uploaded there (AP_Mission reads command 0 from the AHRS's home)."""
        items = self.plans.get(kind)
        if kind == MISSION:
            try:
                home = self.home_item()
            except Exception as e:
                self._say(_ERROR, f"home_item callback failed: {e}")
                home = None
            if isinstance(home, MissionItem):
                items = (dataclasses.replace(home, seq=0, mission_type=MISSION),) + tuple(items[1:])
        return items

    def _on_ack(self, msg, src, now):
        kind = self._kind_of(msg)
        result = _int(getattr(msg, "type", None))
        self._downloads.pop((src, kind), None)  # the GCS ends (or gives up) its download
        up = self._uploads.get(kind)
        if up is not None and up.src == src and result != mavlink.MAV_MISSION_ACCEPTED:
            del self._uploads[kind]
            self._say(_INFO, f"{_TITLE[kind]} upload cancelled by the GCS")
        return []

    # --- the rest -------------------------------------------------------------------------

    def _on_clear_all(self, msg, src, now):
        kind = self._kind_of(msg)
        if kind == ALL:
            kinds = KINDS
        elif kind in KINDS:
            kinds = (kind,)
        else:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, kind)]
        if any(k in self._uploads and self._uploads[k].src != src for k in kinds):
            self._say(_WARNING, "Clear denied: another GCS is uploading")
            return [self._ack(src, mavlink.MAV_MISSION_DENIED, kind)]
        for k in kinds:
            self._uploads.pop(k, None)
            self._finished.pop(k, None)
            self._clear(k)
        self._say(_INFO, "All plans cleared" if kind == ALL else f"{_TITLE[kind]} cleared")
        return [self._ack(src, mavlink.MAV_MISSION_ACCEPTED, kind)]

    def _on_set_current(self, msg, src, now):
        seq = _int(getattr(msg, "seq", None))
        n = len(self.plans.get(MISSION))
        if seq is None or not 0 <= seq < n:
            ok, text = False, (f"Mission seq {seq} out of range (no mission)" if n == 0 else
                               f"Mission seq {seq} out of range (0..{n - 1})")
        else:
            try:
                ok, text = self.set_current(seq)
            except Exception as e:
                ok, text = False, f"set current failed: {type(e).__name__}: {e}"
        if not ok:
            self._say(_WARNING, str(text) or f"Cannot set mission seq {seq}")
            return [self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, MISSION)]
        return [self.mission_current(seq)]

    def _on_partial(self, msg, src, now):
        kind = self._kind_of(msg)
        self._say(_WARNING, f"{msg.get_type()} is not supported: send the whole plan")
        return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, kind)]

    # --- helpers --------------------------------------------------------------------------

    @staticmethod
    def _kind_of(msg) -> int:
        """The message's mission_type (MAVLink 1 has none: the mission); -1 when unreadable."""
        kind = _int(getattr(msg, "mission_type", MISSION))
        return -1 if kind is None else kind

    def _opaque(self, kind: int) -> int:
        return self.plans.version(kind) & 0xFFFFFFFF

    def _ack(self, src, result: int, kind: int, opaque_id: int = 0):
        return _build(mavlink.MAVLink_mission_ack_message, src[0], src[1], result, _u8(kind),
                      opaque_id=opaque_id)

    def _clear(self, kind: int) -> None:
        self.plans.clear(kind)
        self._changed(kind)

    def _changed(self, kind: int) -> None:
        for key in [k for k in self._downloads if k[1] == kind]:
            del self._downloads[key]  # this connection's own snapshots of the old plan
        try:
            self.on_changed(kind)
        except Exception as e:
            self._say(_ERROR, f"on_changed callback failed: {type(e).__name__}: {e}")

    def _say(self, severity: int, text: str) -> None:
        self.events.append((severity, text))
