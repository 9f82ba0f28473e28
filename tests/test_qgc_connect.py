"""QGroundControl's connect, replayed against the two real programs, in QGroundControl's order
and with its messages, and its ArduPlane setup checks re-implemented from its source
(mavlink/qgroundcontrol), so that nothing QGroundControl needs is found missing:

1. APMFirmwarePlugin::initializeStreamRates (src/FirmwarePlugin/APM/APMFirmwarePlugin.cc), run
   when the vehicle is created: REQUEST_DATA_STREAM per group at QGC's default rates
   (src/Settings/APMMavlinkStreamRate.SettingsGroup.json) and SET_MESSAGE_INTERVAL of
   HOME_POSITION and EXTENDED_SYS_STATE at 1 Hz;
2. InitialConnectStateMachine (src/Vehicle/InitialConnectStateMachine.cc): REQUEST_MESSAGE
   AUTOPILOT_VERSION; PROTOCOL_VERSION (older QGC); AVAILABLE_MODES (StandardModes::request,
   index 1); component information (COMPONENT_METADATA); the parameters, MAVFTP
   @PARAM/param.pck?withdefaults=1 first (ParameterManager); mission, fence, rally downloads.

Waits for messages, never sleeps: the module takes well under 30 s on a loaded machine."""
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from gcs_tools.client import Client
from harness.stack import udp_and_tcp

pytestmark = pytest.mark.slow  # two processes

AVAILABLE_MODES, COMPONENT_METADATA, COMPONENT_INFORMATION, PROTOCOL_VERSION = 435, 397, 395, 300
AP_PARAM_INT8, AP_PARAM_INT16, AP_PARAM_INT32, AP_PARAM_FLOAT = 1, 2, 3, 4

# ArduPlaneFirmwarePlugin.cc: the mode names QGC shows, by ArduPlane's custom_mode (APMPlaneMode).
QGC_PLANE_MODES = {0: "Manual", 1: "Circle", 2: "Stabilize", 3: "Training", 4: "Acro", 5: "FBW A",
                   6: "FBW B", 7: "Cruise", 8: "Autotune", 10: "Auto", 11: "RTL", 12: "Loiter",
                   13: "Takeoff", 14: "Avoid ADSB", 15: "Guided", 16: "Initializing",
                   17: "QuadPlane Stabilize", 18: "QuadPlane Hover", 19: "QuadPlane Loiter",
                   20: "QuadPlane Land", 21: "QuadPlane RTL", 22: "QuadPlane AutoTune",
                   23: "QuadPlane Acro", 24: "Thermal", 25: "Loiter to QLand", 26: "Autoland"}

# APMMavlinkStreamRate.SettingsGroup.json defaults, as initializeStreamRates sends them.
QGC_STREAM_RATES = {mav.MAV_DATA_STREAM_RAW_SENSORS: 2, mav.MAV_DATA_STREAM_EXTENDED_STATUS: 2,
                    mav.MAV_DATA_STREAM_RC_CHANNELS: 2, mav.MAV_DATA_STREAM_POSITION: 3,
                    mav.MAV_DATA_STREAM_EXTRA1: 10, mav.MAV_DATA_STREAM_EXTRA2: 10,
                    mav.MAV_DATA_STREAM_EXTRA3: 3}


@pytest.fixture(scope="module")
def qgc(tmp_path_factory):
    st, udp, _tcp = udp_and_tcp("1", str(tmp_path_factory.mktemp("state")))
    # QGC's own ids: system 255, component MAV_COMP_ID_MISSIONPLANNER (190), as the Client's
    c = Client(f"udpout:127.0.0.1:{udp}", connect_timeout=60)
    try:
        c.wait_ready()
        yield c
    finally:
        c.close()
        st.stop()


def _rates_hz(c: Client, kinds: tuple[str, ...], sim_s: float) -> dict[str, float]:
    """How often each kind arrives per second of simulator time (time_boot_ms of any message
    that has one is the clock), over `sim_s` simulator seconds."""
    counts, t0, t = dict.fromkeys(kinds, 0), None, None
    while t is None or t0 is None or t - t0 < sim_s * 1000:
        m = c.wait(list(kinds) + ["ATTITUDE", "GLOBAL_POSITION_INT", "SYSTEM_TIME"], 30)
        assert m is not None, "telemetry stopped"
        if hasattr(m, "time_boot_ms"):
            t = m.time_boot_ms
            t0 = t if t0 is None else t0
        if t0 is not None and m.get_type() in counts:
            counts[m.get_type()] += 1
    return {k: n / ((t - t0) / 1000) for k, n in counts.items()}


INSTRUMENT_PANEL = ("SYS_STATUS", "GPS_RAW_INT", "ATTITUDE", "GLOBAL_POSITION_INT", "VFR_HUD",
                    "BATTERY_STATUS", "EKF_STATUS_REPORT", "VIBRATION", "RC_CHANNELS", "SERVO_OUTPUT_RAW")


def test_1_telemetry_at_arduplanes_default_rates_before_qgc_asks_for_its_own(qgc):
    """What QGC shows with "Request MAVLink streams" off, and what ArduPlane sends by default:
    every group at SR0_ 1 Hz (the parameters' group aside)."""
    rates = _rates_hz(qgc, INSTRUMENT_PANEL, 4.0)
    assert {k: r for k, r in rates.items() if not 0.6 <= r <= 1.6} == {}, rates


def test_2_vehicle_health_as_qgc_reads_sys_status(qgc):
    """Vehicle::_handleSysStatus: readyToFly is available when PREARM_CHECK is enabled and is its
    health bit; a sensor is unhealthy when enabled and not healthy (SysStatusSensorInfo).
    ArduPilot (GCS::update_sensor_status_flags): the sensors it has present, enabled and healthy;
    PREARM_CHECK present, enabled while ARMING_CHECK is not 0, healthy when armed or the checks pass."""
    s = qgc.wait("SYS_STATUS", 30)
    have = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mav.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | mav.MAV_SYS_STATUS_SENSOR_GPS
            | mav.MAV_SYS_STATUS_SENSOR_BATTERY | mav.MAV_SYS_STATUS_PREARM_CHECK)
    assert s.onboard_control_sensors_present & have == have
    assert s.onboard_control_sensors_enabled & have == have
    unhealthy = s.onboard_control_sensors_enabled & ~s.onboard_control_sensors_health
    assert unhealthy == 0, hex(unhealthy)  # ready to fly: the prearm checks pass on the ground
    ekf = qgc.wait("EKF_STATUS_REPORT", 30)
    assert ekf.flags & (mav.EKF_ATTITUDE | mav.EKF_POS_HORIZ_ABS | mav.EKF_POS_VERT_ABS)
    gps = qgc.wait("GPS_RAW_INT", 30)
    assert gps.fix_type >= mav.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible > 0
    assert qgc.wait("BATTERY_STATUS", 30).battery_remaining > 0


def test_3_initialize_stream_rates_as_qgc_does_and_get_them(qgc):
    c = qgc
    for stream, hz in QGC_STREAM_RATES.items():  # Vehicle::requestDataStream: start_stop 1
        c.m.mav.request_data_stream_send(*c.target, stream, hz, 1)
    for msg_id in (mav.MAVLINK_MSG_ID_HOME_POSITION, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE):
        assert c.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1_000_000) == mav.MAV_RESULT_ACCEPTED
    rates = _rates_hz(c, ("ATTITUDE", "VFR_HUD", "GLOBAL_POSITION_INT", "SYS_STATUS", "BATTERY_STATUS",
                          "HOME_POSITION", "EXTENDED_SYS_STATE"), 3.0)
    want = {"ATTITUDE": 10, "VFR_HUD": 10, "GLOBAL_POSITION_INT": 3, "SYS_STATUS": 2, "BATTERY_STATUS": 3,
            "HOME_POSITION": 1, "EXTENDED_SYS_STATE": 1}
    # APMFirmwarePlugin::adjustIncomingMavlinkMessage asks again for every stream if BATTERY_STATUS
    # or HOME_POSITION stops for 10 s: both must keep coming.
    assert {k: r for k, r in rates.items() if not 0.5 * want[k] <= r <= 1.6 * want[k]} == {}, rates


def test_4_autopilot_version_protocol_modes_and_component_information(qgc):
    c = qgc
    assert c.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == mav.MAV_RESULT_ACCEPTED
    v = c.wait("AUTOPILOT_VERSION", 30)
    sw = v.flight_sw_version  # _handleAutopilotVersionSuccess: version bytes, then type
    assert (sw >> 24 & 0xFF, sw >> 16 & 0xFF, sw >> 8 & 0xFF) == (4, 5, 7)
    assert sw & 0xFF == mav.FIRMWARE_VERSION_TYPE_OFFICIAL
    assert len(bytes(v.flight_custom_version).rstrip(b"\0")) == 8  # the git hash, 8 ASCII characters
    # Vehicle::_setCapabilities: what QGC reads out of them
    for cap in (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2, mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT, mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE,
                mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY, mav.MAV_PROTOCOL_CAPABILITY_FTP):
        assert v.capabilities & cap, cap
    # ArduPilot 4.5 has no PROTOCOL_VERSION, AVAILABLE_MODES or component metadata: a refusal,
    # which QGC takes as "none" and moves on (it keeps MAVLink 2 from the heartbeat's framing)
    assert c.command(mav.MAV_CMD_REQUEST_MESSAGE, PROTOCOL_VERSION) == mav.MAV_RESULT_FAILED
    assert c.command(mav.MAV_CMD_REQUEST_MESSAGE, AVAILABLE_MODES, 1) == mav.MAV_RESULT_FAILED
    for msg_id in (COMPONENT_METADATA, COMPONENT_INFORMATION):
        assert c.command(mav.MAV_CMD_REQUEST_MESSAGE, msg_id) == mav.MAV_RESULT_FAILED
    hb = c.wait("HEARTBEAT", 30, cond=lambda m: m.get_srcComponent() == 1)
    assert hb.get_msgbuf()[0] == 0xFD  # MAVLink 2 framing
    assert (hb.type, hb.autopilot) == (mav.MAV_TYPE_FIXED_WING, mav.MAV_AUTOPILOT_ARDUPILOTMEGA)


@pytest.fixture(scope="module")
def params(qgc):
    """ParameterManager's FTP path: @PARAM/param.pck?withdefaults=1 (_parseParamFile: magic
    0x671C, every parameter), {name: (AP_PARAM type, value)}."""
    from test_e2e_ground_view import _ftp_param_download
    from test_param_pck import decode_param_pck
    data = _ftp_param_download(qgc, "@PARAM/param.pck?withdefaults=1")
    num, total, got = decode_param_pck(data)
    assert data[:2] == b"\x1c\x67" and num == total == len(got)
    return {name: (t, value) for name, (t, value, _default) in got.items()}


def test_5_parameters_by_mavftp_then_mission_fence_rally(qgc, params):
    assert len(params) > 100
    # _stateRequestMission/GeoFence/RallyPoints: each download completes (home is item 0)
    assert len(qgc.download(mav.MAV_MISSION_TYPE_MISSION)) >= 1
    for kind in (mav.MAV_MISSION_TYPE_FENCE, mav.MAV_MISSION_TYPE_RALLY):
        assert isinstance(qgc.download(kind), list)


INT = (AP_PARAM_INT8, AP_PARAM_INT16, AP_PARAM_INT32)


def _reads(params, names, kind):
    missing = [n for n in names if n not in params]
    assert missing == [], f"QGC would say 'Parameters are missing from firmware': {missing}"
    wrong = [n for n in names if (params[n][0] in INT) != (kind == "int")]
    assert wrong == [], f"not {kind}: {wrong}"
    return {n: params[n][1] for n in names}


def test_6_each_apm_setup_component_reads_as_complete(params):
    """Each component's setupComplete(), re-implemented from src/AutoPilotPlugins/APM/; any false
    makes QGC say "One or more vehicle components require setup" (AutoPilotPlugin::_recalcSetupComplete)."""
    # APMAirframeComponent::setupComplete: FRAME_CLASS only if it exists (ArduPlane has none)
    assert "FRAME_CLASS" not in params
    # APMRadioComponent::setupComplete: RCMAP_* mapped (> 0) and one mapped channel's
    # MIN/MAX/TRIM off the defaults 1100/1900/1500
    maps = _reads(params, ["RCMAP_ROLL", "RCMAP_PITCH", "RCMAP_YAW", "RCMAP_THROTTLE"], "int")
    assert all(ch > 0 for ch in maps.values())
    rc = _reads(params, [f"RC{int(ch)}_{f}" for ch in maps.values() for f in ("MIN", "MAX", "TRIM")], "int")
    assert any((rc[f"RC{int(ch)}_MIN"], rc[f"RC{int(ch)}_MAX"], rc[f"RC{int(ch)}_TRIM"]) != (1100, 1900, 1500)
               for ch in maps.values())
    # the radio page (RadioComponentController) reads every channel's calibration
    _reads(params, [f"RC{n}_{f}" for n in range(1, 17)
                    for f in ("MIN", "MAX", "TRIM", "REVERSED", "DZ", "OPTION")], "int")
    # APMFlightModesComponent::setupComplete: true; its page reads FLTMODE_CH and FLTMODE1..6
    modes = _reads(params, ["FLTMODE_CH"] + [f"FLTMODE{i}" for i in range(1, 7)], "int")
    assert all(int(modes[f"FLTMODE{i}"]) in QGC_PLANE_MODES for i in range(1, 7))
    # APMSensorsComponent::compassSetupNeeded / accelSetupNeeded
    dev = _reads(params, ["COMPASS_DEV_ID", "COMPASS_DEV_ID2", "COMPASS_DEV_ID3"], "int")
    use = _reads(params, ["COMPASS_USE", "COMPASS_USE2", "COMPASS_USE3"], "int")
    ofs = _reads(params, [f"COMPASS_OFS{k}_{a}" for k in ("", "2", "3") for a in "XYZ"], "float")
    for k, d, u in (("", "COMPASS_DEV_ID", "COMPASS_USE"), ("2", "COMPASS_DEV_ID2", "COMPASS_USE2"),
                    ("3", "COMPASS_DEV_ID3", "COMPASS_USE3")):
        if dev[d] and use[u]:
            assert all(ofs[f"COMPASS_OFS{k}_{a}"] != 0.0 for a in "XYZ"), f"compass {k or 1} needs calibration"
    acc = _reads(params, ["INS_ACCOFFS_X", "INS_ACCOFFS_Y", "INS_ACCOFFS_Z"], "float")
    assert any(v != 0.0 for v in acc.values()), "accelerometer needs calibration"
    # APMPowerComponent::setupComplete (QGC 4.x): BATT_CAPACITY != 0; its page reads BATT_MONITOR
    power = _reads(params, ["BATT_CAPACITY", "BATT_MONITOR"], "int")
    assert power["BATT_CAPACITY"] != 0 and power["BATT_MONITOR"] != 0
    # APMSafetyComponent::setupComplete: true; the Plane page reads the throttle failsafe, the
    # arming checks and the return altitude (RTL_ALTITUDE from 4.5 on, APMSafetyComponent.qml)
    _reads(params, ["THR_FAILSAFE", "THR_FS_VALUE", "ARMING_CHECK"], "int")
    _reads(params, ["RTL_ALTITUDE"], "float")


def test_7_mode_names_and_mode_changes_as_qgc_sends_them(qgc):
    c = qgc
    assert set(M.NAMES) <= set(QGC_PLANE_MODES)  # every mode the vehicle has, QGC names
    hb = c.wait("HEARTBEAT", 30, cond=lambda m: m.get_srcComponent() == 1)
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # APMFirmwarePlugin::flightMode needs it
    start = hb.custom_mode
    try:
        # Vehicle::setFlightMode: COMMAND_LONG MAV_CMD_DO_SET_MODE (CUSTOM_MODE_ENABLED, custom_mode)
        # where the plugin says MAV_CMD_DO_SET_MODE is supported ...
        result = c.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.FBWA)
        assert result == mav.MAV_RESULT_ACCEPTED
        assert c.wait("HEARTBEAT", 30, cond=lambda m: m.get_srcComponent() == 1 and m.custom_mode == M.FBWA)
        # ... else SET_MODE, the base mode's other flags kept, CUSTOM_MODE_ENABLED set
        base = (hb.base_mode & ~mav.MAV_MODE_FLAG_DECODE_POSITION_CUSTOM_MODE) | mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        c.m.mav.set_mode_send(c.target[0], base, M.MANUAL)
        assert c.wait("HEARTBEAT", 30, cond=lambda m: m.get_srcComponent() == 1 and m.custom_mode == M.MANUAL)
    finally:
        c.set_mode(start)
