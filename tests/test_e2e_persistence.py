"""Persistence across restarts of the real processes: parameters and the stored mission, fence and
rally come back exactly; a corrupt or hand-edited file is refused with a message naming it, and
the autopilot starts on defaults (it says so to every ground station that connects)."""
import os
import signal
import time

from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.mission import FENCE, MISSION, RALLY
from gcs_tools.client import Client
from harness.plan import fence_box, rally_point, square
from harness.stack import Stack, free_port
from sitl.simulator import DEFAULT_HOME


def start(state, **kw):
    udp, hil = free_port(), free_port()
    st = Stack("max", [f"udpin:127.0.0.1:{udp}"], [], str(state), hil_port=hil, quiet=True, **kw)
    return st, Client(f"udpout:127.0.0.1:{udp}")


def plans():
    fence = fence_box(DEFAULT_HOME, -400, -400, 800, 400)
    rally = [rally_point(DEFAULT_HOME, 150, 50, 80.0)]
    return {MISSION: list(square(DEFAULT_HOME, laps=3)), FENCE: fence, RALLY: rally}


def test_parameters_and_plans_survive_a_restart(tmp_path):
    state = tmp_path / "state"
    st, c = start(state)
    try:
        assert c.set_param("WP_RADIUS", 31.5) == 31.5 and c.set_param("FS_GCS_ENABL", 1) == 1
        for kind, items in plans().items():
            assert c.upload(items, kind) == mav.MAV_MISSION_ACCEPTED
        before = c.params()
        stored = {k: c.download(k) for k in (MISSION, FENCE, RALLY)}
    finally:
        c.close()
        st.stop()
    st, c = start(state)
    try:
        assert c.params() == before
        for kind in (MISSION, FENCE, RALLY):
            back = c.download(kind)
            if kind == MISSION:  # seq 0 is the restarted vehicle's home (ArduPilot's), the rest as stored
                h0, h1 = stored[kind][0], back[0]
                assert abs(h1.lat_deg - h0.lat_deg) < 5e-5 and abs(h1.alt_m - h0.alt_m) < 3.0   # (the EKF's, GPS noise)
                back, stored[kind] = back[1:], stored[kind][1:]
            assert back == stored[kind]
    finally:
        c.close()
        st.stop()


def test_killed_while_flying_the_state_on_disk_is_whole(tmp_path):
    """SIGKILL the autopilot right after a burst of parameter sets: the file is the old or the new
    state, and the next start reads it without complaint."""
    state = tmp_path / "state"
    st, c = start(state)
    try:
        for v in range(21, 41):
            c.m.mav.param_set_send(*c.target, b"WP_RADIUS", float(v), mav.MAV_PARAM_TYPE_REAL32)
        time.sleep(0.05)
        os.kill(st.autopilot.pid, signal.SIGKILL)
    finally:
        c.close()
        st.stop()
    st, c = start(state)
    try:
        r = c.params()["WP_RADIUS"]
        assert 20.0 <= r <= 40.0
        time.sleep(1.5)
        assert not any("refused" in t for t in c.statustexts), c.statustexts
    finally:
        c.close()
        st.stop()


def test_corrupt_files_are_refused_by_name_and_defaults_used(tmp_path):
    state = tmp_path / "state"
    state.mkdir()
    (state / "params.parm").write_text("WP_RADIUS 25\nRTL_ALTITUDE banana\n")  # hand-edited, wrong
    (state / "plans.json").write_text('{"mission": [1, 2')                     # cut short
    st, c = start(state)
    try:
        assert st.alive()
        assert c.params()["WP_RADIUS"] == 20.0  # the default: nothing of the bad file applied
        assert c.download(MISSION)[0].seq == 0 and len(c.download(MISSION)) == 1  # no stored mission
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and len([t for t in c.statustexts if "refused" in t]) < 2:
            c.wait("HEARTBEAT", 1)
        texts = [t for t in c.statustexts if "refused" in t]
        assert any("params.parm refused" in t for t in texts), c.statustexts
        assert any("plans.json refused" in t for t in texts), c.statustexts
        # the bad file is left as it was, for the user to fix, until something is saved
        assert "banana" in (state / "params.parm").read_text()
    finally:
        c.close()
        st.stop()
