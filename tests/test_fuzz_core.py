"""Seeded fuzz of the message-handling cores, no sockets: the ground-station session (every message
of the dialect, MAVLink 1 and 2, hostile field values, broken frames) while the aircraft flies in
lockstep, and the two ends of the HIL link. Well-formed input must be handled by validation, not
by the last-resort catch-alls, and must never put a non-finite number into what is stored or
flown. `tests/fuzz/atheris_gcs.py` runs the same core under a coverage-guided fuzzer."""
import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.hil import HilLink
from autopilot.mission import FENCE, MISSION, RALLY, validate_plan
from autopilot.params import BY_NAME
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.services.signing import Signing
from autopilot.vehicle import Autopilot
from harness.hostile import CATEGORIES, Hostile
from harness.lockstep import Lockstep
from harness.plan import square
from sitl.hil import SimLink
from sitl.simulator import DEFAULT_HOME, Simulator

CATCH_ALL = ("dropped:", "Mission protocol:", "parameter message dropped", "parameter list stopped",
             "callback failed", "cannot be sent")


def flying_vehicle(seed=1, key=None):
    sim = Simulator(seed=seed)
    ap = Autopilot()
    ls = Lockstep(sim, ap)
    ls.record = False
    ls.run(1.0)
    ap.plans.replace(MISSION, square(DEFAULT_HOME, laps=50, land=False))
    assert ap.set_mode(10)[0] and ap.arm()[0]
    ls.run(20.0)
    hub = VehicleHub(ap, 0.0, signing=Signing(key, 1.8e9, 0.0) if key else None)
    return ls, hub


def check_invariants(hub, where):
    ap = hub.ap
    for name, value in ap.params.items():
        d = BY_NAME[name]
        assert math.isfinite(value) and d.min <= value <= d.max, (where, name, value)
    if ap.home is not None:
        assert all(math.isfinite(v) for v in (ap.home.lat_deg, ap.home.lon_deg, ap.home.alt_m)), where
    for kind in (MISSION, FENCE, RALLY):
        assert validate_plan(ap.plans.get(kind), kind, ap.plans.max_items(kind)) == [], (where, kind)


def catch_all_texts(hub, session):
    texts = [t for _, _, t in hub.statustexts]
    for svc in (session.params_svc, session.mission_svc):
        texts += [t for _, t in svc.events]
    return [t for t in texts if any(c in t for c in CATCH_ALL)]


@pytest.mark.parametrize("seed", [1, 2])
def test_session_survives_every_message_with_hostile_fields_while_flying(seed):
    ls, hub = flying_vehicle(seed)
    session = GcsSession(hub, 0.0)
    h = Hostile(random.Random(seed))
    sent = dict.fromkeys(CATEGORIES + ("every_message_v1", "every_message_v2"), 0)
    batches = [("every_message_v2", f) for f in h.every_message(6, mavlink1=False)]
    batches += [("every_message_v1", f) for f in h.every_message(3, mavlink1=True)]
    for _ in range(6000):
        cat = h.rng.choice(CATEGORIES)
        f = h.sample(cat)
        if f is not None:
            batches.append((cat, f))
    h.rng.shuffle(batches)
    now = 0.0
    for i, (cat, frame) in enumerate(batches):
        now += 0.001
        session.receive(frame, now)
        sent[cat] += 1
        if i % 20 == 0:
            session.tick(now)
            ls.step()
            hub.collect()
            session.stream(ls.sim.time_s)  # telemetry must still pack, whatever state the input left
        if i % 500 == 0:
            check_invariants(hub, (cat, i))
            assert not catch_all_texts(hub, session), catch_all_texts(hub, session)[:3]
    check_invariants(hub, "end")
    assert not catch_all_texts(hub, session), catch_all_texts(hub, session)[:5]
    assert session.handler_errors == 0
    assert ls.ap_link.bad_frames == 0 and ls.sim_link.bad_frames == 0  # no NaN reached the servos
    print(f"seed {seed}: sent {sent}; session: {session.received} decoded, {session.bad_frames} malformed "
          f"dropped; mode {ls.ap.mode}, armed {ls.ap.armed}")
    assert session.bad_frames > 1000 and session.received > 2000


def test_signed_session_survives_the_same_and_refuses_every_write():
    ls, hub = flying_vehicle(3, key=b"k" * 32)
    session = GcsSession(hub, 0.0)
    h = Hostile(random.Random(3))
    params_before = dict(hub.params.items())
    plans_before = [hub.ap.plans.get(k) for k in (MISSION, FENCE, RALLY)]
    home_before, mode_before = hub.ap.home, hub.ap.mode
    for i, frame in enumerate(list(h.every_message(4, False)) + list(h.every_message(2, True))):
        session.receive(frame, i * 0.001)
        if i % 20 == 0:
            ls.step()
            session.stream(ls.sim.time_s)
    assert dict(hub.params.items()) == params_before
    assert [hub.ap.plans.get(k) for k in (MISSION, FENCE, RALLY)] == plans_before
    assert hub.ap.home == home_before and hub.ap.mode == mode_before and hub.ap.armed
    assert hub.signing.counts.refused > 500 and session.handler_errors == 0


def test_hil_link_ends_survive_hostile_frames():
    h = Hostile(random.Random(4))
    ls, hub = flying_vehicle(4)
    ap_link, sim_link = HilLink(Autopilot()), SimLink()
    hil_types = [mav.MAVLink_hil_state_quaternion_message, mav.MAVLink_hil_sensor_message,
                 mav.MAVLink_hil_gps_message, mav.MAVLink_battery_status_message,
                 mav.MAVLink_hil_actuator_controls_message, mav.MAVLink_statustext_message]
    for i in range(6000):
        f = h.frame(h.rng.choice(hil_types)) if i % 2 else h.sample(h.rng.choice(CATEGORIES))
        if f is None:
            continue
        ap_link.receive(f)
        for cmd in sim_link.receive(f):
            assert all(math.isfinite(v) for v in (cmd.surface1, cmd.surface2, cmd.throttle))
        b = ap_link.ap.battery
        assert all(math.isfinite(v) for v in (b.voltage, b.current, b.consumed_mah, b.remaining))
        if ap_link.ap.state is not None:
            s = ap_link.ap.state
            assert all(math.isfinite(v) for v in (*s.pos, *s.vel, s.roll, s.pitch, s.yaw, s.airspeed)), s
            act = ap_link.ap.step(ap_link._t())
            assert all(math.isfinite(v) for v in (act.servo1, act.servo2, act.throttle)), act
    assert ap_link.bad_frames > 100 and sim_link.bad_frames > 100


_SHARED: dict = {}  # one flying vehicle for all the examples (flying one takes a second)
FINITE_OR_NOT = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                          st.sampled_from([math.nan, math.inf, -math.inf]))


# The parameters whose non-finite value a refusal must name, where not all: ARM_DISARM's param2
# is only compared with the force code (an inf is no force: a disarm in flight is then refused for
# the state, silently, as ArduPlane refuses it); DO_CHANGE_SPEED judges its type and speed (a NaN
# throttle is ignored, as ArduPlane ignores one outside 0-100).
_READS = {mav.MAV_CMD_COMPONENT_ARM_DISARM: (0,), mav.MAV_CMD_DO_CHANGE_SPEED: (0, 1)}


@settings(max_examples=150, deadline=None)
@given(cmd=st.sampled_from([mav.MAV_CMD_DO_REPOSITION, mav.MAV_CMD_DO_SET_HOME, mav.MAV_CMD_NAV_TAKEOFF,
                            mav.MAV_CMD_DO_CHANGE_SPEED, mav.MAV_CMD_SET_MESSAGE_INTERVAL,
                            mav.MAV_CMD_MISSION_START, mav.MAV_CMD_COMPONENT_ARM_DISARM, "guided"]),
       params=st.lists(FINITE_OR_NOT, min_size=7, max_size=7), as_int=st.booleans())
def test_non_finite_command_parameters_are_refused_or_harmless(cmd, params, as_int):
    """A command with NaN or inf parameters is refused with a reason (STATUSTEXT before the ack),
    or, accepted, leaves every stored value finite; a refused one changes nothing stored."""
    _vehicle = _SHARED
    if "hub" not in _vehicle:
        _vehicle["ls"], _vehicle["hub"] = flying_vehicle(5)
    ls, hub = _vehicle["ls"], _vehicle["hub"]
    s = GcsSession(hub, 0.0)
    client = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    p = list(params)
    if cmd == "guided":  # ArduPilot's guided "fly to": a MISSION_ITEM with current = 2
        frame = mav.MAVLink_mission_item_message(1, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                 mav.MAV_CMD_NAV_WAYPOINT, 2, 1, *p).pack(client)
    elif as_int:
        frame = mav.MAVLink_command_int_message(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, cmd, 0, 0, *p[:4],
                                                473977420, 85455940, p[6]).pack(client)
    else:
        frame = mav.MAVLink_command_long_message(1, 1, cmd, 0, *p).pack(client)
    before = (dict(hub.params.items()), hub.ap.home, [hub.ap.plans.get(k) for k in (MISSION, FENCE, RALLY)])
    reader = mav.MAVLink(None)
    out = reader.parse_buffer(s.receive(frame, 0.0)) or []
    ack = [m for m in out if m.get_type() in ("COMMAND_ACK", "MISSION_ACK")]
    assert len(ack) == 1 and s.handler_errors == 0
    accepted = (ack[0].result if ack[0].get_type() == "COMMAND_ACK" else ack[0].type) == 0  # ACCEPTED is 0 in both
    check_invariants(hub, (cmd, p))
    after = (dict(hub.params.items()), hub.ap.home, [hub.ap.plans.get(k) for k in (MISSION, FENCE, RALLY)])
    if not accepted:
        assert after == before
        unsupported = ack[0].get_type() == "COMMAND_ACK" and ack[0].result == mav.MAV_RESULT_UNSUPPORTED
        # A refusal for a non-finite value the command reads says why; one for the vehicle's
        # state is ArduPlane's (disarming in flight, refused as ArduPlane refuses it, silently).
        read = _READS.get(cmd, range(7))
        if any(not math.isfinite(p[i]) for i in read) and not unsupported:
            assert any(m.get_type() == "STATUSTEXT" for m in out), (cmd, p)  # the reason
    for _ in range(3):  # what was accepted flies with finite commands
        ls.step()
    act = ls.ap.step(ls.sim.time_s)
    assert all(math.isfinite(v) for v in (act.servo1, act.servo2, act.throttle)), (cmd, p)
    if not hub.ap.armed or hub.ap.mode not in (10,):  # put it back to a known state for the next case
        hub.ap.set_mode(10)
        hub.ap.arm(force=True)
    hub.ap.home = DEFAULT_HOME if hub.ap.home != DEFAULT_HOME else hub.ap.home


@pytest.mark.parametrize("mode", [1, 11, 12, 15, 13, 10])  # CIRCLE RTL LOITER GUIDED TAKEOFF AUTO
def test_any_mode_chosen_on_the_ground_steps(mode):
    """Found by tests/test_fuzz.py: LOITER chosen on the ground, armed, raised in the orbit
    guidance (airspeed 0) on every step, so the autopilot stopped answering the simulator."""
    sim = Simulator(seed=1)
    ap = Autopilot()
    ls = Lockstep(sim, ap)
    ls.run(1.0)
    ap.plans.replace(MISSION, square(DEFAULT_HOME))
    assert ap.arm()[0] and ap.set_mode(mode)[0]
    if mode == 15:
        assert ap.guided_goto(DEFAULT_HOME.lat_deg + 0.001, DEFAULT_HOME.lon_deg, 50.0)[0]
    for _ in range(50):
        ls.step()  # would raise
    assert ls.sim_link.bad_frames == 0
