"""DataFlash binary logs (.BIN) as ArduPilot's AP_Logger writes them, pure.

A log is a stream of messages, each `0xA3 0x95 TYPE` and then the packed fields of that type,
little-endian, no padding. The log describes itself: FMT (type 128) messages declare every type's
length, name (4 chars), format (16 format characters) and column names (64 chars), so a reader
(pymavlink's DFReader, MAVExplorer, mavlogdump.py, Mission Planner) needs no table of its own.
The type numbers are this log's own; a reader takes them from the FMT messages.

The format characters and what they store (AP_Logger/LogStructure.h): b B h H i I f d q Q as C's
int8 .. uint64 and float/double; n N Z are char[4], char[16], char[64]; c C are int16/uint16 of
the value times 100, e E int32/uint32 of the value times 100; L is a latitude or longitude times
1e7 in an int32; M a flight mode number in a uint8. `Format.pack` takes the values in the units
a reader shows (degrees for c/C/L, metres for e) and does the scaling.

Units (LogStructure.h's UNIT, MULT and FMTU): a type may declare, column by column, a unit
character and a multiplier character; the log then carries the UNIT messages (character -> unit
name), the MULT messages (character -> multiplier) and, per type, an FMTU with its two strings,
so log viewers label their axes. ArduPilot's rule: the multiplier is of the raw stored value (a
`c` column of centidegrees says `B`, 1e-2, whatever the format character implies).

`DataFlashWriter` takes the time of each message as an argument (no clock of its own) and writes
to the file object it is given in chunks (CHUNK_BYTES, as AP_Logger_File writes its buffer out in
chunks), so the flight loop pays for a bytearray append, not a system call, per message.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import BinaryIO

HEAD = b"\xa3\x95"
FMT_TYPE = 128                      # LOG_FORMAT_MSG: must remain 128

# LogStructure.h's log_Units and log_Multipliers: the characters FMTU may use
UNITS: dict[str, str] = {
    "-": "", "?": "UNKNOWN", "A": "A", "a": "Ah", "d": "deg", "b": "B", "k": "deg/s", "D": "deglatitude",
    "e": "deg/s/s", "E": "rad/s", "G": "Gauss", "h": "degheading", "i": "A.s", "J": "W.s", "l": "l",
    "L": "rad/s/s", "m": "m", "n": "m/s", "o": "m/s/s", "O": "degC", "%": "%", "S": "satellites",
    "s": "s", "q": "rpm", "r": "rad", "U": "deglongitude", "u": "ppm", "v": "V", "P": "Pa", "w": "Ohm",
    "W": "Watt", "X": "W.h", "y": "l/s", "Y": "us", "z": "Hz", "#": "instance",
}
MULTIPLIERS: dict[str, float] = {
    "-": 0, "?": 1, "2": 1e2, "1": 1e1, "0": 1e0, "A": 1e-1, "B": 1e-2, "C": 1e-3, "D": 1e-4,
    "E": 1e-5, "F": 1e-6, "G": 1e-7, "I": 1e-9, "!": 3.6, "/": 3600,
}
CHUNK_BYTES = 16 * 1024             # written to the file once this much is buffered

# format character -> (struct code, scale applied before packing; None: bytes or passed as is)
FORMAT_CHARS: dict[str, tuple[str, float | None]] = {
    "b": ("b", 1), "B": ("B", 1), "h": ("h", 1), "H": ("H", 1), "i": ("i", 1), "I": ("I", 1),
    "f": ("f", None), "d": ("d", None), "q": ("q", 1), "Q": ("Q", 1),
    "n": ("4s", None), "N": ("16s", None), "Z": ("64s", None),
    "c": ("h", 100), "C": ("H", 100), "e": ("i", 100), "E": ("I", 100),
    "L": ("i", 1e7), "M": ("B", 1),
}
_INT_RANGES = {"b": (-1 << 7, (1 << 7) - 1), "B": (0, 255), "h": (-1 << 15, (1 << 15) - 1), "H": (0, 65535),
               "i": (-1 << 31, (1 << 31) - 1), "I": (0, (1 << 32) - 1), "q": (-1 << 63, (1 << 63) - 1),
               "Q": (0, (1 << 64) - 1)}


def _to_int(value: float, scale: float, code: str) -> int:
    """Round a scaled value into its integer field (saturating, as a C cast of an in-range value;
    NaN, which an integer cannot hold, as 0)."""
    v = value * scale if scale != 1 else value
    if isinstance(v, float):
        if not math.isfinite(v):
            return 0
        v = int(round(v))
    lo, hi = _INT_RANGES[code]
    return lo if v < lo else hi if v > hi else v


def _text(value) -> bytes:
    """A text column: a str as ASCII (unknown characters as '?'), bytes as they are."""
    return value.encode("ascii", "replace") if isinstance(value, str) else value


@dataclass
class Format:
    """One message type: its number in this log, name, format characters and column names."""
    type: int
    name: str
    format: str
    columns: str
    units: str = ""        # a UNITS character per column, or "" (no FMTU for this type)
    multipliers: str = ""  # a MULTIPLIERS character per column, given with units
    _struct: struct.Struct = field(init=False, repr=False)
    _conv: tuple = field(init=False, repr=False)
    _pack: object = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        cols = self.columns.split(",")
        if len(self.name) > 4 or len(self.format) > 16 or len(self.columns) > 64:
            raise ValueError(f"{self.name}: name, format or columns too long for FMT")
        if len(cols) != len(self.format):
            raise ValueError(f"{self.name}: {len(self.format)} format characters, {len(cols)} columns")
        try:
            codes = [FORMAT_CHARS[c] for c in self.format]
        except KeyError as e:
            raise ValueError(f"{self.name}: unknown format character {e}") from None
        if self.units or self.multipliers:
            if not len(self.units) == len(self.multipliers) == len(self.format):
                raise ValueError(f"{self.name}: units and multipliers need a character per column")
            unknown = set(self.units) - UNITS.keys() | set(self.multipliers) - MULTIPLIERS.keys()
            if unknown:
                raise ValueError(f"{self.name}: unknown unit or multiplier {''.join(sorted(unknown))}")
        self._struct = struct.Struct("<3B" + "".join(code for code, _ in codes))
        self._conv = tuple((code, scale) for code, scale in codes)
        self._pack = self._packer()

    def _packer(self):
        """pack's work for this type written out as one function (generated, as namedtuple's
        methods are): a message is logged every step or two, and a loop over its columns
        costs more than the packing. Each column converted as `_column` says."""
        args = [f"v{i}" for i in range(len(self._conv))]
        exprs = []
        for a, (code, scale) in zip(args, self._conv):
            if scale is None:
                exprs.append(a if code in ("f", "d") else f"_text({a})")
            elif scale == 1:   # an int in range is packed as it is; anything else as _to_int makes it
                lo, hi = _INT_RANGES[code[-1]]
                exprs.append(f"({a} if {a}.__class__ is int and {lo} <= {a} <= {hi} else _to_int({a}, 1, {code[-1]!r}))")
            else:
                exprs.append(f"_to_int({a}, {scale!r}, {code[-1]!r})")
        scope = {"_s": self._struct.pack, "_to_int": _to_int, "_text": _text}
        exec(f"def pack({', '.join(args)}):\n    return _s(0xA3, 0x95, {self.type}, {', '.join(exprs)})\n", scope)
        return scope["pack"]

    @property
    def length(self) -> int:
        """The whole message's bytes, header included (FMT's Length)."""
        return self._struct.size

    def pack(self, values) -> bytes:
        if len(values) != len(self._conv):
            raise ValueError(f"{self.name}: {len(values)} values for {len(self._conv)} columns")
        return self._pack(*values)


FMT = Format(FMT_TYPE, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns", "-b---", "-----")
# the unit messages, as LOG_COMMON_STRUCTURES declares them
_UNIT_FORMATS = (("UNIT", "QbZ", "TimeUS,Id,Label", "s--", "F--"),
                 ("FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds", "s---", "F---"),
                 ("MULT", "Qbd", "TimeUS,Id,Mult", "s--", "F--"))


class DataFlashWriter:
    """Writes one log to `out` (a binary file object). `define` the types, `start()` (their FMT
    messages, FMT's own first, as ArduPilot's, then the units), then `write(name, time_s, *values)`
    for the messages whose first column is TimeUS, `write_raw(name, *values)` for the rest."""

    def __init__(self, out: BinaryIO, chunk_bytes: int = CHUNK_BYTES) -> None:
        self.out = out
        self.chunk_bytes = chunk_bytes
        self.formats: dict[str, Format] = {"FMT": FMT}
        self._buf = bytearray()
        self.bytes_written = 0       # to the file object so far
        self._next_type = 1
        for spec in _UNIT_FORMATS:
            self.define(*spec)

    def define(self, name: str, fmt: str, columns: str, units: str = "", multipliers: str = "",
               type: int | None = None) -> Format:
        if type is None:
            while self._next_type in {f.type for f in self.formats.values()}:
                self._next_type += 1
            type = self._next_type
        f = Format(type, name, fmt, columns, units, multipliers)
        self.formats[name] = f
        return f

    def start(self, time_s: float = 0.0) -> None:
        """The FMT messages of every defined type, so the log describes itself from its first
        bytes; then UNIT and MULT (their tables) before the FMTU of each type that has units, as a
        reader resolves an FMTU's characters when it meets it."""
        for f in self.formats.values():
            self._append(FMT.pack((f.type, f.length, f.name, f.format, f.columns)))
        for unit_id, label in UNITS.items():
            self.write("UNIT", time_s, ord(unit_id), label)
        for mult_id, mult in MULTIPLIERS.items():
            self.write("MULT", time_s, ord(mult_id), mult)
        for f in self.formats.values():
            if f.units:
                self.write("FMTU", time_s, f.type, f.units, f.multipliers)

    def write(self, name: str, time_s: float, *values) -> None:
        """A message at `time_s` (seconds since boot, as TimeUS microseconds)."""
        self._append(self.formats[name].pack((int(round(time_s * 1e6)),) + values))

    def write_raw(self, name: str, *values) -> None:
        self._append(self.formats[name].pack(values))

    @property
    def size(self) -> int:
        """The log's length so far, buffered bytes included."""
        return self.bytes_written + len(self._buf)

    def _append(self, data: bytes) -> None:
        self._buf += data
        if len(self._buf) >= self.chunk_bytes:
            self.flush()

    def flush(self) -> None:
        if self._buf:
            self.out.write(self._buf)
            self.bytes_written += len(self._buf)
            self._buf.clear()

    def close(self) -> None:
        self.flush()
        self.out.close()
