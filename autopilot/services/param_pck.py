"""ArduPilot's packed parameter file, @PARAM/param.pck, as AP_Filesystem_Param serves it.

The format (libraries/AP_Filesystem/README.md): a little-endian header of three uint16 (magic
0x671b, or 0x671c when defaults are included; the number of parameters in the file; the total the
vehicle has), then one block per parameter: a byte of type (low nibble: AP_Param's INT8 1, INT16 2,
INT32 3, FLOAT 4) and flags (high nibble, bit 0: a default follows the value), a byte of
common_len (low nibble: name bytes shared with the previous name) and name_len - 1 (high nibble),
the rest of the name, the value, and the default if flagged. The value takes its type's bytes
(1, 2, 4, 4). Zero bytes before a block are padding: a value of two or more bytes never crosses a
read-size boundary, so re-reading a lost block cannot corrupt one. Hence the file depends on the
read size, and a handle serves one read size only (a read of another size fails with EINVAL, as
ArduPilot's).

The query string (`?start=N&count=C&withdefaults=1`) is parsed as AP_Filesystem_Param::open does:
a start or count of 65535 or more, or withdefaults above 1, fails the open (EINVAL); anything
else it does not know is skipped. With defaults, only parameters whose value differs from the
default carry it (ArduPilot's `add_default`).

Each parameter carries its AP_Param type from the table (`params.ParamDef.type`, as ArduPlane
declares it), the same type PARAM_VALUE reports.
"""
from __future__ import annotations

import errno
import struct
from dataclasses import dataclass

from uavlink.param_types import float32

from ..params import TABLE, TYPE_BYTES, ParamDef, Params

PARAM_DIR = "@PARAM"
FILE_NAME = "param.pck"
MAGIC = 0x671B
MAGIC_WITH_DEFAULTS = 0x671C
FLAG_DEFAULT = 1
HEADER = struct.Struct("<HHH")
BYTES_PER_PARAM_ESTIMATE = 12  # AP_Filesystem_Param::stat's size estimate, per parameter


class FileError(OSError):
    """An AP_Filesystem failure, with its errno (ENOENT, EINVAL, EROFS ...)."""

    def __init__(self, code: int) -> None:
        super().__init__(code, errno.errorcode.get(code, str(code)))


@dataclass(frozen=True)
class Query:
    start: int = 0
    count: int = 0          # 0: all from start
    with_defaults: bool = False


def is_param_file(name: str) -> bool:
    """AP_Filesystem_Param::check_file_name: `param.pck`, then the end or a query."""
    return name.startswith(FILE_NAME) and name[len(FILE_NAME):len(FILE_NAME) + 1] in ("", "?")


def _number(text: str) -> int:
    """strtoul: the leading decimal digits, 0 if none."""
    digits = ""
    for c in text:
        if not c.isdigit():
            break
        digits += c
    return int(digits) if digits else 0


def parse_query(name: str) -> Query:
    """The query of a param.pck name, as AP_Filesystem_Param::open reads it; EINVAL if refused."""
    start, count, with_defaults = 0, 0, False
    i = name.find("?")
    while 0 <= i < len(name):
        i += 1
        rest = name[i:]
        key = next((k for k in ("start=", "count=", "withdefaults=") if rest.startswith(k)), None)
        if key is None:
            continue  # not a key here: look from the next character
        value = _number(rest[len(key):])
        if (key != "withdefaults=" and value >= 0xFFFF) or (key == "withdefaults=" and value > 1):
            raise FileError(errno.EINVAL)
        if key == "start=":
            start = value
        elif key == "count=":
            count = value
        else:
            with_defaults = value == 1
        i = name.find("&", i + len(key))
    return Query(start, count, with_defaults)


def estimated_size() -> int:
    return len(TABLE) * BYTES_PER_PARAM_ESTIMATE


_STRUCT = {1: "<b", 2: "<h", 3: "<i", 4: "<f"}  # AP_Param type code -> its little-endian value


def _encode(p: ParamDef, value: float) -> bytes:
    return struct.pack(_STRUCT[p.type], int(round(value)) if p.integer else value)


def _differs_from_default(p: ParamDef, value: float) -> bool:
    if p.integer:
        return int(round(value)) != int(round(p.default))
    return abs(float32(value) - float32(p.default)) > 1.1920929e-07  # (ArduPilot compares floats)


def _common_prefix(name: str, previous: str) -> int:
    n = 0
    while n < len(name) and n < len(previous) and name[n] == previous[n]:
        n += 1
    return n


def _block(p: ParamDef, value: float, previous: str, with_defaults: bool) -> bytes:
    common = _common_prefix(p.name, previous)
    if common == len(p.name):  # the whole name is the previous one's start: send one character
        common -= 1
    rest = p.name[common:].encode("ascii")
    add_default = with_defaults and _differs_from_default(p, value)
    head = bytes([p.type | ((FLAG_DEFAULT if add_default else 0) << 4), common | ((len(rest) - 1) << 4)])
    return head + rest + _encode(p, value) + (_encode(p, p.default) if add_default else b"")


def pack(params: Params, query: Query, read_size: int) -> bytes:
    """The whole file for reads of `read_size` bytes."""
    total = len(TABLE)
    if total <= query.start:
        raise FileError(errno.EINVAL)
    chosen = TABLE[query.start:]
    if query.count:
        chosen = chosen[:query.count]
    out = bytearray(HEADER.pack(MAGIC_WITH_DEFAULTS if query.with_defaults else MAGIC, len(chosen), total))
    previous = ""
    for p in chosen:
        block = _block(p, params[p.name], previous, query.with_defaults)
        size = TYPE_BYTES[p.type]
        end_in_block = (len(out) + len(block)) % read_size
        if size > 1 and 0 < end_in_block < size:  # the value would straddle a read boundary: pad before
            out += bytes(size - end_in_block)
        out += block
        previous = p.name
    return bytes(out)


class ParamFile:
    """An open handle on param.pck: one read size, the file packed at the first read (so a
    download is one consistent snapshot of the values)."""

    def __init__(self, params: Params, name: str) -> None:
        self.params = params
        self.query = parse_query(name)
        self.read_size = 0
        self._data: bytes | None = None

    def read(self, offset: int, count: int) -> bytes:
        if self.read_size == 0 and count > 0:
            self.read_size = count
        if self.read_size and count != self.read_size:
            raise FileError(errno.EINVAL)
        if count == 0:
            return b""
        if self._data is None:
            self._data = pack(self.params, self.query, self.read_size)
        return self._data[offset:offset + count]
