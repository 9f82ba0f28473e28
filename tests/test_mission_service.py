"""The mission microservice, vehicle side: uploads, downloads, refusals and lossy links.

No sockets, no sleeps: messages are fed by hand and `now` is advanced by hand. Most exchanges run
through real pymavlink pack/parse (a GCS MAVLink object and a vehicle one) so the wire format of
every message the service builds is exercised too."""
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import FENCE, MISSION, RALLY, MissionItem, PlanStore
from autopilot.services.mission_service import OWNED, MissionService, _build, is_guided_request

SYS, COMP = 1, 1
GCS = (255, 190)
OTHER_GCS = (254, 191)
ALL = mavlink.MAV_MISSION_TYPE_ALL
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
GLOBAL = mavlink.MAV_FRAME_GLOBAL
LAT0, LON0 = 473977420, 85455940  # 1e7 degrees
ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
HOME = MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, GLOBAL, lat_deg=47.3977420, lon_deg=8.5455940,
                   alt_m=488.0)
ITEM_FIELDS = ("seq", "frame", "command", "autocontinue", "param1", "param2", "param3", "param4",
               "x", "y", "z", "mission_type")


# --- building blocks ---------------------------------------------------------------------

class Wire:
    """Both ends' MAVLink objects: every message is packed by its sender and parsed by the other."""

    def __init__(self, gcs=GCS):
        self.gcs = mavlink.MAVLink(None, srcSystem=gcs[0], srcComponent=gcs[1])
        self.vehicle = mavlink.MAVLink(None, srcSystem=SYS, srcComponent=COMP)

    def up(self, msg):
        return _one(self.vehicle.parse_buffer(msg.pack(self.gcs)))

    def down(self, msg):
        return _one(self.gcs.parse_buffer(msg.pack(self.vehicle)))


def _one(parsed):
    assert parsed is not None and len(parsed) == 1
    assert parsed[0].get_type() != "BAD_DATA"
    return parsed[0]


def item(seq, command, frame=REL, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0, kind=MISSION,
         target=SYS):
    return mavlink.MAVLink_mission_item_int_message(target, COMP, seq, frame, command, 0, 1,
                                                    p1, p2, p3, p4, x, y, z, kind)


def count_msg(n, kind=MISSION):
    return mavlink.MAVLink_mission_count_message(SYS, COMP, n, kind)


def request_list(kind=MISSION):
    return mavlink.MAVLink_mission_request_list_message(SYS, COMP, kind)


def request_int(seq, kind=MISSION):
    return mavlink.MAVLink_mission_request_int_message(SYS, COMP, seq, kind)


def clear_all(kind):
    return mavlink.MAVLink_mission_clear_all_message(SYS, COMP, kind)


def set_current_msg(seq):
    return mavlink.MAVLink_mission_set_current_message(SYS, COMP, seq)


def gcs_ack(result, kind=MISSION):
    return mavlink.MAVLink_mission_ack_message(SYS, COMP, result, kind)


def mission_plan():
    """Home, takeoff (NaN yaw), two waypoints, land: 5 items."""
    return [
        item(0, mavlink.MAV_CMD_NAV_WAYPOINT, GLOBAL, x=LAT0, y=LON0, z=488.0),
        item(1, mavlink.MAV_CMD_NAV_TAKEOFF, p1=12.0, p4=math.nan, x=LAT0, y=LON0, z=50.0),
        item(2, mavlink.MAV_CMD_NAV_WAYPOINT, p2=5.0, x=LAT0 + 27000, y=LON0, z=80.0),
        item(3, mavlink.MAV_CMD_NAV_WAYPOINT, x=LAT0 + 27000, y=LON0 + 40000, z=80.0),
        item(4, mavlink.MAV_CMD_NAV_LAND, x=LAT0 - 18000, y=LON0, z=0.0),
    ]


def fence_plan():
    """An inclusion square (4 vertices, group 1) and a return point: 5 items."""
    v = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    d = 45000
    corners = [(-d, -d), (d, -d), (d, d), (-d, d)]
    items = [item(k, v, GLOBAL, p1=4.0, p2=1.0, x=LAT0 + a, y=LON0 + b, kind=FENCE)
             for k, (a, b) in enumerate(corners)]
    items.append(item(4, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, REL, x=LAT0, y=LON0, z=60.0, kind=FENCE))
    return items


def rally_plan():
    return [item(k, mavlink.MAV_CMD_NAV_RALLY_POINT, REL, x=LAT0 + 9000 * k, y=LON0 - 7000 * k,
                 z=60.0 + k, kind=RALLY) for k in range(5)]


PLANS = {MISSION: mission_plan, FENCE: fence_plan, RALLY: rally_plan}


def same_value(a, b):
    return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) or a == b


def assert_same_items(got, sent):
    assert len(got) == len(sent)
    for g, s in zip(got, sent):
        assert g.get_type() == "MISSION_ITEM_INT"
        for f in ITEM_FIELDS:
            assert same_value(getattr(g, f), getattr(s, f)), (s.seq, f, getattr(g, f), getattr(s, f))


def make_service(store=None, **kw):
    store = PlanStore() if store is None else store
    changed = []
    kw.setdefault("home_item", lambda: HOME)
    svc = MissionService(store, SYS, COMP, on_changed=changed.append, **kw)
    return svc, store, changed


def only(msgs, type_):
    assert len(msgs) == 1, [m.get_type() for m in msgs]
    assert msgs[0].get_type() == type_, msgs[0]
    return msgs[0]


def ack_of(msgs):
    return only(msgs, "MISSION_ACK").type


def texts(svc):
    return [t for _, t in svc.events]


class GcsSim:
    """The ground-station end of the mission protocol: re-sends its last message after `timeout`
    without an answer, gives up after `retries`. Tolerates duplicated and out-of-order replies."""

    def __init__(self, timeout=1.0, retries=10):
        self.timeout, self.retries = timeout, retries
        self.done = False
        self.result = None  # upload: the ACK type; download: the list of items (or an ACK type)
        self.last = None
        self.t = 0.0
        self.tries = 0

    def _send(self, msg, now):
        self.last, self.t, self.tries = msg, now, 0
        return [msg]

    def upload(self, items, kind, now):
        self.mode, self.kind, self.items = "up", kind, items
        return self._send(count_msg(len(items), kind), now)

    def download(self, kind, now):
        self.mode, self.kind, self.count, self.got = "down", kind, None, []
        return self._send(request_list(kind), now)

    def handle(self, msg, now):
        if self.done or getattr(msg, "mission_type", None) != self.kind:
            return []
        t = msg.get_type()
        if t == "MISSION_ACK":
            self.done, self.result = True, (msg.type if self.mode == "up" or msg.type else self.got)
            return []
        if self.mode == "up" and t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._send(self.items[msg.seq], now)
        if self.mode == "down" and t == "MISSION_COUNT" and self.count is None:
            self.count = msg.count
            return self._next(now)
        if self.mode == "down" and t == "MISSION_ITEM_INT" and msg.seq == len(self.got):
            self.got.append(msg)
            return self._next(now)
        return []

    def _next(self, now):
        if len(self.got) < self.count:
            return self._send(request_int(len(self.got), self.kind), now)
        self.done, self.result = True, self.got
        return [mavlink.MAVLink_mission_ack_message(SYS, COMP, ACCEPTED, self.kind)]

    def poll(self, now):
        if self.done or now - self.t < self.timeout:
            return []
        if self.tries >= self.retries:
            self.done, self.result = True, "gave up"
            return []
        self.tries += 1
        self.t = now
        return [self.last]


def exchange(svc, gcs, first, t0=0.0, dt=0.5, drop_every=None, duplicate=False, max_steps=300):
    """Run GCS <-> vehicle over the wire until the GCS is done and nothing is in flight.
    Every `drop_every`-th message in each direction is lost; `duplicate` delivers each twice.
    Returns (end time, messages sent by the vehicle, number dropped)."""
    wire = Wire()
    counters = {"up": 0, "down": 0}
    dropped = [0]
    sent_by_vehicle = []

    def carry(msgs, direction):
        pack, parse = (wire.gcs, wire.vehicle) if direction == "up" else (wire.vehicle, wire.gcs)
        out = []
        for m in msgs:
            counters[direction] += 1
            buf = m.pack(pack)
            if drop_every and counters[direction] % drop_every == 0:
                dropped[0] += 1
                continue
            for _ in range(2 if duplicate else 1):
                out.append(_one(parse.parse_buffer(buf)))
        return out

    to_vehicle, t = list(first), t0
    for _ in range(max_steps):
        replies = []
        for m in carry(to_vehicle, "up"):
            replies += svc.handle(m, t)
        replies += svc.poll(t)
        sent_by_vehicle += replies
        to_vehicle = []
        for m in carry(replies, "down"):
            to_vehicle += gcs.handle(m, t)
        to_vehicle += gcs.poll(t)
        if gcs.done and not to_vehicle:
            return t, sent_by_vehicle, dropped[0]
        t += dt
    raise AssertionError("exchange did not finish")


def wire_normalised(msgs):
    """What the other end parses from these messages (float32 fields rounded as on the wire)."""
    w = Wire()
    return [w.up(m) for m in msgs]


def upload(svc, items, kind, t0=0.0, **kw):
    gcs = GcsSim()
    t, _, _ = exchange(svc, gcs, gcs.upload(items, kind, t0), t0=t0, **kw)
    return gcs.result, t


def download(svc, kind, t0=0.0, **kw):
    gcs = GcsSim()
    t, _, _ = exchange(svc, gcs, gcs.download(kind, t0), t0=t0, **kw)
    return gcs.result, t


# --- uploads and downloads ---------------------------------------------------------------

@pytest.mark.parametrize("kind", [MISSION, FENCE, RALLY])
def test_upload_then_download_returns_what_was_sent(kind):
    svc, store, changed = make_service()
    sent = PLANS[kind]()
    result, t = upload(svc, sent, kind)
    assert result == ACCEPTED
    assert len(store.get(kind)) == 5 and store.version(kind) == 1
    assert changed == [kind]
    assert (mavlink.MAV_SEVERITY_INFO, {MISSION: "Flight plan received", FENCE: "Fence received",
                                        RALLY: "Rally points received"}[kind]) in svc.events
    for other in {MISSION, FENCE, RALLY} - {kind}:
        assert store.get(other) == ()
    got, _ = download(svc, kind, t0=t + 1)
    assert_same_items(got, wire_normalised(sent))


def test_the_vehicle_asks_for_each_item_in_order_and_acks_once():
    svc, store, _ = make_service()
    w = Wire()
    sent = mission_plan()
    out = svc.handle(w.up(count_msg(5, MISSION)), 0.0)
    for k in range(5):
        req = w.down(only(out, "MISSION_REQUEST"))
        assert (req.seq, req.mission_type, req.target_system, req.target_component) == (k, MISSION, *GCS)
        assert svc.uploading(MISSION)
        out = svc.handle(w.up(sent[k]), 0.1 * k)
    ack = w.down(only(out, "MISSION_ACK"))
    assert (ack.type, ack.mission_type, ack.target_system, ack.target_component) == (ACCEPTED, MISSION, *GCS)
    assert not svc.uploading(MISSION)
    count = w.down(only(svc.handle(w.up(request_list(MISSION)), 1.0), "MISSION_COUNT"))
    assert (count.count, count.mission_type) == (5, MISSION)


def test_int_frames_are_stored_canonically_and_legacy_mission_item_is_accepted():
    svc, store, _ = make_service()
    w = Wire()
    plan = mission_plan()
    plan[2].frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    legacy = mavlink.MAVLink_mission_item_message(SYS, COMP, 3, REL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1,
                                                  0, 0, 0, 0, 47.4, 8.55, 80.0, MISSION)
    svc.handle(w.up(count_msg(5, MISSION)), 0.0)
    for k, m in enumerate(plan[:3] + [legacy, plan[4]]):
        out = svc.handle(w.up(m), 0.0)
    assert ack_of(out) == ACCEPTED
    stored = store.get(MISSION)
    assert stored[2].frame == REL
    # float32 degrees: the reason MISSION_ITEM is deprecated (about 0.2 m here)
    assert stored[3].lat_deg == pytest.approx(47.4, abs=4e-6)
    assert stored[3].lon_deg == pytest.approx(8.55, abs=1e-6)
    assert texts(svc).count("got MISSION_ITEM; GCS should send MISSION_ITEM_INT") == 1  # ArduPilot's, once
    # The legacy MISSION_REQUEST is answered as ArduPilot answers it (dronekit's download waits
    # for it): the legacy MISSION_ITEM, float degrees, with ArduPilot's warning the first time only.
    for t in (1.0, 2.0):
        got = only(svc.handle(w.up(mavlink.MAVLink_mission_request_message(SYS, COMP, 3, MISSION)), t),
                   "MISSION_ITEM")
    assert (got.x, got.y) == pytest.approx((stored[3].lat_deg, stored[3].lon_deg), abs=1e-5)
    assert got.seq == 3 and got.frame == REL and got.command == mavlink.MAV_CMD_NAV_WAYPOINT
    assert texts(svc).count("got MISSION_REQUEST; use MISSION_REQUEST_INT!") == 1
    got_int = only(svc.handle(w.up(mavlink.MAVLink_mission_request_int_message(SYS, COMP, 3, MISSION)), 3.0),
                   "MISSION_ITEM_INT")
    assert (got_int.x, got_int.y) == (round(stored[3].lat_deg * 1e7), round(stored[3].lon_deg * 1e7))


def test_refused_upload_keeps_the_previous_plan_and_version():
    svc, store, changed = make_service()
    assert upload(svc, mission_plan(), MISSION)[0] == ACCEPTED
    before, version = store.get(MISSION), store.version(MISSION)
    bad = mission_plan()
    bad[3].x = 910000000  # latitude 91
    result, _ = upload(svc, bad, MISSION, t0=10.0)
    assert result == mavlink.MAV_MISSION_INVALID_PARAM5_X
    assert store.get(MISSION) is before and store.version(MISSION) == version
    assert changed == [MISSION]
    assert any("seq 3" in t and "91" in t for t in texts(svc))


def test_too_many_items_is_no_space_at_once_and_count_zero_clears():
    svc, store, changed = make_service(PlanStore(max_items={MISSION: 4}))
    w = Wire()
    out = svc.handle(w.up(count_msg(5, MISSION)), 0.0)
    assert w.down(only(out, "MISSION_ACK")).type == mavlink.MAV_MISSION_NO_SPACE
    assert not svc.uploading(MISSION)
    assert any("4" in t for t in texts(svc))
    # a count no uint16 can carry, from a message object not off the wire, likewise
    assert ack_of(svc.handle(count_msg(10**9, MISSION), 0.0)) == mavlink.MAV_MISSION_NO_SPACE
    assert upload(svc, mission_plan()[:4], MISSION)[0] == ACCEPTED
    v = store.version(MISSION)
    out = svc.handle(w.up(count_msg(0, MISSION)), 5.0)
    assert w.down(only(out, "MISSION_ACK")).type == ACCEPTED
    assert store.get(MISSION) == () and store.version(MISSION) == v + 1
    assert changed == [MISSION, MISSION]


# --- lossy links -------------------------------------------------------------------------

@pytest.mark.parametrize("kind,gcs_timeout", [(MISSION, 1.0), (FENCE, 1.0), (RALLY, 1.0),
                                              (MISSION, 1000.0)])  # a GCS that never re-sends
def test_every_third_message_lost_both_ways_upload_and_download_still_complete(kind, gcs_timeout):
    svc, store, _ = make_service()
    sent = PLANS[kind]()
    gcs = GcsSim(timeout=gcs_timeout)
    t, _, dropped = exchange(svc, gcs, gcs.upload(sent, kind, 0.0), drop_every=3)
    assert gcs.result == ACCEPTED and dropped >= 3
    assert len(store.get(kind)) == 5
    gcs = GcsSim()
    t, _, dropped = exchange(svc, gcs, gcs.download(kind, t + 1), t0=t + 1, drop_every=3)
    assert dropped >= 3
    assert_same_items(gcs.result, wire_normalised(sent))
    assert store.version(kind) == 1  # stored exactly once


def test_lost_final_ack_is_resent_when_the_gcs_repeats_the_last_item():
    svc, store, changed = make_service()
    sent = mission_plan()
    svc.handle(count_msg(5, MISSION), 0.0)
    for m in sent:
        out = svc.handle(m, 0.0)
    assert ack_of(out) == ACCEPTED
    # the ACK was lost: the GCS times out and re-sends its last item
    again = svc.handle(sent[4], 1.0)
    assert ack_of(again) == ACCEPTED and store.version(MISSION) == 1 and changed == [MISSION]


def test_duplicated_messages_are_tolerated_and_do_not_multiply():
    svc, store, _ = make_service()
    sent = mission_plan()
    gcs = GcsSim()
    t, by_vehicle, _ = exchange(svc, gcs, gcs.upload(sent, MISSION, 0.0), duplicate=True)
    assert gcs.result == ACCEPTED and store.version(MISSION) == 1
    assert len(by_vehicle) <= 2 * (len(sent) + 1)  # linear, not doubling per round
    gcs = GcsSim()
    _, by_vehicle, _ = exchange(svc, gcs, gcs.download(MISSION, t + 1), t0=t + 1, duplicate=True)
    assert_same_items(gcs.result, wire_normalised(sent))
    assert len(by_vehicle) <= 4 * (len(sent) + 1)


def test_duplicate_and_out_of_order_items_rerequest_the_expected_one():
    svc, store, _ = make_service()
    sent = mission_plan()
    svc.handle(count_msg(5, MISSION), 0.0)
    svc.handle(sent[0], 0.1)
    # a duplicate crossing our request on the link: nothing new to say
    assert svc.handle(sent[0], 0.15) == []
    # the GCS re-sent item 0 after its own timeout: our request for 1 was lost, ask again
    assert only(svc.handle(sent[0], 1.0), "MISSION_REQUEST").seq == 1
    # out of order: dropped, the expected one re-requested, nothing aborted
    assert only(svc.handle(sent[3], 1.5), "MISSION_REQUEST").seq == 1
    assert svc.uploading(MISSION)
    for k in range(1, 5):
        out = svc.handle(sent[k], 2.0 + k)
    assert ack_of(out) == ACCEPTED
    assert [it.seq for it in store.get(MISSION)] == [0, 1, 2, 3, 4]


def test_timeouts_resend_the_request_then_cancel_keeping_the_old_plan():
    svc, store, changed = make_service()
    assert upload(svc, rally_plan()[:2], RALLY)[0] == ACCEPTED
    before = store.get(RALLY)
    t = 100.0
    svc.handle(count_msg(3, RALLY), t)
    svc.handle(rally_plan()[0], t)
    assert svc.poll(t + 1.0) == []  # not yet: timeout is 1.5 s
    resent, cancel = [], None
    for k in range(1, 40):
        for m in svc.poll(t + 0.5 * k):
            if m.get_type() == "MISSION_REQUEST":
                assert (m.seq, m.mission_type) == (1, RALLY)
                resent.append(t + 0.5 * k)
            else:
                cancel = (t + 0.5 * k, m)
        if cancel:
            break
    assert len(resent) == 5 and resent[0] == t + 1.5
    when, ack = cancel
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_OPERATION_CANCELLED, RALLY)
    assert when == pytest.approx(t + 9.0)
    assert not svc.uploading(RALLY) and store.get(RALLY) is before and changed == [RALLY]
    assert any("timed out" in s for s in texts(svc))
    # a late item belongs to no transfer
    assert ack_of(svc.handle(rally_plan()[1], when + 1)) == mavlink.MAV_MISSION_ERROR


def test_gcs_cancel_ends_the_upload():
    svc, store, _ = make_service()
    svc.handle(count_msg(5, MISSION), 0.0)
    svc.handle(mission_plan()[0], 0.1)
    assert svc.handle(gcs_ack(mavlink.MAV_MISSION_OPERATION_CANCELLED), 0.2) == []
    assert not svc.uploading(MISSION) and store.get(MISSION) == ()
    assert svc.poll(10.0) == []


# --- senders and mission types -----------------------------------------------------------

def test_restart_by_the_same_sender_and_denial_of_another():
    svc, store, _ = make_service()
    a, b = Wire(GCS), Wire(OTHER_GCS)
    sent = mission_plan()
    svc.handle(a.up(count_msg(5, MISSION)), 0.0)
    svc.handle(a.up(sent[0]), 0.1)
    svc.handle(a.up(sent[1]), 0.2)
    # another GCS: denied, for the count and for items
    assert ack_of(svc.handle(b.up(count_msg(2, MISSION)), 0.3)) == mavlink.MAV_MISSION_DENIED
    assert ack_of(svc.handle(b.up(sent[2]), 0.3)) == mavlink.MAV_MISSION_DENIED
    # ... downloads of that type too, while it is being written
    assert ack_of(svc.handle(b.up(request_list(MISSION)), 0.3)) == mavlink.MAV_MISSION_DENIED
    # but it may upload another type meanwhile
    assert upload(svc, rally_plan(), RALLY, t0=0.3)[0] == ACCEPTED
    # the owner restarts with a new count: requests start again at 0
    short = mission_plan()[:3]
    out = svc.handle(a.up(count_msg(3, MISSION)), 0.4)
    assert only(out, "MISSION_REQUEST").seq == 0
    for m in short:
        out = svc.handle(a.up(m), 0.5)
    assert ack_of(out) == ACCEPTED and len(store.get(MISSION)) == 3


def test_item_of_another_mission_type_mid_upload_is_refused_without_disturbing_it():
    svc, store, _ = make_service()
    sent = mission_plan()
    svc.handle(count_msg(5, MISSION), 0.0)
    svc.handle(sent[0], 0.1)
    stray = fence_plan()[1]
    stray.seq = 1
    ack = only(svc.handle(stray, 0.2), "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_ERROR, FENCE)
    unknown = mission_plan()[1]
    unknown.mission_type = 7
    assert ack_of(svc.handle(unknown, 0.2)) == mavlink.MAV_MISSION_UNSUPPORTED
    assert svc.uploading(MISSION)
    for m in sent[1:]:
        out = svc.handle(m, 0.3)
    assert ack_of(out) == ACCEPTED and store.get(FENCE) == ()


def test_guided_mode_items_are_left_to_another_service():
    svc, _, _ = make_service()
    guided = item(0, mavlink.MAV_CMD_NAV_WAYPOINT, x=LAT0, y=LON0, z=100.0)
    guided.current = 2
    assert is_guided_request(guided)
    assert svc.handle(guided, 0.0) == []
    assert not is_guided_request(mission_plan()[0])


# --- downloads ---------------------------------------------------------------------------

def test_empty_mission_download_reports_home_as_seq_0():
    svc, store, _ = make_service()
    w = Wire()
    count = w.down(only(svc.handle(w.up(request_list(MISSION)), 0.0), "MISSION_COUNT"))
    assert count.count == 1
    home = w.down(only(svc.handle(w.up(request_int(0, MISSION)), 0.1), "MISSION_ITEM_INT"))
    assert (home.seq, home.command, home.frame, home.x, home.y, home.z, home.mission_type) == \
        (0, mavlink.MAV_CMD_NAV_WAYPOINT, GLOBAL, LAT0, LON0, 488.0, MISSION)
    assert (home.target_system, home.target_component) == GCS
    # fence and rally have no home; nor the mission without one
    assert only(svc.handle(request_list(FENCE), 0.2), "MISSION_COUNT").count == 0
    nohome, _, _ = make_service(home_item=lambda: None)
    assert only(nohome.handle(request_list(MISSION), 0.2), "MISSION_COUNT").count == 0
    # a full download through the simulator, too
    got, _ = download(svc, MISSION, t0=1.0)
    assert len(got) == 1 and got[0].x == LAT0


def test_download_requests_are_idempotent_and_range_checked():
    svc, store, _ = make_service()
    upload(svc, rally_plan(), RALLY)
    req = lambda seq: request_int(seq, RALLY)
    svc.handle(request_list(RALLY), 10.0)
    first = only(svc.handle(req(2), 10.1), "MISSION_ITEM_INT")
    again = only(svc.handle(req(2), 10.2), "MISSION_ITEM_INT")
    assert [getattr(first, f) for f in ITEM_FIELDS] == [getattr(again, f) for f in ITEM_FIELDS]
    for seq in (5, 65535, -1, 10**12):
        assert ack_of(svc.handle(req(seq), 10.3)) == mavlink.MAV_MISSION_INVALID_SEQUENCE
    assert svc.handle(gcs_ack(ACCEPTED, RALLY), 10.4) == []


def test_a_download_is_served_from_one_plan_even_if_another_link_stores_a_new_one():
    store = PlanStore()
    a, _, _ = make_service(store)
    b, _, _ = make_service(store)
    upload(a, mission_plan(), MISSION)
    assert only(a.handle(request_list(MISSION), 10.0), "MISSION_COUNT").count == 5
    assert upload(b, mission_plan()[:3], MISSION, t0=10.0)[0] == ACCEPTED
    got = only(a.handle(request_int(4, MISSION), 11.0), "MISSION_ITEM_INT")
    assert got.command == mavlink.MAV_CMD_NAV_LAND  # still the plan it counted
    a.handle(gcs_ack(ACCEPTED, MISSION), 11.1)
    assert only(a.handle(request_list(MISSION), 11.2), "MISSION_COUNT").count == 3


# --- clear, set current, partial lists, targets ------------------------------------------

def test_clear_all_one_type_and_every_type():
    svc, store, changed = make_service()
    for kind in (MISSION, FENCE, RALLY):
        upload(svc, PLANS[kind](), kind)
    changed.clear()
    w = Wire()
    ack = w.down(only(svc.handle(w.up(clear_all(FENCE)), 1.0), "MISSION_ACK"))
    assert (ack.type, ack.mission_type) == (ACCEPTED, FENCE)
    assert store.get(FENCE) == () and len(store.get(MISSION)) == 5 and changed == [FENCE]
    ack = w.down(only(svc.handle(w.up(clear_all(ALL)), 2.0), "MISSION_ACK"))
    assert (ack.type, ack.mission_type) == (ACCEPTED, ALL)
    assert all(store.get(k) == () for k in (MISSION, FENCE, RALLY))
    assert sorted(changed) == sorted([FENCE, MISSION, FENCE, RALLY])
    assert ack_of(svc.handle(clear_all(9), 3.0)) == mavlink.MAV_MISSION_UNSUPPORTED


def test_clear_all_is_denied_while_another_gcs_uploads():
    svc, store, _ = make_service()
    a, b = Wire(GCS), Wire(OTHER_GCS)
    upload(svc, mission_plan(), MISSION)
    svc.handle(a.up(count_msg(5, MISSION)), 1.0)
    assert ack_of(svc.handle(b.up(clear_all(ALL)), 1.1)) == mavlink.MAV_MISSION_DENIED
    assert len(store.get(MISSION)) == 5 and svc.uploading(MISSION)
    # the uploader itself may clear: its upload is abandoned
    assert ack_of(svc.handle(a.up(clear_all(MISSION)), 1.2)) == ACCEPTED
    assert store.get(MISSION) == () and not svc.uploading(MISSION)


def test_set_current_success_and_failure():
    calls = []

    def set_current(seq):
        calls.append(seq)
        return (seq != 3, "Cannot jump to seq 3 now")

    svc, store, _ = make_service(set_current=set_current)
    w = Wire()
    # no mission: refused before asking the navigator
    out = svc.handle(w.up(set_current_msg(1)), 0.0)
    assert ack_of(out) == mavlink.MAV_MISSION_INVALID_SEQUENCE and calls == []
    upload(svc, mission_plan(), MISSION)
    cur = w.down(only(svc.handle(w.up(set_current_msg(2)), 1.0), "MISSION_CURRENT"))
    assert calls == [2] and cur.seq == 2 and cur.total == 4
    svc.events.clear()
    out = svc.handle(w.up(set_current_msg(3)), 2.0)
    ack = w.down(only(out, "MISSION_ACK"))
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_INVALID_SEQUENCE, MISSION)
    assert svc.events == [(mavlink.MAV_SEVERITY_WARNING, "Cannot jump to seq 3 now")]
    out = svc.handle(w.up(set_current_msg(5)), 3.0)
    assert ack_of(out) == mavlink.MAV_MISSION_INVALID_SEQUENCE and calls == [2, 3]
    assert "out of range" in svc.events[-1][1]


def test_set_current_callback_that_raises_is_a_refusal():
    def boom(seq):
        raise RuntimeError("navigator not ready")

    svc, _, _ = make_service(set_current=boom)
    upload(svc, mission_plan(), MISSION)
    assert ack_of(svc.handle(set_current_msg(1), 1.0)) == mavlink.MAV_MISSION_INVALID_SEQUENCE
    assert "navigator not ready" in svc.events[-1][1]


def test_partial_lists_are_refused_and_change_nothing():
    svc, store, changed = make_service()
    upload(svc, mission_plan(), MISSION)
    before, v = store.get(MISSION), store.version(MISSION)
    w = Wire()
    for m in (mavlink.MAVLink_mission_write_partial_list_message(SYS, COMP, 1, 2, MISSION),
              mavlink.MAVLink_mission_request_partial_list_message(SYS, COMP, 0, 4, MISSION)):
        ack = w.down(only(svc.handle(w.up(m), 1.0), "MISSION_ACK"))
        assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_UNSUPPORTED, MISSION)
    assert store.get(MISSION) is before and store.version(MISSION) == v and changed == [MISSION]
    assert not svc.uploading(MISSION)
    assert sum("not supported" in t for t in texts(svc)) == 2


def test_messages_for_another_system_are_ignored_and_broadcast_is_handled():
    svc, store, _ = make_service()
    other = 7
    msgs = [
        mavlink.MAVLink_mission_count_message(other, COMP, 3, MISSION),
        item(0, mavlink.MAV_CMD_NAV_WAYPOINT, x=LAT0, y=LON0, target=other),
        mavlink.MAVLink_mission_item_message(other, COMP, 0, REL, 16, 0, 1, 0, 0, 0, 0, 47.4, 8.5, 50,
                                             MISSION),
        mavlink.MAVLink_mission_request_list_message(other, COMP, MISSION),
        mavlink.MAVLink_mission_request_int_message(other, COMP, 0, MISSION),
        mavlink.MAVLink_mission_request_message(other, COMP, 0, MISSION),
        mavlink.MAVLink_mission_ack_message(other, COMP, 0, MISSION),
        mavlink.MAVLink_mission_clear_all_message(other, COMP, ALL),
        mavlink.MAVLink_mission_set_current_message(other, COMP, 0),
        mavlink.MAVLink_mission_write_partial_list_message(other, COMP, 0, 1, MISSION),
        mavlink.MAVLink_mission_request_partial_list_message(other, COMP, 0, 1, MISSION),
    ]
    assert {m.get_type() for m in msgs} == OWNED == MissionService.OWNED
    for m in msgs:
        assert svc.handle(m, 0.0) == []
    assert not svc.uploading(MISSION) and svc.events == []
    assert svc.handle(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), 0.0) == []
    assert only(svc.handle(mavlink.MAVLink_mission_request_list_message(0, 0, MISSION), 0.0),
                "MISSION_COUNT").count == 1


def test_callbacks_that_raise_leave_an_event_not_an_exception():
    def bad(kind):
        raise RuntimeError("disk full")

    store = PlanStore()
    svc = MissionService(store, SYS, COMP, home_item=lambda: 1 / 0, on_changed=bad)
    assert upload(svc, mission_plan(), MISSION)[0] == ACCEPTED and len(store.get(MISSION)) == 5
    assert any("disk full" in t for t in texts(svc))
    store.clear(MISSION)
    assert only(svc.handle(request_list(MISSION), 9.0), "MISSION_COUNT").count == 0
    assert any("home_item" in t for t in texts(svc))


def test_extension_fields_are_passed_only_where_the_dialect_has_them():
    class Newer:
        def __init__(self, a, opaque_id=0):
            self.a, self.opaque_id = a, opaque_id

    assert _build(Newer, 1, opaque_id=7, mission_id=3).opaque_id == 7
    ack = _build(mavlink.MAVLink_mission_ack_message, 1, 1, 0, 0, opaque_id=7)
    assert ack.get_type() == "MISSION_ACK"


# --- garbage -----------------------------------------------------------------------------

def _packable(msgs):
    mav = mavlink.MAVLink(None, srcSystem=SYS, srcComponent=COMP)
    for m in msgs:
        m.pack(mav)


any_float = st.floats(allow_nan=True, allow_infinity=True)
any_int = st.one_of(st.integers(-2**70, 2**70), st.sampled_from([0, 1, 2, 3, 65535, 2**31 - 1, -2**31]))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seq=st.one_of(st.just(0), any_int), frame=st.one_of(st.sampled_from([0, 3, 5, 6, 2]), any_int),
       command=st.one_of(st.sampled_from([16, 20, 21, 177, 5000, 5100]), any_int),
       current=any_int, autocontinue=any_int, params=st.lists(any_float, min_size=4, max_size=4),
       x=any_int, y=any_int, z=any_float,
       kind=st.one_of(st.sampled_from([MISSION, FENCE, RALLY]), any_int))
def test_garbage_mission_item_int_fields_never_raise(seq, frame, command, current, autocontinue, params,
                                                      x, y, z, kind):
    svc, store, _ = make_service()
    out = svc.handle(count_msg(1, MISSION), 0.0)
    m = mavlink.MAVLink_mission_item_int_message(SYS, COMP, seq, frame, command, current, autocontinue,
                                                 *params, x, y, z, kind)
    out += svc.handle(m, 0.5) + svc.poll(5.0)
    assert not any("Mission protocol" in t for t in texts(svc))  # no internal error swallowed
    _packable(out)
    if store.get(MISSION):  # whatever was accepted can be downloaded and sent
        got = svc.handle(request_int(0, MISSION), 6.0)
        only(got, "MISSION_ITEM_INT")
        _packable(got)


@settings(max_examples=100, deadline=None)
@given(seq=st.integers(0, 2), frame=st.integers(0, 255), command=st.integers(0, 65535),
       params=st.lists(st.floats(width=32), min_size=4, max_size=4),
       x=st.integers(-2**31, 2**31 - 1), y=st.integers(-2**31, 2**31 - 1), z=st.floats(width=32))
def test_wire_valid_garbage_items_through_pack_and_parse(seq, frame, command, params, x, y, z):
    svc, store, _ = make_service()
    w = Wire()
    svc.handle(w.up(count_msg(1, MISSION)), 0.0)
    m = w.up(mavlink.MAVLink_mission_item_int_message(SYS, COMP, seq, frame, command, 0, 1, *params, x, y, z,
                                                      MISSION))
    out = svc.handle(m, 0.5)
    for r in out:
        w.down(r)
    if seq != 0:
        assert only(out, "MISSION_REQUEST").seq == 0
    else:
        result = ack_of(out)
        assert (result == ACCEPTED) == (len(store.get(MISSION)) == 1)
        if result == ACCEPTED:
            w.down(only(svc.handle(request_int(0, MISSION), 1.0), "MISSION_ITEM_INT"))


@settings(max_examples=150, deadline=None)
@given(type_=st.sampled_from(sorted(OWNED)), a=any_int, b=any_int, kind=any_int,
       junk=st.sampled_from([None, "x", b"\x00", math.nan, math.inf, -1.5, [1]]))
def test_any_owned_message_with_extreme_or_junk_fields_never_raises(type_, a, b, kind, junk):
    svc, store, _ = make_service()
    upload(svc, mission_plan(), MISSION)
    cls = getattr(mavlink, "MAVLink_%s_message" % type_.lower())
    build = {
        "MISSION_COUNT": lambda v: cls(SYS, COMP, v, kind),
        "MISSION_ITEM_INT": lambda v: cls(SYS, COMP, v, 3, 16, 0, 1, junk, 0, 0, 0, a, b, junk, kind),
        "MISSION_ITEM": lambda v: cls(SYS, COMP, v, 3, 16, 0, 1, 0, 0, 0, 0, junk, junk, 1.0, kind),
        "MISSION_REQUEST_LIST": lambda v: cls(SYS, COMP, kind),
        "MISSION_REQUEST_INT": lambda v: cls(SYS, COMP, v, kind),
        "MISSION_REQUEST": lambda v: cls(SYS, COMP, v, kind),
        "MISSION_ACK": lambda v: cls(SYS, COMP, v, kind),
        "MISSION_CLEAR_ALL": lambda v: cls(SYS, COMP, kind),
        "MISSION_SET_CURRENT": lambda v: cls(SYS, COMP, v),
        "MISSION_WRITE_PARTIAL_LIST": lambda v: cls(SYS, COMP, v, b, kind),
        "MISSION_REQUEST_PARTIAL_LIST": lambda v: cls(SYS, COMP, v, b, kind),
    }[type_]
    svc.handle(count_msg(2, MISSION), 10.0)  # a transfer in progress
    for v in (a, junk):
        out = svc.handle(build(v), 10.5) + svc.poll(12.0)
        _packable(out)
    assert not any("Mission protocol" in t for t in texts(svc))  # handled, not swallowed
    # junk in the target field itself is just not for us
    odd = mavlink.MAVLink_mission_count_message(junk, COMP, 3, MISSION)
    assert svc.handle(odd, 11.0) == []


def test_a_param_beyond_float32_is_refused_not_stored_unsendable():
    """Found by the property test: an in-process sender can put 3.4028235677973366e38 (just past
    float32's largest) in a param; storing it would make the mission impossible to download."""
    svc, store, _ = make_service()
    svc.handle(count_msg(1, MISSION), 0.0)
    m = mavlink.MAVLink_mission_item_int_message(SYS, COMP, 0, 0, 16, 0, 0, 0.0, 0.0, 0.0,
                                                 3.4028235677973366e38, 0, 0, 0.0, MISSION)
    svc.handle(m, 0.5)
    assert not store.get(MISSION)
    assert any("float32" in t for t in texts(svc))
