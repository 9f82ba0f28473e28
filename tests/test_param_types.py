"""Parameter types as ArduPlane declares them (AP_Int8 / AP_Int16 / AP_Int32 / AP_Float), carried
by PARAM_VALUE and param.pck and enforced by PARAM_SET.

The sample below was read from ArduPilot's source, not from this project: each name with the
declaration that makes it (file, member). Decoded with pymavlink's own param.pck reader (the one
MAVProxy's `ftp getparams` uses), not with the vehicle's code."""
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.mavftp import MAVFTP

from autopilot.params import BY_NAME, TABLE, TYPE_RANGE, ApType, Params
from autopilot.services.param_pck import Query, pack
from autopilot.services.param_service import ParamService

I8, I16, I32, F = ApType.INT8, ApType.INT16, ApType.INT32, ApType.FLOAT

ARDUPILOT = {
    # ArduPlane/Parameters.h
    "SYSID_THISMAV": I16,    # AP_Int16 sysid_this_mav
    "SYSID_MYGCS": I16,      # AP_Int16 sysid_my_gcs
    "THR_FAILSAFE": I8,      # AP_Int8 throttle_fs_enabled
    "THR_FS_VALUE": I16,     # AP_Int16 throttle_fs_value
    "FS_SHORT_ACTN": I8,     # AP_Int8 fs_action_short
    "FS_LONG_ACTN": I8,      # AP_Int8 fs_action_long
    "FS_LONG_TIMEOUT": F,    # AP_Float fs_timeout_long
    "FS_GCS_ENABL": I8,      # AP_Int8 gcs_heartbeat_fs_enabled
    "FLTMODE_CH": I8,        # AP_Int8 flight_mode_channel
    "FLTMODE1": I8, "FLTMODE6": I8,  # AP_Int8 flight_mode1 .. 6
    # libraries/AP_Vehicle/AP_FixedWing.h
    "THR_MIN": I8, "THR_MAX": I8, "TKOFF_THR_MAX": I8,  # AP_Int8 throttle_min, _max, takeoff_throttle_max
    # libraries/RC_Channel/RC_Channel.h
    "RC1_MIN": I16, "RC3_TRIM": I16, "RC16_MAX": I16,    # AP_Int16 radio_min, radio_trim, radio_max
    "RC2_REVERSED": I8,      # AP_Int8 reversed
    "RC1_DZ": I16,           # AP_Int16 dead_zone
    "RC5_OPTION": I16,       # AP_Int16 option
    "RC_OVERRIDE_TIME": F,   # RC_Channels: AP_Float _override_timeout
    # libraries/AP_RCMapper/AP_RCMapper.h
    "RCMAP_ROLL": I8, "RCMAP_THROTTLE": I8,             # AP_Int8 _ch_roll, _ch_throttle
    # libraries/SRV_Channel/SRV_Channel.h
    "SERVO1_FUNCTION": I16,  # AP_Enum16<Function> function
    "SERVO3_TRIM": I16,      # AP_Int16 servo_trim
    # libraries/GCS_MAVLink/GCS.h
    "SR0_EXTRA1": I16, "SR6_PARAMS": I16,               # AP_Int16 streamRates[]
    # libraries/AP_Arming/AP_Arming.h (4.5)
    "ARMING_CHECK": I32,     # AP_Int32 checks_to_perform
    # libraries/AP_BattMonitor/AP_BattMonitor_Params.h
    "BATT_MONITOR": I8,      # AP_Enum<Type> _type
    "BATT_CAPACITY": I32,    # AP_Int32 _pack_capacity
    "BATT_LOW_MAH": F,       # AP_Float _low_capacity
    "BATT_FS_LOW_ACT": I8,   # AP_Int8 _failsafe_low_action
    # libraries/AP_Compass/AP_Compass.h
    "COMPASS_DEV_ID": I32,   # AP_Int32 dev_id
    "COMPASS_USE": I8,       # AP_Int8 use_for_yaw
    "COMPASS_OFS_X": F,      # AP_Vector3f offset (a float per axis)
    # libraries/AP_AHRS/AP_AHRS.h
    "AHRS_ORIENTATION": I8,  # AP_Enum<Rotation> _board_orientation
    # libraries/AC_Fence/AC_Fence.h
    "FENCE_ENABLE": I8, "FENCE_ACTION": I8,             # AP_Int8 _enabled, _action
    "FENCE_ALT_MAX": F,      # AP_Float _alt_max
    # libraries/AP_Relay/AP_Relay_Params.h
    "RELAY1_FUNCTION": I8,   # AP_Enum<FUNCTION> function
    # libraries/AP_Camera/AP_Camera.h, AP_Camera_Params.h
    "CAM_AUTO_ONLY": I8,     # AP_Int8 _auto_mode_only
    "CAM_MAX_ROLL": I16,     # AP_Int16 _max_roll
    "CAM1_TYPE": I8,         # AP_Int8 type
    "CAM1_TRIGG_DIST": F,    # AP_Float trigg_dist
}

MAV_TYPE = {I8: mavlink.MAV_PARAM_TYPE_INT8, I16: mavlink.MAV_PARAM_TYPE_INT16,
            I32: mavlink.MAV_PARAM_TYPE_INT32, F: mavlink.MAV_PARAM_TYPE_REAL32}


def test_types_are_arduplanes():
    got = {name: BY_NAME[name].type for name in ARDUPILOT}
    assert got == ARDUPILOT


def test_every_integer_range_fits_its_type():
    for p in TABLE:
        if p.integer:
            lo, hi = TYPE_RANGE[p.type]
            assert lo <= p.min <= p.default <= p.max <= hi, p.name


def _service():
    return ParamService(Params(), system_id=1, component_id=1)


def _set(svc, name, value, ptype=mavlink.MAV_PARAM_TYPE_REAL32):
    msg = mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, ptype)
    return svc.handle(msg, 0.0)


@pytest.mark.parametrize("name", sorted(ARDUPILOT))
def test_param_set_and_value_round_trip_with_the_type(name):
    svc = _service()
    p = BY_NAME[name]
    value = p.max if not p.read_only else p.default
    [m] = _set(svc, name, value, MAV_TYPE[p.type])
    # over the wire and back, as a ground station reads it
    wire = mavlink.MAVLink(None).decode(bytearray(m.pack(mavlink.MAVLink(None, srcSystem=1))))
    assert (wire.param_id, wire.param_type, wire.param_value) == (name, MAV_TYPE[p.type], value)
    assert svc.params[name] == value


@pytest.mark.parametrize("name, value", [
    ("FLTMODE1", 200), ("RCMAP_ROLL", -129), ("RC1_MIN", 40000), ("SR0_EXTRA1", 70000),
    ("ARMING_CHECK", 2.0 ** 32), ("THR_MAX", 128)])
def test_set_beyond_the_type_is_refused_and_the_old_value_kept(name, value):
    svc = _service()
    old = svc.params[name]
    [m] = _set(svc, name, float(value))
    assert svc.params[name] == old and m.param_value == old
    assert m.param_type == MAV_TYPE[BY_NAME[name].type]
    assert any(name in text for _, text in svc.events)


def test_refusal_names_the_type():
    svc = _service()
    _set(svc, "FLTMODE1", 300.0)
    assert "AP_Int8" in svc.events[-1][1]


@pytest.mark.parametrize("read_size", [239, 80, 7])
def test_param_pck_types_read_by_pymavlink(read_size):
    params = Params({"FLTMODE1": 5, "RC1_MIN": 1100, "ARMING_CHECK": 64 | 256, "WP_RADIUS": 35.5,
                     "RC2_REVERSED": 1, "SR0_EXTRA1": 4})
    data = pack(params, Query(with_defaults=True), read_size)
    pdata = MAVFTP.ftp_param_decode(data)
    assert pdata is not None
    decoded = {name.decode(): (value, ptype) for name, value, ptype in pdata.params}
    assert list(decoded) == [p.name for p in TABLE]
    for p in TABLE:
        value, ptype = decoded[p.name]
        assert ptype == p.type, p.name
        assert value == pytest.approx(params[p.name], rel=1e-7), p.name
    defaults = {name.decode(): value for name, value, _ in pdata.defaults}
    assert defaults["RC1_MIN"] == 1000 and defaults["FLTMODE1"] == 10 and defaults["ARMING_CHECK"] == 1
