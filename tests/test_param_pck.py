"""@PARAM/param.pck as ArduPilot packs it, checked with a decoder written here from the format
description in ArduPilot's libraries/AP_Filesystem/README.md (and AP_Filesystem_Param.cpp's
header comment for the defaults), not from the vehicle's code."""
import errno
import struct

import pytest

from autopilot.params import TABLE, Params
from autopilot.services import param_pck
from autopilot.services.param_pck import FileError, ParamFile, Query, pack, parse_query

SIZES = {1: 1, 2: 2, 3: 4, 4: 4}               # AP_Param type -> bytes
FORMATS = {1: "<b", 2: "<h", 3: "<i", 4: "<f"}


def decode_param_pck(data: bytes) -> tuple[int, int, dict[str, tuple[int, float, float | None]]]:
    """(num_params, total_params, {name: (type, value, default or None)}).

    Header: uint16 magic 0x671b (0x671c: with defaults), num_params, total_params, little-endian.
    Each parameter: a byte of type (low 4 bits) and flags (high 4; bit 0: a default follows), a
    byte of common_len (low 4: characters shared with the previous name) and name_len - 1 (high
    4), the name's other characters, the value, then the default if flagged. Zero bytes before a
    parameter are padding."""
    magic, num, total = struct.unpack_from("<HHH", data)
    assert magic in (0x671B, 0x671C), hex(magic)
    ofs, previous, out = 6, b"", {}
    while len(out) < num:
        if data[ofs] == 0:
            ofs += 1
            continue
        ptype, flags = data[ofs] & 0x0F, data[ofs] >> 4
        common, name_len = data[ofs + 1] & 0x0F, (data[ofs + 1] >> 4) + 1
        name = previous[:common] + data[ofs + 2:ofs + 2 + name_len]
        ofs += 2 + name_len
        (value,) = struct.unpack_from(FORMATS[ptype], data, ofs)
        ofs += SIZES[ptype]
        default = None
        if flags & 1:
            assert magic == 0x671C
            (default,) = struct.unpack_from(FORMATS[ptype], data, ofs)
            ofs += SIZES[ptype]
        out[name.decode("ascii")] = (ptype, value, default)
        previous = name
    assert not data[ofs:].strip(b"\0"), "bytes after the last parameter"
    return num, total, out


def f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def changed() -> Params:
    return Params({"WP_RADIUS": 35.5, "FS_LONG_ACTN": 2, "SYSID_MYGCS": 250, "SR0_EXTRA1": 4})


@pytest.mark.parametrize("read_size", [239, 110, 80, 7])
def test_every_parameter_with_its_value_and_type(read_size):
    p = changed()
    num, total, got = decode_param_pck(pack(p, Query(), read_size))
    assert num == total == len(TABLE) and list(got) == [d.name for d in TABLE]
    for d in TABLE:
        ptype, value, default = got[d.name]
        assert ptype == d.type, d.name  # AP_Param's code: INT8 1, INT16 2, INT32 3, FLOAT 4
        assert value == (int(p[d.name]) if d.integer else f32(p[d.name])), d.name
        assert default is None


def test_no_value_crosses_a_read_boundary():
    read_size = 7  # small, to make padding frequent
    data = pack(Params(), Query(), read_size)
    ofs, ends = 6, []
    _, _, got = decode_param_pck(data)
    assert data.count(0) > 0
    # walk again, recording where each value lies
    n = 0
    while n < len(got):
        if data[ofs] == 0:
            ofs += 1
            continue
        name_len = (data[ofs + 1] >> 4) + 1
        start = ofs + 2 + name_len
        size = SIZES[data[ofs] & 0x0F]
        ends.append((start, start + size))
        ofs, n = start + size, n + 1
    assert {b - a for a, b in ends} == {1, 2, 4}  # INT8, INT16, INT32 and FLOAT values all walked
    assert all(a // read_size == (b - 1) // read_size for a, b in ends)


def test_with_defaults_only_changed_parameters_carry_their_default():
    data = pack(changed(), Query(with_defaults=True), 239)
    assert struct.unpack_from("<H", data)[0] == 0x671C
    _, _, got = decode_param_pck(data)
    with_default = {name: d for name, (_, _, d) in got.items() if d is not None}
    assert with_default == {"WP_RADIUS": 20.0, "FS_LONG_ACTN": 1, "SYSID_MYGCS": 255, "SR0_EXTRA1": 1}


def test_start_and_count_select_a_range():
    num, total, got = decode_param_pck(pack(Params(), parse_query("param.pck?start=5&count=10"), 239))
    assert (num, total) == (10, len(TABLE)) and list(got) == [d.name for d in TABLE[5:15]]
    num, _, got = decode_param_pck(pack(Params(), parse_query("param.pck?start=5"), 239))
    assert num == len(TABLE) - 5


def test_names_share_their_common_start_with_the_previous_one():
    data = pack(Params(), Query(), 239)
    first = data[6:]
    assert first[1] & 0x0F == 0  # nothing in common with no previous name
    # PTCH_RATE_I after PTCH_RATE_P: a FLOAT, 10 characters in common, 1 sent ("I")
    assert bytes([4, 10 | (0 << 4)]) + b"I" in data
    assert len(data) < 6 + sum(2 + len(d.name) + 4 for d in TABLE) - 200


@pytest.mark.parametrize("name", ["param.pck?start=65535", "param.pck?count=70000", "param.pck?withdefaults=2"])
def test_query_values_arduPilot_refuses(name):
    with pytest.raises(FileError) as e:
        parse_query(name)
    assert e.value.errno == errno.EINVAL


def test_unknown_query_keys_are_skipped():
    assert parse_query("param.pck?foo=1&count=3&bar") == Query(0, 3, False)
    assert parse_query("param.pck?withdefaults=1") == Query(0, 0, True)


def test_start_beyond_the_parameters_fails_the_read():
    with pytest.raises(FileError):
        ParamFile(Params(), f"param.pck?start={len(TABLE)}").read(0, 80)


def test_a_handle_serves_one_read_size():
    f = ParamFile(Params(), "param.pck")
    assert len(f.read(0, 80)) == 80
    with pytest.raises(FileError) as e:
        f.read(80, 40)
    assert e.value.errno == errno.EINVAL
    assert f.read(80, 80)


def test_file_names():
    assert param_pck.is_param_file("param.pck") and param_pck.is_param_file("param.pck?x")
    assert not param_pck.is_param_file("param.pckx") and not param_pck.is_param_file("params.pck")
