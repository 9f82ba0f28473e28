"""MAVLink 2 signing, sans I/O: key files, what is refused and counted, replays, SETUP_SIGNING."""
import hashlib
import os

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.persistence import StoreError, load_signing_key, save_signing_key
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.services.signing import Signing, SigningKeyError, parse_key, signing_timestamp
from autopilot.vehicle import Autopilot

KEY = hashlib.sha256(b"correct horse").digest()
OTHER = hashlib.sha256(b"battery staple").digest()
T0 = 1.8e9  # a Unix time


def client(key=None, link_id=0, timestamp=None):
    m = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        m.signing.secret_key = key
        m.signing.sign_outgoing = True
        m.signing.link_id = link_id
        m.signing.timestamp = signing_timestamp(T0) if timestamp is None else timestamp
    return m


def hub_with(key, fixed=False, saved=None):
    ap = Autopilot()
    store = saved if saved is not None else []
    return VehicleHub(ap, 0.0, signing=Signing(key, T0, 0.0, fixed=fixed), on_signing_key=store.append)


def param_set(m, name=b"WP_RADIUS", value=33.0):
    return mav.MAVLink_param_set_message(1, 1, name, value, mav.MAV_PARAM_TYPE_REAL32).pack(m)


def decoded(data):
    reader = mav.MAVLink(None)
    reader.robust_parsing = True
    return reader.parse_buffer(data) or []


# --- key files -----------------------------------------------------------------------------

def test_key_file_forms(tmp_path):
    assert parse_key(KEY, "f") == KEY                                  # 32 raw bytes
    assert parse_key((KEY.hex() + "\n").encode(), "f") == KEY         # 64 hex digits
    assert parse_key(b"correct horse\n", "f") == KEY                  # MAVProxy's passphrase hash
    for bad, why in ((b"", "empty"), (b"\n\n", "empty"), (bytes(32), "all-zero"), (b"\xff\xfe" * 20, "UTF-8")):
        with pytest.raises(SigningKeyError, match=why):
            parse_key(bad, "key.txt")
    path = tmp_path / "signing.key"
    assert load_signing_key(path) is None
    save_signing_key(path, KEY)
    assert os.stat(path).st_mode & 0o777 == 0o600 and load_signing_key(path) == KEY
    path.write_bytes(bytes(32))
    with pytest.raises(StoreError, match="signing.key"):
        load_signing_key(path)
    save_signing_key(path, None)
    assert not path.exists()


# --- refusal -------------------------------------------------------------------------------

def test_without_a_key_everything_is_accepted_unsigned():
    hub = hub_with(None)
    s = GcsSession(hub, 0.0)
    out = decoded(s.receive(param_set(client()), 0.0))
    assert hub.params["WP_RADIUS"] == 33.0 and out[0].get_type() == "PARAM_VALUE"
    assert not out[0]._header.incompat_flags & mav.MAVLINK_IFLAG_SIGNED


def test_unsigned_and_wrongly_signed_writes_are_refused_and_counted_reads_answered():
    hub = hub_with(KEY)
    s = GcsSession(hub, 0.0)
    before = hub.params["WP_RADIUS"]
    for i, m in enumerate((client(), client(OTHER))):
        out = decoded(s.receive(param_set(m), 2.0 * i)
                      + s.receive(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                                   1, 21196, 0, 0, 0, 0, 0).pack(m), 2.0 * i + 1))
        # no answer, only why, and that at most once per INPUT_WARNING_S
        assert [o.get_type() for o in out] == (["STATUSTEXT"] if i == 0 else [])
        assert i or "refused" in out[0].text
    assert hub.params["WP_RADIUS"] == before and not hub.ap.armed
    c = hub.signing.counts
    assert (c.refused_unsigned, c.refused_bad_signature) == (2, 2)
    assert c.refused_types == {"PARAM_SET": 2, "COMMAND_LONG": 2}
    assert s.refused == 4 and s.bad_frames == 0
    # a read-only request without the key is answered, and the answer is signed
    out = decoded(s.receive(mav.MAVLink_param_request_read_message(1, 1, b"WP_RADIUS", -1).pack(client()), 21.0))
    assert out[0].get_type() == "PARAM_VALUE" and out[0].param_value == before
    assert out[0]._header.incompat_flags & mav.MAVLINK_IFLAG_SIGNED
    assert c.unsigned_accepted == 1


def test_signed_writes_are_accepted():
    hub = hub_with(KEY)
    s = GcsSession(hub, 0.0)
    m = client(KEY)
    out = decoded(s.receive(param_set(m), 0.0))
    assert hub.params["WP_RADIUS"] == 33.0 and out[0].get_type() == "PARAM_VALUE"
    assert hub.signing.counts.signed == 1 and hub.signing.counts.refused == 0


def test_replayed_frames_are_refused_on_any_connection():
    hub = hub_with(KEY)
    a, b = GcsSession(hub, 0.0), GcsSession(hub, 0.0)
    m = client(KEY)
    frame = param_set(m, value=40.0)
    a.receive(frame, 0.0)
    assert hub.params["WP_RADIUS"] == 40.0
    a.receive(param_set(m, value=30.0), 0.1)
    a.receive(frame, 0.2)   # the same bytes again
    b.receive(frame, 0.3)   # and from a new UDP port (a new session)
    assert hub.params["WP_RADIUS"] == 30.0
    assert hub.signing.counts.refused_replay == 2


def test_a_new_stream_far_behind_our_clock_is_a_replay():
    hub = hub_with(KEY)
    s = GcsSession(hub, 0.0)
    old = client(KEY, link_id=7, timestamp=signing_timestamp(T0 - 3600))  # captured an hour ago
    s.receive(param_set(old, value=44.0), 0.0)
    assert hub.params["WP_RADIUS"] != 44.0 and hub.signing.counts.refused_replay == 1


def test_a_forged_frame_cannot_lock_the_real_ground_station_out():
    """pymavlink's own check records a stream's timestamp before checking the signature: one
    forged frame with a timestamp far ahead would make every real frame look like a replay."""
    hub = hub_with(KEY)
    s = GcsSession(hub, 0.0)
    forger = client(OTHER, timestamp=2**48 - 10)  # same stream (link 0, 255/190), wrong key
    s.receive(param_set(forger, value=50.0), 0.0)
    s.receive(param_set(client(KEY), value=35.0), 0.1)
    assert hub.params["WP_RADIUS"] == 35.0
    assert hub.signing.counts.refused_bad_signature == 1 and hub.signing.counts.refused_replay == 0


def test_only_a_signed_heartbeat_feeds_the_ground_station_failsafe():
    hub = hub_with(KEY)
    s = GcsSession(hub, 0.0)
    hb = lambda m: mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3).pack(m)  # noqa: E731
    s.receive(hb(client()), 5.0)
    assert hub.last_gcs_heartbeat is None and s.peer_sysid == 255  # heard, but not trusted
    s.receive(hb(client(KEY)), 6.0)
    assert hub.last_gcs_heartbeat == 6.0


def test_timestamp_follows_the_wall_clock_and_is_clamped():
    sig = Signing(KEY, T0, 100.0)
    sig.advance(160.0)
    assert sig.state.timestamp == signing_timestamp(T0 + 60.0)
    sig.set_key(KEY, 2**70)
    assert sig.state.timestamp == 2**48 - 1


# --- SETUP_SIGNING -------------------------------------------------------------------------

def setup(m, key, ts=0):
    return mav.MAVLink_setup_signing_message(1, 1, list(key), ts).pack(m)


def test_setup_signing_without_a_key_is_refused():
    """The first key comes from the operator: any process on the machine can reach a loopback port."""
    saved = []
    hub = hub_with(None, saved=saved)
    out = decoded(GcsSession(hub, 0.0).receive(setup(client(), KEY), 0.0))
    assert not hub.signing.enabled and saved == [] and "no key" in out[-1].text


def test_setup_signing_with_a_key_only_signed_and_never_over_the_command_line_key():
    saved = []
    hub = hub_with(KEY, saved=saved)
    s = GcsSession(hub, 0.0)
    s.receive(setup(client(), OTHER), 0.0)          # unsigned: refused before it is even read
    assert hub.signing.state.secret_key == KEY and hub.signing.counts.refused_types == {"SETUP_SIGNING": 1}
    s.receive(setup(client(KEY), OTHER, signing_timestamp(T0 + 10)), 0.0)  # signed: rotated
    assert hub.signing.state.secret_key == OTHER and saved == [OTHER]
    assert hub.signing.state.timestamp >= signing_timestamp(T0 + 10)
    hub.params.set("WP_RADIUS", 20.0)
    s.receive(param_set(client(KEY)), 1.0)  # the old key no longer writes
    assert hub.params["WP_RADIUS"] == 20.0
    s.receive(setup(client(OTHER, link_id=3), bytes(32)), 0.0)  # signed all-zero key: signing off
    assert not hub.signing.enabled and saved == [OTHER, None]
    fixed = hub_with(KEY, fixed=True, saved=saved)
    out = decoded(GcsSession(fixed, 0.0).receive(setup(client(KEY, link_id=5), OTHER), 0.0))
    assert fixed.signing.state.secret_key == KEY and "--signing-key" in out[-1].text


def test_a_key_that_cannot_be_stored_is_not_used():
    def fail(key):
        raise OSError("disk full")
    hub = VehicleHub(Autopilot(), 0.0, signing=Signing(KEY, T0, 0.0), on_signing_key=fail)
    GcsSession(hub, 0.0).receive(setup(client(KEY), OTHER), 0.0)
    assert hub.signing.state.secret_key == KEY and any("failed" in t for _, _, t in hub.statustexts)


def test_setting_the_same_key_again_does_not_reopen_replays():
    """Found in review: re-running MAVProxy's `signing setup` with the same passphrase cleared the
    replay table, and a frame from the last minute was accepted once more."""
    hub = hub_with(KEY)
    s = GcsSession(hub, 0.0)
    m = client(KEY)
    first = param_set(m, value=40.0)
    s.receive(first, 0.0)
    s.receive(param_set(m, value=30.0), 0.1)
    hub.signing.set_key(KEY, signing_timestamp(T0))
    s.receive(first, 0.2)
    assert hub.params["WP_RADIUS"] == 30.0 and hub.signing.counts.refused_replay == 1


def test_the_replay_table_outlives_a_restart(tmp_path):
    """A frame captured in the minute before a restart was a 'new stream' within the window after
    it; the saved table (timestamp and each stream's last) closes that, for the same key only."""
    from autopilot.persistence import load_signing_state, save_signing_state
    hub = hub_with(KEY)
    m = client(KEY)
    captured = param_set(m, value=40.0)
    GcsSession(hub, 0.0).receive(captured, 0.0)
    GcsSession(hub, 0.0).receive(param_set(m, value=30.0), 0.1)
    path = tmp_path / "signing.state"
    save_signing_state(path, hub.signing.snapshot())
    assert os.stat(path).st_mode & 0o777 == 0o600 and KEY.hex() not in path.read_text()

    def restarted(snapshot):
        h = hub_with(KEY)
        why = h.signing.restore(snapshot, "signing.state") if snapshot is not None else None
        GcsSession(h, 0.0).receive(captured, 0.0)
        return h, why

    fresh, _ = restarted(None)  # what it was: the replay is taken as a new stream
    assert fresh.params["WP_RADIUS"] == 40.0
    restored, why = restarted(load_signing_state(path))
    assert why is None and restored.params["WP_RADIUS"] != 40.0 and restored.signing.counts.refused_replay == 1
    # a table saved under another key, or malformed, is not used, and changes nothing
    other = Signing(OTHER, T0, 0.0)
    assert "another key" in other.restore(load_signing_state(path), "signing.state")
    snap = load_signing_state(path)
    snap["streams"][0][3] = "soon"
    h = hub_with(KEY)
    before = h.signing.snapshot()
    assert "malformed" in h.signing.restore(snap, "signing.state") and h.signing.snapshot() == before
    path.write_text("{not json")
    with pytest.raises(StoreError, match="signing.state"):
        load_signing_state(path)
