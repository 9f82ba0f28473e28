"""A datagram is a whole set of frames: parse it on its own."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from . import wire


def reset_parser(mav) -> None:
    """Forget a partial frame: a truncated or lying frame in one datagram must not swallow the
    good frames of the next (pymavlink's parser is built for a byte stream)."""
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavlink.HEADER_LEN_V1 + 2
    mav.have_prefix_error = False


def pack_frame(mav, msg) -> bytes:
    """One frame as MAVLink.send would write it: packed by pymavlink, then the link's sequence
    number advanced. pymavlink's pack() alone leaves the sequence where it is, and a stream whose
    every frame carries the same number reads as 99 % loss to mavutil, MAVProxy and QGC. The
    plain frames come from uavlink.wire (the same bytes, a fraction of the time)."""
    frame = wire.pack(mav, msg) or msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return frame


def parse_datagram(mav, data: bytes, stream: bool = False) -> tuple[list, int]:
    """The messages of one datagram and how many of its frames were bad. The one catch-all of a
    link's edge: pymavlink raises on some corrupt input even when robust, and then the datagram
    counts as one bad frame; frames it returns as BAD_DATA are counted and left out. `stream`:
    the bytes are a TCP read, whose partial last frame the next read completes. A datagram of
    plain frames is parsed by uavlink.wire, with the same result."""
    if not stream:
        fast = wire.parse(mav, data)
        if fast is not None:
            return fast, 0
        reset_parser(mav)
    try:
        msgs = mav.parse_buffer(data) or []
    except Exception:
        return [], 1
    good = [m for m in msgs if m.get_type() != "BAD_DATA"]
    return good, len(msgs) - len(good)
