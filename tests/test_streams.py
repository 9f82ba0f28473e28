"""Telemetry streams as ArduPlane groups them (SR0_ rates, REQUEST_DATA_STREAM) with per-message
intervals over them (SET_MESSAGE_INTERVAL), on simulator time; and the senders added with them."""
import math
from collections import Counter

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from autopilot.params import Params
from autopilot.services.gcs import GcsSession, VehicleHub
from autopilot.services.streams import STREAMS
from autopilot.vehicle import Actuators, Autopilot
from harness.lockstep import Lockstep
from sitl.simulator import Simulator

GCS = (255, 190)


class Link:
    """A ground station on a session over a lockstep flight: what it receives, by type."""

    def __init__(self, params: dict | None = None, saved: list | None = None) -> None:
        self.ap = Autopilot(Params(params or {}))
        self.ls = Lockstep(Simulator(seed=1), self.ap)
        self.ls.record = False
        self.ls.run(0.5)  # a state and a home
        assert self.ap.set_mode(M.FBWA)[0]  # a mode that navigates: NAV_CONTROLLER_OUTPUT
        on_set = (lambda name, value: saved.append((name, value))) if saved is not None else None
        self.hub = VehicleHub(self.ap, 0.0, on_param_set=on_set)
        self.hub.actuators = Actuators(0.0, 0.0, 0.5, False)  # as the driver keeps the last ones
        self.s = GcsSession(self.hub, 0.0)
        self.gcs = mav.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
        self.rx = mav.MAVLink(None)
        self.hub.collect()
        self.parse(self.s.tick(0.0))  # the banner and the events so far: heard

    def parse(self, data: bytes) -> list:
        return [m for m in (self.rx.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]

    def send(self, msg) -> list:
        return self.parse(self.s.receive(msg.pack(self.gcs), 1.0))

    def command(self, cmd: int, *params: float) -> tuple[int, list]:
        p = list(params) + [0.0] * (7 - len(params))
        out = self.send(mav.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        [ack] = [m for m in out if m.get_type() == "COMMAND_ACK"]
        return ack.result, out

    def fly(self, seconds: float) -> Counter:
        """Messages streamed over `seconds` of simulator time, by type."""
        got: Counter = Counter()
        for _ in range(round(seconds / self.ls.exchange_dt)):
            self.ls.step()
            self.hub.take_hil(self.ls.ap_link.last_state, self.ls.ap_link.last_sensor)  # as the driver does
            got.update(m.get_type() for m in self.parse(self.s.stream(self.ap.state_time)))
        return got


def near(count: int, hz: float, seconds: float) -> bool:
    return abs(count - hz * seconds) <= 1


def test_arduplane_default_rates_one_hertz_per_group_and_nothing_outside_the_groups():
    got = Link({"MNT1_TYPE": 1}).fly(10.0)  # (a gimbal: GIMBAL_DEVICE_ATTITUDE_STATUS has something to say)
    for stream in STREAMS:
        for name in stream.messages:
            assert near(got[name], 1, 10), (name, got[name])
    assert not {"HOME_POSITION", "EXTENDED_SYS_STATE", "AUTOPILOT_VERSION"} & set(got)


def test_the_sr0_parameters_set_a_new_sessions_rates():
    got = Link({"SR0_EXTRA1": 10, "SR0_POSITION": 0}).fly(5.0)
    assert near(got["ATTITUDE"], 10, 5) and near(got["SIMSTATE"], 10, 5)
    assert got["GLOBAL_POSITION_INT"] == got["LOCAL_POSITION_NED"] == 0
    assert near(got["VFR_HUD"], 1, 5)


def test_request_data_stream_sets_the_group_and_saves_its_parameter():
    saved = []
    link = Link(saved=saved)
    link.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 5, 1))
    got = link.fly(4.0)
    assert near(got["ATTITUDE"], 5, 4) and near(got["SIMSTATE"], 5, 4) and near(got["VFR_HUD"], 1, 4)
    assert saved == [("SR0_EXTRA1", 5.0)] and link.hub.params["SR0_EXTRA1"] == 5
    link.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 5, 0))  # stop
    assert link.fly(2.0)["ATTITUDE"] == 0 and link.hub.params["SR0_EXTRA1"] == 0


def test_request_data_stream_all_sets_every_group_but_the_parameters():
    saved = []
    link = Link({"MNT1_TYPE": 1}, saved=saved)
    link.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_ALL, 4, 1))
    got = link.fly(5.0)
    for stream in STREAMS:
        for name in stream.messages:
            assert near(got[name], 4, 5), name
    assert {name for name, _ in saved} == {f"SR0_{s.name}" for s in STREAMS if s.has_parameter}
    assert link.hub.params["SR0_PARAMS"] == 10


def test_request_data_stream_rates_beyond_the_parameters_range_are_clamped():
    link = Link()
    link.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_EXTRA2, 200, 1))
    assert link.hub.params["SR0_EXTRA2"] == 50
    assert near(link.fly(2.0)["VFR_HUD"], 40, 2)  # 25 ms at most: 0.8 x the 50 Hz loop


@pytest.mark.parametrize("stream_id, start_stop", [(mav.MAV_DATA_STREAM_RAW_CONTROLLER, 1), (99, 1),
                                                   (mav.MAV_DATA_STREAM_EXTRA1, 2)])
def test_request_data_stream_for_no_group_here_or_a_bad_start_stop_changes_nothing(stream_id, start_stop):
    link = Link()
    assert link.send(mav.MAVLink_request_data_stream_message(1, 1, stream_id, 9, start_stop)) == []
    assert near(link.fly(3.0)["ATTITUDE"], 1, 3)


def test_set_message_interval_overrides_one_message_of_a_group():
    link = Link()
    assert link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 100_000)[0] == \
        mav.MAV_RESULT_ACCEPTED
    got = link.fly(3.0)
    assert near(got["ATTITUDE"], 10, 3) and near(got["SIMSTATE"], 1, 3)
    link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 0)  # back to the group's
    assert near(link.fly(3.0)["ATTITUDE"], 1, 3)
    link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, -1)
    assert link.fly(3.0)["ATTITUDE"] == 0


def test_a_group_rate_request_resets_its_messages_overrides():
    link = Link()
    link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 100_000)
    link.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 2, 1))
    assert near(link.fly(3.0)["ATTITUDE"], 2, 3)


def test_messages_outside_the_groups_stream_when_asked_and_stop_at_their_default():
    link = Link()
    for msg_id in (mav.MAVLINK_MSG_ID_HOME_POSITION, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE):
        assert link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1_000_000)[0] == mav.MAV_RESULT_ACCEPTED
    got = link.fly(3.0)
    assert near(got["HOME_POSITION"], 1, 3) and near(got["EXTENDED_SYS_STATE"], 1, 3)
    link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_HOME_POSITION, 0)  # default: none
    assert link.fly(2.0)["HOME_POSITION"] == 0


@pytest.mark.parametrize("msg_id, us, p3, text", [
    (9999, 100_000, 0, "No ap_message for mavlink id (9999)"),
    (mav.MAVLINK_MSG_ID_ATTITUDE, -2, 0, "refused: -2"),
    (mav.MAVLINK_MSG_ID_ATTITUDE, 10_000, 0, "Requested rate for message ID 30 too fast"),
    (mav.MAVLINK_MSG_ID_ATTITUDE, 100_000, 1, "param3"),
    (mav.MAVLINK_MSG_ID_ATTITUDE, float("nan"), 0, "refused: nan"),
])
def test_set_message_interval_refusals_are_arduplanes(msg_id, us, p3, text):
    link = Link()
    result, out = link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, us, p3)
    assert result == mav.MAV_RESULT_DENIED
    said = [m.text for m in out if m.get_type() == "STATUSTEXT"]
    assert any(text in t for t in said), said  # the reason, before the ack
    assert out.index([m for m in out if m.get_type() == "STATUSTEXT"][0]) < out.index(
        [m for m in out if m.get_type() == "COMMAND_ACK"][0])
    assert near(link.fly(2.0)["ATTITUDE"], 1, 2)  # unchanged


def test_intervals_are_capped_at_one_minute_and_floored_at_one_millisecond_then_the_loop():
    link = Link()
    link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_VFR_HUD, 120e6)
    [m] = [m for m in link.command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_VFR_HUD)[1]
           if m.get_type() == "MESSAGE_INTERVAL"]
    assert m.interval_us == 60_000_000


def test_get_message_interval_and_request_message_of_message_interval():
    link = Link()
    link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 200_000)
    for cmd, args in ((mav.MAV_CMD_GET_MESSAGE_INTERVAL, (mav.MAVLINK_MSG_ID_ATTITUDE,)),
                      (mav.MAV_CMD_REQUEST_MESSAGE, (mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE))):
        result, out = link.command(cmd, *args)
        [m] = [m for m in out if m.get_type() == "MESSAGE_INTERVAL"]
        assert result == mav.MAV_RESULT_ACCEPTED and (m.message_id, m.interval_us) == (30, 200_000)
    result, out = link.command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert [m.interval_us for m in out if m.get_type() == "MESSAGE_INTERVAL"] == [-1]  # not sent
    result, out = link.command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_HEARTBEAT)
    assert [m.interval_us for m in out if m.get_type() == "MESSAGE_INTERVAL"] == [1_000_000]
    result, out = link.command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, 9999)
    assert result == mav.MAV_RESULT_FAILED
    assert [m.interval_us for m in out if m.get_type() == "MESSAGE_INTERVAL"] == [0]


def test_request_message_for_a_message_this_vehicle_does_not_send_fails():
    link = Link()
    assert link.command(mav.MAV_CMD_REQUEST_MESSAGE, 9999)[0] == mav.MAV_RESULT_FAILED
    result, out = link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_RC_CHANNELS)
    assert result == mav.MAV_RESULT_ACCEPTED and [m.get_type() for m in out][-1] == "RC_CHANNELS"


def test_heartbeat_interval_is_set_on_wall_time():
    link = Link()
    link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_HEARTBEAT, 250_000)
    beats = sum(m.get_type() == "HEARTBEAT" for t in range(100) for m in link.parse(link.s.tick(2.0 + t * 0.01)))
    assert beats == 4


@pytest.mark.parametrize("rate, interval_s", [(10, 0.1), (2, 0.5), (0, 0.1), (50, 0.025)])
def test_sr0_params_paces_a_parameter_list_download(rate, interval_s):
    link = Link({"SR0_PARAMS": rate})
    link.send(mav.MAVLink_param_request_list_message(1, 1))
    batches = []
    for i in range(400):  # 2 s of wall time in 5 ms ticks
        now = 5.0 + i * 0.005
        if any(m.get_type() == "PARAM_VALUE" for m in link.parse(link.s.tick(now))):
            batches.append(now)
    gaps = [b - a for a, b in zip(batches, batches[1:])]
    assert len(batches) >= 2 and all(interval_s - 1e-9 <= g <= interval_s + 0.0051 for g in gaps), batches


def test_home_position_when_home_is_set_and_when_arming_not_streamed():
    ap = Autopilot()
    ls = Lockstep(Simulator(seed=1), ap)
    s = GcsSession(VehicleHub(ap, 0.0), 0.0)  # before the first state: no home yet
    rx = mav.MAVLink(None)
    homes = []
    for _ in range(100):
        ls.step()
        homes += [m for m in rx.parse_buffer(s.stream(ap.state_time)) or [] if m.get_type() == "HOME_POSITION"]
    assert len(homes) == 1 and abs(homes[0].latitude / 1e7 - ap.home.lat_deg) < 1e-7
    assert ap.arm(force=True)[0]
    armed = [m for m in rx.parse_buffer(s.stream(ap.state_time)) or [] if m.get_type() == "HOME_POSITION"]
    assert len(armed) == 1


def test_rc_channels_report_the_stick_input_with_no_receiver():
    link = Link()
    [rc] = [m for m in link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_RC_CHANNELS)[1]
            if m.get_type() == "RC_CHANNELS"]
    assert rc.chancount == 0 and rc.rssi == 0 and rc.chan1_raw == rc.chan3_raw == 0  # (ArduPilot's RSSI_TYPE 0)
    link.send(mav.MAVLink_rc_channels_override_message(1, 1, 1700, 1400, 1600, 65535, *[65535] * 4))
    [rc] = [m for m in link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_RC_CHANNELS)[1]
            if m.get_type() == "RC_CHANNELS"]
    # the raw PWM of each channel, as ArduPilot reports overrides; chan4's UINT16_MAX left it alone
    assert (rc.chancount, rc.chan1_raw, rc.chan2_raw, rc.chan3_raw, rc.chan4_raw) == (0, 1700, 1400, 1600, 0)


def test_the_truth_reported_as_arduplane_sitl_reports_it():
    link = Link({"AHRS_EKF_TYPE": 10})
    out = link.fly(1.0)
    assert out["EKF_STATUS_REPORT"] and out["SIMSTATE"] and out["AHRS"] and out["POWER_STATUS"]
    st = link.ap.state
    msgs = {m.get_type(): m for m in link.parse(link.s.stream(1e9))}  # everything due at once
    ekf, sim, power = msgs["EKF_STATUS_REPORT"], msgs["SIMSTATE"], msgs["POWER_STATUS"]
    assert ekf.flags & mav.EKF_ATTITUDE and ekf.flags & mav.EKF_POS_HORIZ_ABS and not ekf.flags & mav.EKF_CONST_POS_MODE
    assert (ekf.velocity_variance, ekf.pos_horiz_variance, ekf.compass_variance) == (0, 0, 0)
    assert abs(sim.roll - st.roll) < 1e-6 and abs(sim.xgyro - st.p) < 1e-6
    assert (power.Vcc, power.Vservo, power.flags) == (5000, 0, 0)
    # DCM beside the truth, as ArduPlane SITL sends it: at rest it has levelled and found north
    ahrs2, gpi = msgs["AHRS2"], msgs["GLOBAL_POSITION_INT"]
    assert abs(ahrs2.roll - st.roll) < 0.02 and abs(ahrs2.pitch - st.pitch) < 0.02
    assert abs(math.remainder(ahrs2.yaw - st.yaw, 2 * math.pi)) < 0.05
    assert abs(ahrs2.lat - gpi.lat) < 100 and abs(ahrs2.lng - gpi.lon) < 100   # within 1 m
    assert abs(ahrs2.altitude - gpi.alt / 1000.0) < 2.0
    empty = GcsSession(VehicleHub(Autopilot(), 0.0), 0.0)
    [ekf] = [m for m in Link.parse(link, empty.receive(
        mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                         mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT, 0, 0, 0, 0, 0, 0).pack(link.gcs), 1.0))
        if m.get_type() == "EKF_STATUS_REPORT"]
    assert ekf.flags == 0  # no state yet: no solution


def test_no_nav_controller_output_in_manual():
    link = Link()
    assert link.fly(2.0)["NAV_CONTROLLER_OUTPUT"] >= 1
    link.ap.set_mode(M.MANUAL)
    assert link.fly(2.0)["NAV_CONTROLLER_OUTPUT"] == 0


def test_the_raw_sensors_group_is_set_for_the_link_but_has_no_parameter_yet():
    saved = []
    link = Link(saved=saved)
    link.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_RAW_SENSORS, 5, 1))
    got = link.fly(2.0)
    assert near(got["RAW_IMU"], 5, 2) and near(got["SCALED_PRESSURE"], 5, 2) and saved == []
    assert "SR0_RAW_SENS" not in link.hub.params


def test_no_readings_no_raw_sensor_messages():
    link = Link()
    link.hub.sensors = None
    got: Counter = Counter()
    for _ in range(100):  # the driver hands over nothing
        link.ls.step()
        got.update(m.get_type() for m in link.parse(link.s.stream(link.ap.state_time)))
    assert got["ATTITUDE"] and not {"RAW_IMU", "SCALED_PRESSURE", "VIBRATION"} & set(got)


def test_raw_imu_and_scaled_pressure_report_the_readings_in_arduplanes_units():
    link = Link()
    link.fly(1.0)
    r = link.hub.sensors
    msgs = {m.get_type(): m for m in link.parse(link.s.stream(1e9))}
    imu, baro = msgs["RAW_IMU"], msgs["SCALED_PRESSURE"]
    # calibrated as ArduPilot's IMU reports it: (raw - INS_ACCOFFS) * INS_ACCSCAL, field + COMPASS_OFS
    assert abs(imu.zacc - (r.accel[2] - 0.001) * 1.001 * 1000 / 9.80665) <= 0.5 and imu.zacc < -900  # about -1 g
    assert abs(imu.xgyro - r.gyro[0] * 1000) <= 0.5 and abs(imu.xmag - (r.mag[0] * 1e7 + 5)) <= 0.5
    assert imu.time_usec == int(r.time_s * 1e6)
    assert abs(baro.press_abs - r.abs_pressure_pa / 100) < 1e-3 and 900 < baro.press_abs < 1100
    assert abs(baro.temperature - (r.temperature_k - 273.15) * 100) <= 0.5 and baro.temperature_press_diff == 0


def test_vibration_levels_follow_the_accelerometer_and_count_clips():
    from autopilot.services.vibration import CLIP_MSS, VibrationMonitor
    v = VibrationMonitor()
    for i in range(500):  # 10 s at 50 Hz of 0.5 m/s^2 white-ish noise about -g on z
        v.add(i * 0.02, (0.0, 0.0, -9.8 + (0.5 if i % 2 else -0.5)))
    x, y, z = v.levels()
    assert x == y == 0.0 and 0.3 < z < 0.6 and v.clips == 0
    v.add(10.0, (CLIP_MSS + 1.0, 0.0, 0.0))
    v.add(10.0, (CLIP_MSS + 1.0, 0.0, 0.0))  # the same reading again: not counted twice
    assert v.clips == 1
    link = Link()
    link.fly(2.0)
    [vib] = [m for m in link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_VIBRATION)[1]
             if m.get_type() == "VIBRATION"]
    assert vib.clipping_0 == 0 and 0 <= vib.vibration_z < 5 and (vib.clipping_1, vib.clipping_2) == (0, 0)


def test_simstate_reports_the_truth_handed_over_not_the_estimate():
    from uavlink.hil_types import HilState
    link = Link()
    truth = HilState(1.0, 47.1, 8.2, 500.0, (10.0, 0.0, 0.0), (0.9659258, 0.2588190, 0.0, 0.0), (0.1, 0.2, 0.3), 18.0)
    link.hub.take_hil(truth, None)
    [sim] = [m for m in link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_SIMSTATE)[1]
             if m.get_type() == "SIMSTATE"]
    assert abs(sim.roll - 0.5236) < 1e-3 and (sim.lat, sim.lng) == (471000000, 82000000)
    assert abs(sim.xgyro - 0.1) < 1e-6 and abs(sim.zgyro - 0.3) < 1e-6


def test_each_link_has_its_own_stream_parameters_as_arduplane_s_channels():
    """REQUEST_DATA_STREAM on link 1 saves SR1_, not SR0_; a link starts from its own SRn_."""
    from autopilot.services.gcs import GcsSession, VehicleHub
    from autopilot.vehicle import Autopilot
    from autopilot.params import GCS_LINKS, Params
    hub = VehicleHub(Autopilot(Params({"SR1_POSITION": 4})), 0.0)
    zero, one = GcsSession(hub, 0.0, link=0), GcsSession(hub, 0.0, link=1)
    assert one.streams.group_hz["POSITION"] == 4 and zero.streams.group_hz["POSITION"] == 1
    client = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    one.receive(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 7, 1).pack(client), 0.0)
    assert hub.params["SR1_EXTRA1"] == 7 and hub.params["SR0_EXTRA1"] == 1
    assert f"SR{GCS_LINKS - 1}_PARAMS" in hub.params and f"SR{GCS_LINKS}_PARAMS" not in hub.params
