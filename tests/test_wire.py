"""uavlink.wire against pymavlink, byte for byte: every message of the dialect it packs, with
random values and with the zeros MAVLink 2 trims; every frame it parses, field for field; and
every datagram it does not take (signed, MAVLink 1, corrupt, text) left to pymavlink."""
import inspect
import math
import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink import wire
from uavlink.datagrams import pack_frame, parse_datagram, reset_parser

_INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767),
               "uint16_t": (0, 65535), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
               "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}


def _value(rng: random.Random, ftype: str, zeros: bool):
    if zeros and rng.random() < 0.7:
        return 0
    if ftype in ("float", "double"):
        return rng.choice([rng.uniform(-1e6, 1e6), 0.0, -0.0, math.inf, 1.5e-30])
    lo, hi = _INT_RANGES[ftype]
    return rng.choice([lo, hi, rng.randint(lo, hi), 0])


def _random_message(cls, rng: random.Random, zeros: bool):
    args = []
    for i, ftype in enumerate(cls.fieldtypes):
        n = cls.array_lengths[cls.orders[i]]  # (array_lengths is in wire order, fieldtypes declared)
        args.append([_value(rng, ftype, zeros) for _ in range(n)] if n else _value(rng, ftype, zeros))
    return cls(*args)


def _links(seq: int, system: int = 7, component: int = 42):
    a = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    b = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    a.seq = b.seq = seq
    return a, b


def _same(x, y) -> bool:
    if isinstance(x, list):
        return len(x) == len(y) and all(_same(p, q) for p, q in zip(x, y))
    if isinstance(x, float) and math.isnan(x):
        return isinstance(y, float) and math.isnan(y)
    return x == y and type(x) is type(y)


def test_it_takes_every_message_of_the_dialect_without_a_text_field():
    text = [c for c in mavlink.mavlink_map.values() if "char" in c.fieldtypes]
    assert len(wire.LAYOUTS) + len(text) == len(mavlink.mavlink_map)
    for hot in ("HIL_STATE_QUATERNION", "HIL_SENSOR", "HIL_GPS", "HIL_ACTUATOR_CONTROLS", "BATTERY_STATUS",
                "GLOBAL_POSITION_INT", "ATTITUDE", "MISSION_ITEM_INT", "COMMAND_LONG"):
        assert getattr(mavlink, "MAVLINK_MSG_ID_" + hot) in wire.LAYOUTS


@pytest.mark.parametrize("zeros", [False, True], ids=["random", "mostly-zero"])
def test_every_message_packs_to_pymavlinks_bytes_and_parses_to_its_fields(zeros):
    rng = random.Random(1 if zeros else 0)
    for msgid, layout in sorted(wire.LAYOUTS.items()):
        for k in range(3):
            msg = _random_message(layout.cls, rng, zeros)
            ref_link, our_link = _links(seq=rng.randint(0, 255))
            expected = msg.pack(ref_link)
            ours = wire.pack(our_link, msg)
            assert ours == expected, f"{layout.cls.msgname} #{k}"
            parser = mavlink.MAVLink(None)
            parser.robust_parsing = True
            ref = parser.parse_buffer(expected)
            got = wire.parse(mavlink.MAVLink(None), ours)
            assert len(ref) == len(got) == 1
            r, g = ref[0], got[0]
            assert g.get_type() == r.get_type()
            for name in layout.cls.fieldnames:
                assert _same(getattr(g, name), getattr(r, name)), f"{layout.cls.msgname}.{name}"
            assert (g.get_seq(), g.get_srcSystem(), g.get_srcComponent(), g.get_msgbuf(), g.get_payload(),
                    g.get_crc()) == (r.get_seq(), r.get_srcSystem(), r.get_srcComponent(), r.get_msgbuf(),
                                     r.get_payload(), r.get_crc())


def test_a_datagram_of_several_frames_parses_as_pymavlink_parses_it():
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=25)
    msgs = [mavlink.MAVLink_hil_state_quaternion_message(123456, [1.0, 0.0, 0.0, 0.0], *range(14)),
            mavlink.MAVLink_hil_sensor_message(*range(14), fields_updated=0x1FFF),
            mavlink.MAVLink_battery_status_message(0, 1, 2, 300, [12000] + [65535] * 9, 150, 42, -1, 80)]
    datagram = b"".join(pack_frame(sender, m) for m in msgs)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    ref = parser.parse_buffer(datagram)
    got = wire.parse(mavlink.MAVLink(None), datagram)
    assert [m.to_dict() for m in got] == [m.to_dict() for m in ref]
    assert [m.get_seq() for m in got] == [0, 1, 2]


def test_text_messages_and_signed_links_are_left_to_pymavlink_with_the_same_result():
    a, b = _links(seq=9)
    text = mavlink.MAVLink_statustext_message(4, b"hello", 0, 0)
    assert wire.pack(a, text) is None
    assert pack_frame(a, text) == text.pack(b) and a.seq == 10
    assert wire.parse(mavlink.MAVLink(None), text.pack(b)) is None
    signed = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    signed.signing.secret_key = bytes(32)
    signed.signing.sign_outgoing = True
    assert wire.pack(signed, mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)) is None
    assert wire.parse(signed, b"") is None


def _corruptions(frame: bytes):
    yield "truncated", frame[:-1]
    yield "bad crc", frame[:-1] + bytes([frame[-1] ^ 0xFF])
    yield "bad magic", b"\x00" + frame[1:]
    yield "garbage after", frame + b"\xfd\x01"
    flipped = bytearray(frame)
    flipped[12] ^= 0x10
    yield "payload bit", bytes(flipped)
    unknown = bytearray(frame)
    unknown[7:10] = (0xFFFFFF).to_bytes(3, "little")
    yield "unknown id", bytes(unknown)
    v1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    yield "mavlink 1", mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3).pack(v1, force_mavlink1=True)


def test_a_datagram_it_does_not_take_gets_pymavlinks_answer_and_counts():
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = pack_frame(sender, mavlink.MAVLink_attitude_message(1000, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    for what, data in _corruptions(frame):
        assert wire.parse(mavlink.MAVLink(None), data) is None, what
        link = mavlink.MAVLink(None)
        link.robust_parsing = True
        ref = mavlink.MAVLink(None)
        ref.robust_parsing = True
        reset_parser(ref)
        msgs = ref.parse_buffer(data) or []
        expected = ([m.get_type() for m in msgs if m.get_type() != "BAD_DATA"],
                    sum(m.get_type() == "BAD_DATA" for m in msgs))
        got, bad = parse_datagram(link, data)
        assert ([m.get_type() for m in got], bad) == expected, what


def test_a_flight_is_the_same_bit_for_bit_with_pymavlinks_codec(monkeypatch):
    """The bench mission in lockstep, once through uavlink.wire and once with it taking nothing
    (every frame packed and parsed by pymavlink): the same flight, sample for sample."""
    from harness.inprocess import fly
    from harness.plan import square
    from sitl.simulator import DEFAULT_HOME
    items = square(DEFAULT_HOME, laps=2, land=False)
    ours = fly(items, seed=3, wind=(5.0, 250.0, 5.0), max_s=40.0)
    with monkeypatch.context() as m:
        m.setattr(wire, "LAYOUTS", {})
        reference = fly(items, seed=3, wind=(5.0, 250.0, 5.0), max_s=40.0)
    assert len(ours.lockstep.log) == len(reference.lockstep.log) > 1900
    assert ours.lockstep.log == reference.lockstep.log
    assert list(ours.sim.x) == list(reference.sim.x)


@pytest.mark.parametrize("zeros", [False, True], ids=["random", "mostly-zero"])
def test_every_messages_encoder_writes_pack_frames_bytes_and_sequence(zeros):
    """wire.encoder(cls)(mav, *args) against pack_frame(mav, cls(*args)) for every message of the
    dialect (text ones and a signing link go through pymavlink), the defaults of extension
    fields included."""
    rng = random.Random(3 if zeros else 2)
    for cls in mavlink.mavlink_map.values():
        encode = wire.encoder(cls)
        for k in range(3):
            args = [b"abc" if t == "char" else (
                [_value(rng, t, zeros) for _ in range(cls.array_lengths[cls.orders[i]])]
                if cls.array_lengths[cls.orders[i]] else _value(rng, t, zeros)) for i, t in enumerate(cls.fieldtypes)]
            ref_link, our_link = _links(seq=rng.randint(0, 255))
            expected = pack_frame(ref_link, cls(*args))
            assert encode(our_link, *args) == expected, f"{cls.msgname} #{k}"
            assert our_link.seq == ref_link.seq
        required = [p for p in inspect.signature(cls.__init__).parameters.values()
                    if p.default is p.empty][1:]
        if len(required) < len(cls.fieldnames):   # extension fields left to their defaults
            args = args[:len(required)]
            ref_link, our_link = _links(seq=5)
            assert encode(our_link, *args) == pack_frame(ref_link, cls(*args)), cls.msgname
    signed, ref = _links(seq=9)
    for link in (signed, ref):
        link.signing.secret_key = bytes(32)
        link.signing.sign_outgoing = True
        link.signing.timestamp = 1
    hb = (1, 3, 0, 0, 4, 3)
    assert wire.encoder(mavlink.MAVLink_heartbeat_message)(signed, *hb) == pack_frame(ref, mavlink.MAVLink_heartbeat_message(*hb))
