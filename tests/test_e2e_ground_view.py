"""What QGroundControl and MAVProxy see of a real ArduPlane, seen here: the two programs over
loopback and a pymavlink client, waiting for messages, never for fixed times."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.services import firmware
from gcs_tools.client import Client
from harness.stack import udp_and_tcp

pytestmark = pytest.mark.slow  # two processes: not in `make test-fast`


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    st, udp, tcp = udp_and_tcp("1", str(tmp_path_factory.mktemp("state")))
    yield st, udp, tcp
    st.stop()


@pytest.fixture
def client(stack):
    st, udp, tcp = stack
    c = Client(f"udpout:127.0.0.1:{udp}", connect_timeout=60)
    yield c
    c.close()


def _text(c: Client, text: str, timeout: float = 30.0) -> bool:
    return text in c.statustexts or c.wait("STATUSTEXT", timeout, cond=lambda m: m.text == text) is not None


def test_version_decodes_as_arduplane_4_5_7_official_with_its_capabilities(client):
    assert client.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == mav.MAV_RESULT_ACCEPTED
    v = client.wait("AUTOPILOT_VERSION", 30)
    sw = v.flight_sw_version
    assert (sw >> 24 & 0xFF, sw >> 16 & 0xFF, sw >> 8 & 0xFF) == (4, 5, 7)
    assert sw & 0xFF == mav.FIRMWARE_VERSION_TYPE_OFFICIAL
    for bit in (mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT, mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                mav.MAV_PROTOCOL_CAPABILITY_FTP):
        assert v.capabilities & bit
    assert bytes(v.flight_custom_version).decode() == firmware.git_hash() and v.uid != 0


def test_banner_is_received_after_connecting(client):
    fw, project = firmware.banner()
    assert fw.startswith("ArduPlane V4.5.7 (")
    assert _text(client, fw) and _text(client, project)


def test_banner_again_when_the_parameters_are_asked_for(client):
    client.statustexts.clear()
    client.m.mav.param_request_list_send(*client.target)
    assert _text(client, firmware.banner()[0])


def _intervals_ms(c: Client, kind: str, n: int = 6) -> list[int]:
    """The simulator-time spacing of the next n messages of a kind (time_boot_ms)."""
    times = []
    while len(times) < n:
        m = c.wait(kind, 30)
        assert m is not None, kind
        times.append(m.time_boot_ms)
    return [b - a for a, b in zip(times, times[1:])]


def test_streams_as_arduplane_groups_them_and_set_message_interval_over_a_group(client):
    c = client
    for kind in ("SYS_STATUS", "POWER_STATUS", "GPS_RAW_INT", "SERVO_OUTPUT_RAW", "RC_CHANNELS",
                 "GLOBAL_POSITION_INT", "ATTITUDE", "SIMSTATE", "AHRS2", "VFR_HUD", "AHRS", "EKF_STATUS_REPORT",
                 "BATTERY_STATUS", "SYSTEM_TIME", "WIND"):
        assert c.wait(kind, 30) is not None, kind
    c.m.mav.request_data_stream_send(*c.target, mav.MAV_DATA_STREAM_EXTRA1, 10, 1)
    try:
        assert all(80 <= dt <= 120 for dt in _intervals_ms(c, "ATTITUDE")[1:])  # 10 Hz of simulator time
        assert c.params()["SR0_EXTRA1"] == 10  # saved, as ArduPlane saves stream rates
        assert c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 500_000) == \
            mav.MAV_RESULT_ACCEPTED
        assert all(480 <= dt <= 520 for dt in _intervals_ms(c, "ATTITUDE", 4)[1:])
    finally:
        c.m.mav.request_data_stream_send(*c.target, mav.MAV_DATA_STREAM_EXTRA1, 1, 1)


def test_the_simulated_sensors_stream_as_raw_imu_scaled_pressure_and_vibration(client):
    c = client
    c.m.mav.request_data_stream_send(*c.target, mav.MAV_DATA_STREAM_RAW_SENSORS, 2, 1)
    try:
        imu = c.wait("RAW_IMU", 30)
        assert imu is not None and 900 < -imu.zacc < 1100  # resting on the ground: about 1 g, in mG
        baro = c.wait("SCALED_PRESSURE", 30)
        assert baro is not None and 950 < baro.press_abs < 1050  # hPa near sea level (home at 20 m)
        assert c.wait("VIBRATION", 30) is not None
    finally:
        c.m.mav.request_data_stream_send(*c.target, mav.MAV_DATA_STREAM_RAW_SENSORS, 0, 1)


def test_home_position_and_extended_sys_state_when_asked_as_qgroundcontrol_asks(client):
    c = client
    for msg_id in (mav.MAVLINK_MSG_ID_HOME_POSITION, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE):
        assert c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1_000_000) == mav.MAV_RESULT_ACCEPTED
    assert c.wait("HOME_POSITION", 30) is not None and c.wait("EXTENDED_SYS_STATE", 30) is not None
    assert c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100_000) == mav.MAV_RESULT_DENIED
    assert c.command(mav.MAV_CMD_REQUEST_MESSAGE, 9999) == mav.MAV_RESULT_FAILED


def _ftp_param_download(c: Client, name: str, burst_size: int = 80):
    """@PARAM/param.pck fetched with pymavlink's MAVFTP client (MAVProxy's), as bytes."""
    import logging

    from pymavlink.mavftp import MAVFTP, MAVFTPSettings
    logging.getLogger().setLevel(logging.WARNING)
    settings = MAVFTPSettings([("debug", int, 0), ("pkt_loss_tx", int, 0), ("pkt_loss_rx", int, 0),
                               ("max_backlog", int, 5), ("burst_read_size", int, burst_size),
                               ("write_size", int, 80), ("write_qsize", int, 5),
                               ("idle_detection_time", float, 3.7), ("read_retry_time", float, 1.0),
                               ("retry_time", float, 0.5)])
    ftp = MAVFTP(c.m, *c.target, settings=settings)
    got = {}
    ftp.cmd_get([name], callback=lambda fh: got.setdefault("data", fh.read()))
    ret = ftp.process_ftp_reply("OpenFileRO", timeout=30)
    assert ret.error_code == 0 and "data" in got, ret.error_code
    return got["data"]


def test_the_parameters_by_mavftp_decode_to_every_parameter_with_its_value(client):
    import struct
    import time

    from test_param_pck import decode_param_pck
    c = client
    assert c.set_param("WP_RADIUS", 31.5) == 31.5
    c.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    v = c.wait("AUTOPILOT_VERSION", 30)
    assert v.capabilities & mav.MAV_PROTOCOL_CAPABILITY_FTP  # what QGroundControl checks first

    t0 = time.monotonic()
    data = _ftp_param_download(c, "@PARAM/param.pck?withdefaults=1")
    t_ftp = time.monotonic() - t0
    t0 = time.monotonic()
    listed = c.params()
    t_list = time.monotonic() - t0

    num, total, got = decode_param_pck(data)
    assert num == total == len(listed) == len(got)
    f32 = lambda x: struct.unpack("<f", struct.pack("<f", x))[0]  # noqa: E731
    assert {name: f32(value) for name, (_, value, _) in got.items()} == {k: f32(x) for k, x in listed.items()}
    assert got["WP_RADIUS"][1:] == (31.5, 20.0)  # changed: with its default
    print(f"\nfull parameter download over UDP ({total} parameters): MAVFTP @PARAM/param.pck "
          f"{t_ftp * 1000:.0f} ms, PARAM_REQUEST_LIST {t_list * 1000:.0f} ms")
    c.set_param("WP_RADIUS", 20.0)
