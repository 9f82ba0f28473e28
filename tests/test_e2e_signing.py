"""MAVLink 2 signing between the processes and pymavlink clients: a signed client flies a mission;
an unsigned one, one with the wrong key and a replayed signed frame are refused and counted,
while telemetry still reaches everyone."""
import json
import math
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from autopilot.services.signing import key_from_passphrase
from gcs_tools.client import Client, ClientError, load_key
from harness.plan import square
from harness.stack import Stack, free_port
from sitl.simulator import DEFAULT_HOME

PASSPHRASE = "a long and secret passphrase"


@pytest.fixture(scope="module")
def signed_stack(tmp_path_factory):
    d = tmp_path_factory.mktemp("signing")
    keyfile = d / "key.txt"
    keyfile.write_text(PASSPHRASE + "\n")
    keyfile.chmod(0o600)
    udp, hil = free_port(), free_port()
    stats = d / "stats.json"
    st = Stack("max", [f"udpin:127.0.0.1:{udp}"], [], str(d / "state"), hil_port=hil, quiet=True,
               autopilot_args=["--signing-key", str(keyfile), "--stats", str(stats)])
    info = {"udp": udp, "key": load_key(str(keyfile)), "stats": stats, "stack": st}
    # The tests compare the vehicle before and after: start once it has its state and home (a
    # mission downloaded before the first HIL frame is empty, after it holds home as seq 0).
    c = Client(f"udpout:127.0.0.1:{udp}", signing_key=info["key"])
    # ArduPilot sends HOME_POSITION when home is set and when it arms, not in a stream: ask
    c.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert c.wait("HOME_POSITION", 20) is not None
    c.close()
    yield info
    st.stop()


def test_key_file_passphrase_is_mavproxys_hash(signed_stack):
    assert signed_stack["key"] == key_from_passphrase(PASSPHRASE)


def test_unsigned_and_wrong_key_clients_are_refused_but_see_telemetry(signed_stack):
    url = f"udpout:127.0.0.1:{signed_stack['udp']}"
    owner = Client(url, signing_key=signed_stack["key"])
    before = owner.params()["WP_RADIUS"]
    mission_before = owner.download()

    for label, key in (("unsigned", None), ("wrong key", key_from_passphrase("guess"))):
        c = Client(url)  # no key: it reads the vehicle's signed frames, its own are not signed
        if key is not None:  # sign with a wrong key, still reading everything
            c.m.mav.signing.secret_key = key
            c.m.mav.signing.sign_outgoing = True
            c.m.mav.signing.timestamp = owner.m.mav.signing.timestamp
            c.m.mav.signing.allow_unsigned_callback = lambda *a: True
        assert c.wait("GLOBAL_POSITION_INT", 10) is not None, label  # telemetry flows
        c.m.mav.param_set_send(*c.target, b"WP_RADIUS", before + 7, mav.MAV_PARAM_TYPE_REAL32)
        with pytest.raises(ClientError):
            c.arm()                                   # no COMMAND_ACK: the command never got in
        with pytest.raises(ClientError):
            c.upload(list(square(DEFAULT_HOME)), timeout=4)  # no MISSION_REQUEST
        assert any("Signing:" in t and "refused" in t for t in c.statustexts), (label, c.statustexts)
        print(f"{label}: PARAM_SET, arm and mission upload refused; telemetry received")
        c.close()
    assert owner.params()["WP_RADIUS"] == before
    assert not owner.latest("HEARTBEAT").base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert owner.download() == mission_before
    owner.close()


def test_a_replayed_signed_frame_is_refused(signed_stack):
    url = f"udpout:127.0.0.1:{signed_stack['udp']}"
    owner = Client(url, signing_key=signed_stack["key"])
    frame = mav.MAVLink_param_set_message(*owner.target, b"WP_LOITER_RAD", 77.0,
                                          mav.MAV_PARAM_TYPE_REAL32).pack(owner.m.mav)
    spy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # a captured frame, re-sent from elsewhere
    spy.sendto(frame, ("127.0.0.1", signed_stack["udp"]))
    deadline = time.monotonic() + 5
    while owner.params()["WP_LOITER_RAD"] != 77.0 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert owner.params()["WP_LOITER_RAD"] == 77.0  # the frame itself is good: it got in once
    assert owner.set_param("WP_LOITER_RAD", 60.0) == 60.0
    for _ in range(3):
        spy.sendto(frame, ("127.0.0.1", signed_stack["udp"]))
    time.sleep(1.0)
    assert owner.params()["WP_LOITER_RAD"] == 60.0
    spy.close()
    owner.close()


def test_signed_client_flies_a_mission(signed_stack):
    c = Client(f"udpout:127.0.0.1:{signed_stack['udp']}", signing_key=signed_stack["key"])
    assert c.last_heartbeat._signed  # the vehicle signs what it sends
    items = list(square(DEFAULT_HOME, side=250))
    assert c.upload(items) == mav.MAV_MISSION_ACCEPTED
    assert len(c.download()) == len(items)
    assert c.set_mode(M.AUTO) == mav.MAV_RESULT_ACCEPTED and c.arm() == mav.MAV_RESULT_ACCEPTED
    reached = set()
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and 3 not in reached:
        msg = c.wait("MISSION_ITEM_REACHED", 5.0)
        if msg is not None:
            reached.add(msg.seq)
    assert {1, 2, 3} <= reached, (sorted(reached), c.statustexts[-5:])
    assert c.set_mode(M.RTL) == mav.MAV_RESULT_ACCEPTED
    c.close()


def test_ground_tools_sign_with_the_global_option(signed_stack, tmp_path):
    import subprocess
    import sys
    keyfile = tmp_path / "k.hex"
    keyfile.write_text(signed_stack["key"].hex() + "\n")  # the same key, as 64 hex digits
    url = f"udpout:127.0.0.1:{signed_stack['udp']}"

    def gcs(*args):
        p = subprocess.run([sys.executable, "-m", "gcs_tools", *args], capture_output=True, text=True, timeout=60)
        return p.returncode, p.stdout + p.stderr
    rc, out = gcs("--signing-key", str(keyfile), "param", "set", "WP_LOITER_RAD", "65", "--connect", url)
    assert rc == 0 and "WP_LOITER_RAD = 65" in out, out
    rc, out = gcs("param", "set", "WP_LOITER_RAD", "70", "--connect", url)  # unsigned: no answer
    assert rc != 0, out
    rc, out = gcs("--signing-key", str(keyfile), "param", "get", "WP_LOITER_RAD", "--connect", url)
    assert rc == 0 and "65" in out, out
    rc, out = gcs("--signing-key", str(tmp_path / "missing"), "param", "list", "--connect", url)
    assert rc == 2 and "missing" in out


def test_refusals_are_counted_in_the_stats(signed_stack):
    """Last in this module: stops the stack and reads the --stats it writes on exit."""
    st = signed_stack["stack"]
    st.stop()
    stats = json.loads(signed_stack["stats"].read_text())
    sig = stats["signing"]
    print("signing counters:", sig)
    assert sig["enabled"] and sig["signed"] > 20
    assert sig["refused_unsigned"] >= 3 and sig["refused_bad_signature"] >= 3 and sig["refused_replay"] >= 3
    assert {"PARAM_SET", "COMMAND_LONG", "MISSION_COUNT"} <= set(sig["refused_types"])
    assert not math.isnan(stats["period_p50_ms"])


def test_setup_signing_rotates_a_stored_key_which_survives_a_restart(tmp_path):
    """A key kept in STATE_DIR/signing.key (not --signing-key) is rotated by a signed SETUP_SIGNING,
    stored atomically with 0600, and is the key after a restart."""
    import os
    from autopilot.services.signing import signing_timestamp
    state = tmp_path / "state"
    state.mkdir()
    old, new = key_from_passphrase("old"), key_from_passphrase("new")
    (state / "signing.key").write_text(old.hex() + "\n")
    os.chmod(state / "signing.key", 0o600)

    def stack():
        udp, hil = free_port(), free_port()
        st = Stack("max", [f"udpin:127.0.0.1:{udp}"], [], str(state), hil_port=hil, quiet=True)
        return st, f"udpout:127.0.0.1:{udp}"
    st, url = stack()
    try:
        c = Client(url, signing_key=old)
        c.m.mav.setup_signing_send(*c.target, list(new), signing_timestamp(time.time()))
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and (state / "signing.key").read_text().strip() != new.hex():
            time.sleep(0.1)
        assert (state / "signing.key").read_text().strip() == new.hex()
        assert os.stat(state / "signing.key").st_mode & 0o777 == 0o600
        c.close()
    finally:
        st.stop()
    st, url = stack()
    try:
        with pytest.raises(ClientError):
            Client(url, signing_key=old, timeout=3)  # the vehicle's frames no longer verify
        c = Client(url, signing_key=new)
        assert c.set_param("WP_RADIUS", 27.0) == 27.0
        c.close()
    finally:
        st.stop()


def test_a_frame_captured_before_a_restart_is_refused_after_it(tmp_path):
    """The replay table is saved at shutdown (and every 10 s) in STATE_DIR/signing.state: a signed
    frame captured in the minute before a restart is not a new stream after it."""
    state = tmp_path / "state"
    key = key_from_passphrase("restart")
    keyfile = tmp_path / "key.hex"
    keyfile.write_text(key.hex() + "\n")
    keyfile.chmod(0o600)

    def stack():
        udp, hil = free_port(), free_port()
        st = Stack("max", [f"udpin:127.0.0.1:{udp}"], [], str(state), hil_port=hil, quiet=True,
                   autopilot_args=["--signing-key", str(keyfile)])
        return st, udp
    st, udp = stack()
    try:
        owner = Client(f"udpout:127.0.0.1:{udp}", signing_key=key)
        captured = mav.MAVLink_param_set_message(*owner.target, b"WP_LOITER_RAD", 77.0,
                                                 mav.MAV_PARAM_TYPE_REAL32).pack(owner.m.mav)
        owner.m.write(captured)  # sent, and seen by whoever listens
        deadline = time.monotonic() + 5
        while owner.params()["WP_LOITER_RAD"] != 77.0 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert owner.set_param("WP_LOITER_RAD", 60.0) == 60.0
        owner.close()
    finally:
        st.stop()
    saved = json.loads((state / "signing.state").read_text())
    assert saved["streams"] and key.hex() not in json.dumps(saved)
    st, udp = stack()
    try:
        spy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(3):
            spy.sendto(captured, ("127.0.0.1", udp))
        time.sleep(1.0)
        spy.close()
        owner = Client(f"udpout:127.0.0.1:{udp}", signing_key=key)
        assert owner.params()["WP_LOITER_RAD"] == 60.0
        owner.close()
    finally:
        st.stop()
