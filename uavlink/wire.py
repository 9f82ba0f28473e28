"""MAVLink 2 frames packed and parsed straight from pymavlink's generated message definitions.

pymavlink's own path costs most of a lockstep exchange: its parser walks a datagram frame by frame
through a byte-stream state machine, and its framing computes the checksum in three pieces. Here
the same definitions (each generated class's wire struct, field order, array lengths and CRC extra,
all from the MAVLink XML) pack and parse whole frames at once. Only the plain case is taken: an
unsigned MAVLink 2 frame of a known message without text fields. Anything else (signing, MAVLink 1,
an unknown id, a bad checksum, a truncated frame, a text field) returns None, and the caller
uses pymavlink itself, so every odd datagram gets pymavlink's answer exactly.
`encoder(cls)` packs a frame straight from the constructor's arguments, for the frames a link sends
every exchange step; decoding builds each message with one generated call. Both are generated
from the same classes, as pymavlink generates its own pack and decode.
tests/test_wire.py checks every message of the dialect byte for byte against pymavlink.
"""
from __future__ import annotations

import inspect
import keyword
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


def _framed(mav, layout: Layout, full: bytes) -> tuple[bytes, bytes, int]:
    """(frame, payload, checksum) of a packed payload, with mav's sequence number."""
    payload = full.rstrip(b"\x00") or full[:1]  # MAVLink 2 drops trailing zeros, keeping one byte
    msgid = layout.msgid
    header = _HEADER.pack(MAGIC_V2, len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                          msgid & 0xFFFF, msgid >> 16)
    crc = _crc16(header[1:] + payload + layout.crc_extra)
    return header + payload + _CRC.pack(crc), payload, crc


def pack(mav, msg) -> bytes | None:
    """The frame mav.send would write for msg (with mav's sequence number, not advanced), or None
    where pymavlink must do it (signing, a text field)."""
    layout = LAYOUTS.get(msg._header.msgId)  # (not msg.id: RAW_IMU, HIL_SENSOR and others have a field of that name)
    if layout is None or mav.signing.sign_outgoing:
        return None
    frame, payload, crc = _framed(mav, layout, layout.payload.pack(*layout.values(msg)))
    # What pymavlink's pack leaves on the message, for anyone who reads it back (get_msgbuf, get_seq).
    msg._payload = payload
    _fill_header(msg._header, 0, 0, len(payload), mav.seq, mav.srcSystem, mav.srcComponent)
    msg._msgbuf = frame
    msg._crc = crc
    return frame


def _frame(mav, layout: Layout, full: bytes) -> bytes:
    """The frame of a packed payload, with mav's sequence number, then advanced (as MAVLink.send)."""
    frame = _framed(mav, layout, full)[0]
    mav.seq = (mav.seq + 1) % 256
    return frame


def _is_name(name: str) -> bool:
    """A field name that can stand in generated source as itself (tests/test_security.py)."""
    return name.isidentifier() and not keyword.iskeyword(name) and not name.startswith("_")


def encoder(cls):
    """A function `encode(mav, *args, **kwargs)` that returns the frame pack_frame(mav, cls(*args,
    **kwargs)) would (uavlink.datagrams: mav's sequence number, then advanced), without making the
    message: the frames a link sends every exchange step, where building and filling a message
    object costs as much as packing it. Generated from pymavlink's class, as its own pack method
    is: the constructor's parameters and defaults, the payload struct and its wire order (arrays
    element by element). A text message, or a signing link, goes through the message and
    pymavlink."""
    from .datagrams import pack_frame
    layout = LAYOUTS.get(cls.id)
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    names = [p.name for p in params]
    if layout is None or names != list(cls.fieldnames) or not all(_is_name(n) for n in names):
        return lambda mav, *args, **kwargs: pack_frame(mav, cls(*args, **kwargs))
    wire = []
    for name, length in zip(cls.ordered_fieldnames, cls.lengths):
        wire += [name] if length == 1 else [f"{name}[{k}]" for k in range(length)]
    # (the helpers' names cannot be a field's: fields are lower_case words)
    source = (f"def encode(_mav_, {', '.join(names)}):\n"
              f"    if _mav_.signing.sign_outgoing:\n"
              f"        return _pack_frame_(_mav_, _cls_({', '.join(names)}))\n"
              f"    return _frame_(_mav_, _layout_, _pack_({', '.join(wire)}))\n")
    scope = {"_pack_frame_": pack_frame, "_cls_": cls, "_frame_": _frame, "_layout_": layout,
             "_pack_": layout.payload.pack}
    exec(source, scope)  # (as collections.namedtuple builds its methods)
    encode = scope["encode"]
    encode.__defaults__ = tuple(p.default for p in params if p.default is not inspect.Parameter.empty) or None
    encode.__name__ = encode.__qualname__ = f"encode_{cls.msgname.lower()}"
    return encode


def _decoder(layout: Layout):
    """A function of the payload struct's values in wire order (arrays flat) that returns the
    message as pymavlink's constructor makes it (declared order, arrays as lists): generated
    from the class's field order and lengths, as pymavlink generates its own decode."""
    cls = layout.cls
    if not layout._arrays and list(cls.orders) == sorted(cls.orders):
        return cls   # declared order is wire order: the values are the constructor's arguments
    slots = [f"v{k}" for k in range(sum(cls.lengths))]
    args = [slots[s] if length == 1 else f"[{', '.join(slots[s:s + length])}]" for s, length in layout._fields]
    scope = {"_cls_": cls}
    exec(f"def make({', '.join(slots)}):\n    return _cls_({', '.join(args)})\n", scope)
    return scope["make"]


DECODERS: dict[int, object] = {i: _decoder(layout) for i, layout in LAYOUTS.items()}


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
        if _crc16(frame[1:-2] + layout.crc_extra) != crc:
            return None
        if mlen < layout.size:   # the trailing zeros the sender dropped
            m = DECODERS[msgid](*layout.payload.unpack(frame[HEADER_LEN:-2] + bytes(layout.size - mlen)))
        else:
            m = DECODERS[msgid](*layout.payload.unpack_from(frame, HEADER_LEN))
        m._signed = False
        m._msgbuf = frame
        m._payload = frame[6:-2]  # (sic: pymavlink's decode slices from 6 in MAVLink 2 too)
        m._crc = crc
        h = m._header   # the one its constructor made
        h.incompat_flags, h.compat_flags, h.mlen, h.seq, h.srcSystem, h.srcComponent = (
            incompat, compat, mlen, seq, system, component)
        out.append(m)
        i = end
    mav.total_bytes_received += n
    mav.total_packets_received += len(out)
    return out
