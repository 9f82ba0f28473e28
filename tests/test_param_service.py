"""The parameter microservice, vehicle side: list streaming, read, set and refusals."""
import math
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.params import BY_NAME, TABLE, ApType, Params
from autopilot.services.param_service import PARAM_CAPABILITIES, ParamService, from_wire_float

SYS, COMP = 1, 1
N = len(TABLE)
INT32, REAL32 = mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_REAL32
MAV_TYPES = {ApType.INT8: mavlink.MAV_PARAM_TYPE_INT8, ApType.INT16: mavlink.MAV_PARAM_TYPE_INT16,
             ApType.INT32: INT32, ApType.FLOAT: REAL32}


def service(burst=20):
    calls = []
    svc = ParamService(Params(), SYS, COMP, on_set=lambda n, v: calls.append((n, v)), burst=burst)
    return svc, calls


def req_list(ts=SYS, tc=COMP):
    return mavlink.MAVLink_param_request_list_message(ts, tc)


def req_read(name=b"", index=-1, ts=SYS, tc=COMP):
    return mavlink.MAVLink_param_request_read_message(ts, tc, name, index)


def pset(name, value, ptype=REAL32, ts=SYS, tc=COMP):
    if isinstance(name, str):
        name = name.encode()
    return mavlink.MAVLink_param_set_message(ts, tc, name, value, ptype)


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def drain(svc, now=0.0, limit=1000):
    out = []
    for k in range(limit):
        got = svc.poll(now + 0.02 * k)
        if not got and not svc.list_in_progress:
            break
        out.append(got)
    return out


def test_full_list_over_polls_every_parameter_once_and_burst_respected():
    svc, _ = service(burst=7)
    assert svc.handle(req_list(), 0.0) == []
    batches = drain(svc)
    assert all(len(b) <= 7 for b in batches)
    assert len(batches) == math.ceil(N / 7)
    msgs = [m for b in batches for m in b]
    assert [m.param_index for m in msgs] == list(range(N))
    assert {m.param_count for m in msgs} == {N}
    assert [m.param_id for m in msgs] == [p.name for p in TABLE]
    for m in msgs:
        assert m.get_type() == "PARAM_VALUE"
        assert m.param_value == BY_NAME[m.param_id].default
    assert svc.poll(10.0) == []  # done


def test_second_request_restarts_the_list():
    svc, _ = service(burst=5)
    svc.handle(req_list(), 0.0)
    first = svc.poll(0.0) + svc.poll(0.02)
    assert [m.param_index for m in first] == list(range(10))
    svc.handle(req_list(), 0.04)
    msgs = [m for b in drain(svc) for m in b]
    assert [m.param_index for m in msgs] == list(range(N))


def test_read_by_name_and_by_index():
    svc, _ = service()
    [m] = svc.handle(req_read(b"WP_RADIUS"), 0.0)
    assert (m.param_id, m.param_value, m.param_count) == ("WP_RADIUS", 20.0, N)
    assert m.param_index == [p.name for p in TABLE].index("WP_RADIUS")
    [m] = svc.handle(req_read(b"", 3), 0.0)
    assert (m.param_id, m.param_index) == (TABLE[3].name, 3)
    # the index wins over the name when it is not -1
    [m] = svc.handle(req_read(b"WP_RADIUS", 0), 0.0)
    assert m.param_id == TABLE[0].name


def test_read_unknown_name_or_index_answers_nothing_but_an_event():
    svc, _ = service()
    assert svc.handle(req_read(b"NO_SUCH_PARAM"), 0.0) == []
    assert svc.handle(req_read(b"wp_radius"), 0.0) == []  # case-sensitive
    assert svc.handle(req_read(b"", N), 0.0) == []
    assert svc.handle(req_read(b"", -5), 0.0) == []
    texts = [t for _, t in svc.events]
    assert "NO_SUCH_PARAM" in texts[0] and "unknown parameter" in texts[0]
    assert "wp_radius" in texts[1]
    assert str(N) in texts[2] and "-5" in texts[3]


def test_set_accepted():
    svc, calls = service()
    p = svc.params
    v0 = p.version
    [m] = svc.handle(pset("WP_RADIUS", 35.5), 0.0)
    assert p["WP_RADIUS"] == 35.5 and p.version == v0 + 1
    assert (m.param_id, m.param_value, m.param_type) == ("WP_RADIUS", 35.5, REAL32)
    assert calls == [("WP_RADIUS", 35.5)]
    assert svc.events == []
    # the same value again: answered, but nothing to persist
    [m] = svc.handle(pset("WP_RADIUS", 35.5), 0.1)
    assert m.param_value == 35.5 and calls == [("WP_RADIUS", 35.5)]


def test_set_float32_value_stored_as_typed():
    """0.1 travels as 0.100000001490116; the limit 0.1 must still be settable, and stored as 0.1."""
    svc, calls = service()
    # NAV_K_PATH max is 1: set a value whose float32 is above the decimal
    [m] = svc.handle(pset("NAV_K_PATH", f32(0.1)), 0.0)
    assert svc.params["NAV_K_PATH"] == 0.1 and calls == [("NAV_K_PATH", 0.1)]
    [m] = svc.handle(pset("NAV_K_PATH", f32(1.0)), 0.0)
    assert svc.params["NAV_K_PATH"] == 1.0
    assert from_wire_float(f32(0.06644)) == 0.06644
    assert from_wire_float(f32(2191.0)) == 2191.0


def test_int_params_typed_as_declared_with_c_cast_value():
    # ArduPilot's capability bit for its (C-cast) parameter encoding
    assert PARAM_CAPABILITIES == mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    svc, _ = service()
    svc.handle(req_list(), 0.0)
    msgs = {m.param_id: m for b in drain(svc) for m in b}
    for p in TABLE:
        assert msgs[p.name].param_type == MAV_TYPES[p.type], p.name
    assert msgs["SYSID_MYGCS"].param_value == 255.0  # C cast, not the int's bytes
    [m] = svc.handle(pset("FS_LONG_ACTN", 2.0, INT32), 0.0)  # the sender's type is not trusted
    assert (m.param_type, m.param_value) == (mavlink.MAV_PARAM_TYPE_INT8, 2.0) and svc.params["FS_LONG_ACTN"] == 2


def _refused(svc, calls, name, value, ptype=REAL32):
    old = svc.params[name]
    version = svc.params.version
    svc.events.clear()
    out = svc.handle(pset(name, value, ptype), 0.0)
    assert svc.params[name] == old and svc.params.version == version
    assert calls == []
    [(sev, text)] = svc.events
    assert sev == mavlink.MAV_SEVERITY_WARNING and name in text
    return out, text


def test_set_refused_out_of_range_nan_inf_non_integer():
    svc, calls = service()
    for name, value, ptype, why in (("WP_RADIUS", 9999.0, REAL32, "outside"),
                                    ("WP_RADIUS", -1.0, REAL32, "outside"),
                                    ("ALT_P", math.nan, REAL32, "finite"),
                                    ("ALT_P", math.inf, REAL32, "finite"),
                                    ("ALT_P", -math.inf, REAL32, "finite"),
                                    ("FS_LONG_ACTN", 1.5, INT32, "integer"),
                                    ("FS_LONG_ACTN", 1.5, REAL32, "integer")):
        out, text = _refused(svc, calls, name, value, ptype)
        [m] = out  # the old value is the answer
        assert (m.param_id, m.param_value) == (name, svc.params[name])
        assert why in text


def test_set_refused_unknown_name_answers_nothing():
    svc, calls = service()
    svc.events.clear()
    assert svc.handle(pset("NO_SUCH_PARAM", 1.0), 0.0) == []
    assert svc.handle(pset("wp_radius", 30.0), 0.0) == []
    assert svc.params["WP_RADIUS"] == 20.0 and calls == []
    assert "NO_SUCH_PARAM" in svc.events[0][1] and "unknown parameter" in svc.events[0][1]
    assert "wp_radius" in svc.events[1][1]


def test_only_messages_for_this_system_and_component():
    svc, calls = service()
    assert svc.handle(pset("WP_RADIUS", 30.0, ts=2), 0.0) == []
    assert svc.handle(pset("WP_RADIUS", 30.0, tc=190), 0.0) == []
    assert svc.handle(req_read(b"WP_RADIUS", ts=7), 0.0) == []
    svc.handle(req_list(ts=2), 0.0)
    assert svc.poll(0.0) == []
    assert svc.params["WP_RADIUS"] == 20.0 and calls == [] and svc.events == []
    # broadcast addresses are ours
    assert len(svc.handle(req_read(b"WP_RADIUS", ts=0, tc=0), 0.0)) == 1
    assert len(svc.handle(pset("WP_RADIUS", 30.0, ts=0, tc=COMP), 0.0)) == 1
    assert svc.params["WP_RADIUS"] == 30.0


def test_messages_not_owned_are_ignored():
    svc, _ = service()
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    assert svc.handle(hb, 0.0) == []
    assert svc.handle(object(), 0.0) == []  # not even a message: no exception
    assert svc.events  # ... but a trace of it


def test_through_real_pymavlink_pack_and_parse():
    """GCS packs, vehicle parses and answers, GCS parses the answer: names NUL padded, float32."""
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    veh = mavlink.MAVLink(None, srcSystem=SYS, srcComponent=COMP)
    svc, calls = service(burst=10)

    def to_vehicle(msg):
        [got] = veh.parse_buffer(msg.pack(gcs))
        return got

    def to_gcs(msgs):
        return [m2 for m in msgs for m2 in (gcs.parse_buffer(m.pack(veh)) or [])]

    got = to_vehicle(pset("NAV_K_PATH", 0.03))
    assert got.param_id == "NAV_K_PATH"  # pymavlink hands over str, padding stripped
    [ans] = to_gcs(svc.handle(got, 0.0))
    assert ans.param_id == "NAV_K_PATH" and ans.param_value == f32(0.03)
    assert svc.params["NAV_K_PATH"] == 0.03 and calls == [("NAV_K_PATH", 0.03)]

    # 16-character name: no NUL terminator on the wire
    name16 = next(p.name for p in TABLE if len(p.name) == 16)
    [ans] = to_gcs(svc.handle(to_vehicle(req_read(name16.encode())), 0.0))
    assert ans.param_id == name16

    svc.handle(to_vehicle(req_list()), 0.0)
    received = []
    while True:
        batch = svc.poll(0.0)
        if not batch:
            break
        received += to_gcs(batch)
    assert [m.param_index for m in received] == list(range(N))
    assert received[-1].param_count == N
    by_name = {m.param_id: m for m in received}
    assert by_name["NAV_K_PATH"].param_value == f32(0.03)
    # what the GCS caches, sent back unchanged, is no change at all
    calls.clear()
    for m in received:
        [ans] = svc.handle(to_vehicle(pset(m.param_id, m.param_value, m.param_type)), 0.0)
    assert calls == [] and svc.events == []


def test_bytes_and_str_names_normalised():
    svc, _ = service()
    m = pset("WP_RADIUS", 25.0)
    m.param_id = b"WP_RADIUS\x00\x00\x00\x00\x00\x00\x00"
    assert len(svc.handle(m, 0.0)) == 1 and svc.params["WP_RADIUS"] == 25.0
    m.param_id = "WP_RADIUS\x00junk"
    m.param_value = 26.0
    assert len(svc.handle(m, 0.0)) == 1 and svc.params["WP_RADIUS"] == 26.0
    m.param_id = b"\xff\xfeWP"
    assert svc.handle(m, 0.0) == []


def test_on_set_failure_does_not_break_the_protocol():
    def boom(n, v):
        raise OSError("disk full")
    svc = ParamService(Params(), SYS, COMP, on_set=boom)
    [m] = svc.handle(pset("WP_RADIUS", 30.0), 0.0)
    assert m.param_value == 30.0 and svc.params["WP_RADIUS"] == 30.0
    assert "disk full" in svc.events[-1][1]


NAMES = st.one_of(st.sampled_from([p.name for p in TABLE]),
                  st.binary(max_size=16), st.text(max_size=20))
VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(width=32), st.integers(-10**6, 10**6).map(float),
                   st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e39, -1e300]))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=NAMES, value=VALUES, ptype=st.integers(0, 255), index=st.integers(-2**15, 2**15 - 1))
def test_garbage_never_raises_and_never_stores_an_invalid_value(name, value, ptype, index):
    svc = ParamService(Params(), SYS, COMP)
    m = mavlink.MAVLink_param_set_message(SYS, COMP, b"X", value, ptype)
    m.param_id = name  # str or bytes, any length and content
    before = svc.params.as_dict()
    out = svc.handle(m, 0.0)
    r = mavlink.MAVLink_param_request_read_message(SYS, COMP, b"X", index)
    r.param_id = name
    out += svc.handle(r, 0.0)
    assert len(out) <= 2
    for msg in out:
        msg.pack(mavlink.MAVLink(None))  # every answer packs
    after = svc.params.as_dict()
    for n, v in after.items():
        if v != before[n]:
            p = BY_NAME[n]
            assert math.isfinite(v) and p.min <= v <= p.max
            assert not p.integer or v == int(v)
    assert all(sev in (mavlink.MAV_SEVERITY_WARNING,) for sev, _ in svc.events), svc.events


def test_a_float32_near_its_largest_is_read_without_overflow():
    # Found by the fuzz test: 3.4028231e38's shorter decimals round past float32's largest, which
    # struct cannot pack; the reading takes more digits instead of failing the PARAM_SET.
    import struct
    from autopilot.services.param_service import from_wire_float
    f = 3.4028231288542364e+38
    v = from_wire_float(f)
    assert struct.pack("<f", v) == struct.pack("<f", f)
