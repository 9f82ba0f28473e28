"""The simulator link drops (the simulator process is stopped with SIGSTOP) while flying a mission:
the autopilot says so, reports its sensors unhealthy and its state critical; resumed (SIGCONT),
the link comes back, the sensors are healthy again and the mission goes on from where it was."""
import os
import signal
import time

from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from gcs_tools.client import Client
from harness.plan import square
from harness.stack import Stack, free_port
from sitl.simulator import DEFAULT_HOME

SENSORS = mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_GPS


def healthy(m):
    return m.onboard_control_sensors_health & SENSORS == SENSORS


def test_simulator_link_loss_is_reported_and_recovered(tmp_path):
    udp, hil = free_port(), free_port()
    st = Stack("5", [f"udpin:127.0.0.1:{udp}"], [], str(tmp_path), hil_port=hil, quiet=True)
    try:
        c = Client(f"udpout:127.0.0.1:{udp}")
        assert c.upload(list(square(DEFAULT_HOME, side=200, laps=10, land=False))) == mav.MAV_MISSION_ACCEPTED
        assert c.set_mode(M.AUTO) == mav.MAV_RESULT_ACCEPTED and c.arm() == mav.MAV_RESULT_ACCEPTED
        assert c.wait("MISSION_ITEM_REACHED", 60, cond=lambda m: m.seq == 2) is not None, c.statustexts[-5:]
        assert healthy(c.wait("SYS_STATUS", 5))

        os.kill(st.sim.pid, signal.SIGSTOP)
        stopped = time.monotonic()
        sick = c.wait("SYS_STATUS", 10, cond=lambda m: not healthy(m))
        assert sick is not None
        hb = c.wait("HEARTBEAT", 5, cond=lambda m: m.system_status == mav.MAV_STATE_CRITICAL)
        assert hb is not None and hb.custom_mode == M.AUTO and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        assert any("Simulator link lost" in t for t in c.statustexts), c.statustexts[-5:]
        print(f"link lost reported {time.monotonic() - stopped:.1f} s after SIGSTOP (FS_SIM_TIMEOUT 1 s)")
        time.sleep(max(0.0, 4.0 - (time.monotonic() - stopped)))

        os.kill(st.sim.pid, signal.SIGCONT)
        resumed = time.monotonic()
        ok = c.wait("SYS_STATUS", 10, cond=healthy)
        assert ok is not None
        assert any(t.startswith("Simulator link up after") for t in c.statustexts), c.statustexts[-5:]
        hb = c.wait("HEARTBEAT", 5, cond=lambda m: m.system_status == mav.MAV_STATE_ACTIVE)
        assert hb is not None and hb.custom_mode == M.AUTO
        # the simulator takes up real time from now (no burst to catch up): 5x real time
        a = c.latest("GLOBAL_POSITION_INT")
        time.sleep(2.0)
        b = c.latest("GLOBAL_POSITION_INT")
        rate = (b.time_boot_ms - a.time_boot_ms) / 1000.0 / 2.0
        assert 3.0 < rate < 7.0, rate
        # and the mission goes on: the next waypoints are reached
        seen = c.wait("MISSION_ITEM_REACHED", 60, cond=lambda m: m.seq in (4, 5))
        assert seen is not None, c.statustexts[-5:]
        assert not any("crash" in t for t in c.statustexts), c.statustexts
        print(f"recovered {resumed - stopped:.1f} s stop; sim rate after {rate:.1f}x; reached #{seen.seq}")
        c.close()
    finally:
        try:
            os.kill(st.sim.pid, signal.SIGCONT)
        except ProcessLookupError:
            pass
        st.stop()


def test_a_restarted_simulator_is_flown_without_restarting_the_autopilot(tmp_path):
    """The simulator process is replaced (its time starts again at zero, from another port): the
    autopilot says so, its clock runs on (telemetry time never goes back), and it flies a mission."""
    udp, hil = free_port(), free_port()
    st = Stack("max", [f"udpin:127.0.0.1:{udp}"], [], str(tmp_path), hil_port=hil, quiet=True)
    try:
        c = Client(f"udpout:127.0.0.1:{udp}")
        before = c.wait("GLOBAL_POSITION_INT", 10)
        assert before is not None
        st.restart_sim()  # the new one streams at once, from another port: refused until the link is lost
        assert c.wait("STATUSTEXT", 10, cond=lambda m: "Simulator link lost" in m.text) is not None
        assert c.wait("STATUSTEXT", 20, cond=lambda m: "Simulator restarted" in m.text) is not None
        after = c.wait("GLOBAL_POSITION_INT", 10)
        # lockstep ran tens of simulated seconds before the kill; the new simulator's are few
        assert after is not None and after.time_boot_ms > before.time_boot_ms
        assert c.upload(list(square(DEFAULT_HOME, side=200))) == mav.MAV_MISSION_ACCEPTED
        assert c.set_mode(M.AUTO) == mav.MAV_RESULT_ACCEPTED and c.arm() == mav.MAV_RESULT_ACCEPTED
        assert c.wait("MISSION_ITEM_REACHED", 60, cond=lambda m: m.seq == 2) is not None, c.statustexts[-5:]
        c.close()
    finally:
        st.stop()
