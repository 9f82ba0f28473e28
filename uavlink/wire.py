"""MAVLink 2 frames packed and parsed straight from pymavlink's generated message definitions.

pymavlink's own path costs most of a lockstep exchange: its parser walks a datagram frame by frame
through a byte-stream state machine, and its framing computes the checksum in three pieces. Here
the same definitions (each generated class's wire struct, field order, array lengths and CRC extra,
all from the MAVLink XML) pack and parse whole frames at once. Only the plain case is taken: an
unsigned MAVLink 2 frame of a known message without text fields. Anything else (signing, MAVLink 1,
an unknown id, a bad checksum, a truncated frame, a text field) returns None, and the caller
uses pymavlink itself, so every odd datagram gets pymavlink's answer exactly.
tests/test_wire.py checks every message of the dialect byte for byte against pymavlink.
"""
from __future__ import annotations

import operator
import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.generator import mavcrc

MAGIC_V2 = mavlink.PROTOCOL_MARKER_V2
HEADER_LEN = mavlink.HEADER_LEN_V2
_HEADER = struct.Struct("<BBBBBBBHB")  # magic, length, incompat, compat, seq, system, component, id low, id high
_CRC = struct.Struct("<H")


def _crc16(data: bytes) -> int:
    return mavcrc.x25crc(data).crc


if mavcrc.mcrf4xx is not None:  # pymavlink's own choice of the C checksum (fastcrc) when installed
    def _crc16(data: bytes) -> int:  # noqa: F811
        return mavcrc.mcrf4xx(data, 0xFFFF)


class Layout:
    """One message's wire layout, read off its pymavlink class."""
    __slots__ = ("cls", "msgid", "crc_extra", "payload", "size", "_get", "_arrays", "_fields", "_plain")

    def __init__(self, cls) -> None:
        self.cls = cls
        self.msgid = cls.id
        self.crc_extra = bytes([cls.crc_extra])
        self.payload = cls.unpacker  # the struct in wire order (fields sorted by size, arrays flat)
        self.size = cls.unpacker.size
        n = len(cls.fieldnames)
        wire = sorted(range(n), key=lambda i: cls.orders[i])  # declared index of each wire slot
        self._get = operator.attrgetter(*[cls.fieldnames[i] for i in wire])
        # (wire slot, length) of each array field, for flattening; (start, length) of each declared
        # field in the unpacked tuple, for regrouping.
        self._arrays = tuple((w, cls.lengths[w]) for w in range(n) if cls.lengths[w] > 1)
        starts = [sum(cls.lengths[:cls.orders[i]]) for i in range(n)]
        self._fields = tuple((starts[i], cls.lengths[cls.orders[i]]) for i in range(n))
        self._plain = None if self._arrays else operator.itemgetter(*starts)  # no arrays: a reorder

    def values(self, msg) -> tuple:
        """The message's field values in wire order, arrays flattened."""
        vals = self._get(msg)
        if len(self._fields) == 1:
            vals = (vals,)
        if not self._arrays:
            return vals
        flat: list = []
        last = 0
        for w, length in self._arrays:
            flat += vals[last:w]
            flat += vals[w][:length]
            last = w + 1
        flat += vals[last:]
        return flat

    def fields(self, unpacked: tuple) -> list:
        """The unpacked wire tuple as the constructor's arguments, in declared order."""
        if self._plain is not None and len(self._fields) > 1:
            return self._plain(unpacked)
        return [unpacked[s] if length == 1 else list(unpacked[s:s + length]) for s, length in self._fields]


def _numeric(cls) -> bool:
    return "char" not in cls.fieldtypes  # text fields pack from a hidden raw copy: pymavlink's job


LAYOUTS: dict[int, Layout] = {i: Layout(c) for i, c in mavlink.mavlink_map.items() if _numeric(c)}


def _fill_header(h, incompat: int, compat: int, mlen: int, seq: int, system: int, component: int) -> None:
    """What pymavlink would put in a new MAVLink_header, in the message's own (its id stays)."""
    h.incompat_flags, h.compat_flags, h.mlen, h.seq, h.srcSystem, h.srcComponent = (
        incompat, compat, mlen, seq, system, component)


def pack(mav, msg) -> bytes | None:
    """The frame mav.send would write for msg (with mav's sequence number, not advanced), or None
    where pymavlink must do it (signing, a text field)."""
    msgid = msg._header.msgId  # (not msg.id: RAW_IMU, HIL_SENSOR and others have a field of that name)
    layout = LAYOUTS.get(msgid)
    if layout is None or mav.signing.sign_outgoing:
        return None
    full = layout.payload.pack(*layout.values(msg))
    payload = full.rstrip(b"\x00") or full[:1]  # MAVLink 2 drops trailing zeros, keeping one byte
    plen = len(payload)
    header = _HEADER.pack(MAGIC_V2, plen, 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                          msgid & 0xFFFF, msgid >> 16)
    crc = _crc16(header[1:] + payload + layout.crc_extra)
    frame = header + payload + _CRC.pack(crc)
    # What pymavlink's pack leaves on the message, for anyone who reads it back (get_msgbuf, get_seq).
    msg._payload = payload
    _fill_header(msg._header, 0, 0, plen, mav.seq, mav.srcSystem, mav.srcComponent)
    msg._msgbuf = frame
    msg._crc = crc
    return frame


def parse(mav, data: bytes) -> list | None:
    """The messages of a datagram of plain frames, as pymavlink would decode them, or None where
    pymavlink must parse it (anything not plain, anything wrong: its answer is the reference)."""
    if mav.signing.secret_key is not None:
        return None
    out = []
    i, n = 0, len(data)
    while i < n:
        if n - i < HEADER_LEN + 2 or data[i] != MAGIC_V2:
            return None
        magic, mlen, incompat, compat, seq, system, component, low, high = _HEADER.unpack_from(data, i)
        end = i + HEADER_LEN + mlen + 2
        msgid = low | high << 16
        layout = LAYOUTS.get(msgid)
        if incompat or end > n or layout is None:
            return None
        frame = data[i:end]
        crc = _CRC.unpack_from(frame, HEADER_LEN + mlen)[0]
        if _crc16(frame[1:HEADER_LEN + mlen] + layout.crc_extra) != crc:
            return None
        payload = frame[HEADER_LEN:HEADER_LEN + mlen]
        if mlen < layout.size:
            payload += bytes(layout.size - mlen)  # the trailing zeros the sender dropped
        m = layout.cls(*layout.fields(layout.payload.unpack_from(payload)))
        m._signed = False
        m._msgbuf = frame
        m._payload = frame[6:-2]  # (sic: pymavlink's decode slices from 6 in MAVLink 2 too)
        m._crc = crc
        _fill_header(m._header, incompat, compat, mlen, seq, system, component)  # the one its constructor made
        out.append(m)
        i = end
    mav.total_bytes_received += n
    mav.total_packets_received += len(out)
    return out
