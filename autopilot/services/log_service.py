"""Onboard log download over MAVLink's LOG_* messages, as ArduPilot's AP_Logger serves it
(AP_Logger_MAVLinkLogTransfer.cpp), sans I/O.

One transfer at a time for the whole vehicle (the logger is one), on the link that asked:
- While armed every request is ignored; the first says "Disarm for log download" (ERROR).
- LOG_REQUEST_LIST(start, end): one LOG_ENTRY(id, num_logs, last_log_num, time_utc, size) per
  log from max(start, 1) to min(end, num_logs); with no logs one LOG_ENTRY with id 0 and num_logs
  0. Ids are list entries, 1 the oldest log (LogStore.log_number).
- LOG_REQUEST_DATA(id, ofs, count): LOG_DATA(ofs, id, count, data) of up to 90 bytes each (the
  data padded with zeros), until `count` bytes are sent or the log ends; the last one has fewer
  than 90 bytes (0 when the request starts at or after the end). An id outside 1..num_logs ends
  any transfer and is not answered.
- LOG_REQUEST_END ends the transfer; LOG_ERASE removes every log (no answer).
- A request while another link's transfer runs is refused with "Log download in progress"
  (a repeated LOG_REQUEST_DATA on the same link, MAVProxy filling gaps, is dropped silently).
Entries and data go out in bursts, BURST messages per call of `poll` (ArduPilot SITL's 40 per
loop), so a download does not starve the telemetry sent between bursts.
"""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..log_store import LogStore

DATA_LEN = 90   # LOG_DATA's data field
BURST = 40      # LOG_DATA per loop in ArduPilot SITL ("assume USB speeds")
OWNED = ("LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END", "LOG_ERASE")
DISARM_TEXT = "Disarm for log download"
IN_PROGRESS_TEXT = "Log download in progress"


def _text(severity: int, text: str):
    return mavlink.MAVLink_statustext_message(severity, text.encode())


class LogTransfer:
    """The vehicle's one log transfer. `handle(msg, link, armed)` and `poll(link, armed)` return
    the messages for `link` (any hashable naming the session)."""

    def __init__(self, store: LogStore) -> None:
        self.store = store
        self.link = None            # the link a transfer runs on
        self.activity = None        # None, "listing" or "sending"
        self._warned_armed = False
        self._num_logs = 0
        self._next = self._last = 0         # list entries still to send
        self._log_id = 0                    # the log being sent
        self._size = self._offset = self._remaining = 0
        self._chunk, self._chunk_at = b"", 0  # this burst's bytes of the log, and where they start

    # --- requests ---
    def handle(self, msg, link, armed: bool) -> list:
        if armed:
            if not self._warned_armed:
                self._warned_armed = True
                return [_text(mavlink.MAV_SEVERITY_ERROR, DISARM_TEXT)]
            return []
        self._warned_armed = False
        kind = msg.get_type()
        if kind == "LOG_REQUEST_LIST":
            return self._request_list(msg, link)
        if kind == "LOG_REQUEST_DATA":
            return self._request_data(msg, link)
        if kind == "LOG_ERASE":
            self.end()
            self.store.erase_all()
            return []
        if kind == "LOG_REQUEST_END":
            self.end()
        return []

    def _request_list(self, msg, link) -> list:
        if self.link is not None:
            return [_text(mavlink.MAV_SEVERITY_INFO, IN_PROGRESS_TEXT)]
        self._num_logs = self.store.num_logs()
        if self._num_logs == 0:
            self._next = self._last = 0
        else:
            self._next = max(1, msg.start)
            self._last = min(msg.end, self._num_logs)
            if self._next > self._last:  # nothing in that range
                return []
        self.activity, self.link = "listing", link
        return self.poll(link, False)

    def _request_data(self, msg, link) -> list:
        if self.link is not None:
            return [] if self.link == link else [_text(mavlink.MAV_SEVERITY_INFO, IN_PROGRESS_TEXT)]
        if self.activity != "sending" or self._log_id != msg.id:
            if not 1 <= msg.id <= self.store.num_logs():
                self.end()
                return []
            self._log_id = msg.id
            self._size, _ = self.store.info(msg.id)
        self._offset = msg.ofs
        self._remaining = min(max(0, self._size - msg.ofs), msg.count)
        self.activity, self.link = "sending", link
        return self.poll(link, False)

    def end(self) -> None:
        self.activity, self.link = None, None

    # --- the bursts ---
    def poll(self, link, armed: bool) -> list:
        """What is due on `link` now: up to BURST entries or data chunks (nothing while armed)."""
        if self.link is None or self.link != link or armed:
            return []
        out = []
        if self.activity == "sending":  # one read for the burst
            n = min(self._remaining, BURST * DATA_LEN)
            self._chunk = self.store.read(self._log_id, self._offset, n) if n else b""
            self._chunk_at = self._offset
        for _ in range(BURST):
            if self.activity == "listing":
                out.append(self._entry())
            elif self.activity == "sending":
                out.append(self._data())
            else:
                break
        return out

    def _entry(self):
        entry = self._next
        size, time_utc = self.store.info(entry) if entry else (0, 0)
        msg = mavlink.MAVLink_log_entry_message(entry, self._num_logs, self._last, time_utc, size)
        if entry >= self._last:
            self.end()
        else:
            self._next += 1
        return msg

    def _data(self):
        n = min(self._remaining, DATA_LEN)
        at = self._offset - self._chunk_at
        data = self._chunk[at:at + n]
        msg = mavlink.MAVLink_log_data_message(self._log_id, self._offset, len(data),
                                               list(data.ljust(DATA_LEN, b"\0")))
        self._offset += len(data)
        self._remaining -= len(data)
        if len(data) < DATA_LEN or self._remaining == 0:
            self.end()
        return msg
