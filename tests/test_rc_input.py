"""RC input as ArduPilot reads it (autopilot/rc_input.py), the flight-mode switch, ArduPlane's
throttle failsafe in the in-process lockstep, ARMING_CHECK's bits, and the parameters
QGroundControl's ArduPlane setup pages read."""
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot import modes as M
from autopilot.params import BY_NAME, ParamError, Params
from autopilot.rc_input import RcInput, switch_position
from autopilot.services.param_service import ParamService
from autopilot.vehicle import Autopilot, failsafe_kind
from harness.inprocess import airborne

KEEP = 65535  # chan1-8: leave the channel as it is


def chans(*pwm):
    return list(pwm) + [KEEP] * (8 - len(pwm)) + [0] * 10


def test_sticks_through_rcmap_trim_dead_zone_and_reversal():
    p, rc = Params(), RcInput()
    rc.override(0.0, chans(1500, 1500, 1000, 1500), p)
    s = rc.sticks(0.0, p)
    assert (s.roll, s.pitch, s.throttle, s.yaw) == (0.0, 0.0, 0.0, 0.0)
    rc.override(0.1, chans(1520, 2000, 1030, 1000), p)  # roll within RC1_DZ 30; throttle at MIN + DZ
    s = rc.sticks(0.1, p)
    assert s.roll == 0.0 and s.pitch == 1.0 and s.throttle == 0.0 and s.yaw == -1.0
    rc.override(0.2, chans(1765, 1235, 1515, 1500), p)  # (1765-1530)/(2000-1530) = 0.5; pitch -0.5
    s = rc.sticks(0.2, p)
    assert s.roll == pytest.approx(0.5) and s.pitch == pytest.approx(-0.5)
    assert s.throttle == pytest.approx((1515 - 1030) / (2000 - 1030))
    # RCMAP moves roll to channel 5; RC5 reversed, no dead zone, and its own range
    for name, value in (("RCMAP_ROLL", 5), ("RC5_REVERSED", 1), ("RC5_MIN", 1100), ("RC5_MAX", 1900)):
        p.set(name, value)
    rc.override(0.3, chans(2000, 1500, 1500, 1500, 1700), p)
    assert rc.sticks(0.3, p).roll == pytest.approx(-0.5)  # (1700 - 1500) / 400, reversed
    p.set("RC3_REVERSED", 1)
    rc.override(0.4, chans(1500, 1500, 1000, 1500), p)  # reversed throttle: full at MIN...
    p.set("THR_FAILSAFE", 0)                              # (...which a plain THR_FS_VALUE would fail)
    assert rc.sticks(0.4, p).throttle == 1.0


def test_release_keep_and_the_override_timeout():
    p, rc = Params(), RcInput()
    assert rc.sticks(0.0, p) is None and rc.radio_in == [0] * 16  # nothing yet
    rc.override(0.0, chans(1600, 1500, 1500, 1500) [:8] + [1234] + [0] * 9, p)
    assert rc.pwm(1) == 1600 and rc.pwm(9) == 1234 and rc.has_override(8, 0.0, p)
    rc.override(0.5, [KEEP] * 8 + [KEEP - 1] + [0] * 9, p)  # chan9 released: 65534 on 9..18
    assert not rc.has_override(8, 0.5, p) and rc.has_override(0, 0.5, p)
    # RC_OVERRIDE_TIME (3 s) after it was sent an override lapses; with no receiver underneath the
    # channel keeps its last PWM, and the input counts as lost (no valid RC for a second)
    assert rc.has_override(0, 2.9, p) and not rc.has_override(0, 3.0, p)
    assert rc.pwm(1) == 1600 and rc.sticks(2.9, p) is None
    p.set("RC_OVERRIDE_TIME", -1)
    assert rc.has_override(0, 1e6, p)
    p.set("RC_OVERRIDE_TIME", 0)  # overrides ignored
    rc.override(10.0, chans(1000), p)
    assert rc.pwm(1) == 1600


def test_manual_control_becomes_overrides_of_the_rcmap_channels():
    p, rc = Params(), RcInput()
    rc.manual_control(0.0, 1000, -1000, 500, 0, p)  # x forward (nose down), y full left, half throttle
    assert (rc.pwm(1), rc.pwm(2), rc.pwm(3), rc.pwm(4)) == (1000, 1000, 1500, 1500)
    s = rc.sticks(0.0, p)
    assert s.roll == -1.0 and s.pitch == -1.0 and s.throttle == pytest.approx(470 / 970)


def test_mode_switch_bands_debounce_and_change_only():
    assert [switch_position(v) for v in (900, 901, 1230, 1231, 1360, 1361, 1490, 1491, 1620, 1621,
                                          1749, 1750, 2199, 2200)] == [None, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, None]
    p, rc = Params(), RcInput()
    assert [p[f"FLTMODE{i}"] for i in range(1, 7)] == [10, 11, 12, 5, 2, 0]  # ArduPlane SITL's plane.parm
    picks = []
    for i in range(30):  # 10 Hz for 3 s: channel 8 at 1300 (position 2), then 1800 (6) from 1.5 s
        t = i * 0.1
        rc.override(t, chans(1500, 1500, 1500, 1500, KEEP, KEEP, KEEP, 1300 if t < 1.5 else 1800), p)
        picks.append((round(t, 1), rc.mode_switch(t, p)))
    changes = [(t, m) for t, m in picks if m is not None]
    assert changes == [(0.2, 11), (1.7, 0)]  # each position once, after holding 200 ms
    rc.override(3.0, chans(1500, 1500, 1500, 1500, KEEP, KEEP, KEEP, 1400), p)  # a one-read spike
    rc.override(3.1, chans(1500, 1500, 1500, 1500, KEEP, KEEP, KEEP, 1800), p)
    assert rc.mode_switch(3.0, p) is None and rc.mode_switch(3.1, p) is None and rc.mode_switch(3.4, p) is None


def feed(ls, seconds, pwm3, ch8=KEEP):
    """Overrides at 5 Hz (as a ground station keeps sending them) while flying `seconds`."""
    for _ in range(int(seconds / 0.2)):
        ls.ap.rc.override(ls.ap.state_time, chans(1500, 1500, pwm3, 1500, KEEP, KEEP, KEEP, ch8), ls.ap.params)
        ls.run(0.2)


def texts(ap, since=0):
    return [t for _, t in ap.events[since:]]


def test_throttle_failsafe_short_then_long_with_arduplanes_words():
    ls = airborne(M.FBWA)
    sim, ap = ls.sim, ls.ap
    feed(ls, 2.0, 1600)
    assert ap.mode == M.FBWA and not ap.rc.failsafe and ap.stick[2] == pytest.approx(570 / 970)
    n = len(ap.events)
    feed(ls, 1.0, 900)  # the receiver's failsafe throttle: below THR_FS_VALUE 950
    assert texts(ap, n) == ["Throttle failsafe on", "RC Short Failsafe: switched to CIRCLE"]
    assert ap.mode == M.CIRCLE and ap.stick == (0.0, 0.0, 0.0, 0.0)
    assert failsafe_kind("RC Short Failsafe: switched to CIRCLE") == "rc short"
    n = len(ap.events)
    feed(ls, 1.0, 1600)
    assert texts(ap, n) == ["Throttle failsafe off", "RC Short Failsafe Cleared", "Flight mode FLY_BY_WIRE_A restored"]
    assert ap.mode == M.FBWA
    n = len(ap.events)
    ls.run(8.0)  # the ground station stops sending: no valid RC for 1 s, then FS_LONG_TIMEOUT 5 s
    assert texts(ap, n) == ["Throttle failsafe on", "RC Short Failsafe: switched to CIRCLE",
                            "RC Long Failsafe On: switched to RTL"]
    assert ap.mode == M.RTL and ap.rc_failsafe == "long"
    n = len(ap.events)
    feed(ls, 1.0, 1600)
    assert texts(ap, n) == ["Throttle failsafe off", "RC Long Failsafe Cleared"]
    assert ap.mode == M.RTL  # the long failsafe's mode stays
    assert not sim.crashed


def test_no_rc_failsafe_before_any_rc_input_and_the_switch_changes_mode_in_flight():
    ls = airborne(M.FBWA)
    ap = ls.ap
    ls.run(3.0)
    assert not any("failsafe" in t.lower() for t in texts(ap)) and ap.mode == M.FBWA
    feed(ls, 1.0, 1500, ch8=1700)  # position 5: FLTMODE5 = STABILIZE
    assert ap.mode == M.STABILIZE
    assert ap.set_mode(M.FBWA)[0]  # a ground station's change: the switch, unmoved, leaves it
    feed(ls, 1.0, 1500, ch8=1700)
    assert ap.mode == M.FBWA
    feed(ls, 1.0, 1500, ch8=1800)  # position 6: MANUAL
    assert ap.mode == M.MANUAL


def test_arming_check_bits_skip_their_checks():
    ap = Autopilot()  # no state, no home, no battery
    assert ap.arming_problems() == ["AHRS: not healthy", "AHRS: waiting for home", "Battery 1 unhealthy"]
    ap.params.set("ARMING_CHECK", 16)  # INS only
    assert ap.arming_problems() == ["AHRS: not healthy", "AHRS: waiting for home"]
    ap.params.set("ARMING_CHECK", 256)  # battery only
    assert ap.arming_problems() == ["Battery 1 unhealthy"]
    ap.params.set("ARMING_CHECK", 2 | 4 | 8)  # baro, compass, GPS: none of this vehicle's
    assert ap.arming_problems() == []
    ap.params.set("ARMING_CHECK", 64)  # RC: calibration of the channels with input
    ap.params.set("RC2_MIN", 1600)
    assert ap.arming_problems() == []
    ap.rc.override(0.0, chans(1500, 1500, 1500, 1500), ap.params)
    assert ap.arming_problems() == ["RC2_MIN is greater than RC2_TRIM"]
    ap.params.set("ARMING_CHECK", 0)
    ok, _ = ap.arm()
    assert ok  # 0: no checks at all, as before


def test_read_only_calibration_is_refused_with_its_reason_and_kept():
    p = Params()
    with pytest.raises(ParamError, match="read-only"):
        p.set("COMPASS_DEV_ID", 1)
    assert p.set("COMPASS_DEV_ID", 97539) == 97539  # its own value (a saved file) is fine
    svc = ParamService(p, 1, 1)
    out = svc.handle(mav.MAVLink_param_set_message(1, 1, b"BATT_MONITOR", 3.0, mav.MAV_PARAM_TYPE_INT32), 0.0)
    assert out[0].param_value == 4 and p["BATT_MONITOR"] == 4
    assert any("read-only" in text for _, text in svc.events)


# What QGroundControl's ArduPlane setup pages read with "report missing" on, by source file.
QGC_PARAMS = (
    # src/AutoPilotPlugins/APM/APMRadioComponent.cc (RadioComponentController: RCn_* of 16 channels)
    ["RCMAP_ROLL", "RCMAP_PITCH", "RCMAP_THROTTLE", "RCMAP_YAW"]
    + [f"RC{n}_{f}" for n in range(1, 17) for f in ("MIN", "MAX", "TRIM", "REVERSED", "DZ", "OPTION")]
    # src/AutoPilotPlugins/APM/APMFlightModesComponent.cc (APMFlightModesComponentController)
    + ["FLTMODE_CH"] + [f"FLTMODE{i}" for i in range(1, 7)]
    # src/AutoPilotPlugins/APM/APMSafetyComponent.cc (Plane: throttle failsafe, arming checks)
    + ["THR_FAILSAFE", "THR_FS_VALUE", "ARMING_CHECK"]
    # src/AutoPilotPlugins/APM/APMSensorsComponent.cc (compassSetupNeeded, accelSetupNeeded)
    + ["COMPASS_DEV_ID", "COMPASS_DEV_ID2", "COMPASS_DEV_ID3", "COMPASS_USE", "COMPASS_USE2", "COMPASS_USE3"]
    + [f"COMPASS_OFS{k}_{a}" for k in ("", "2", "3") for a in "XYZ"] + ["COMPASS_DEC"]
    + [f"INS_{w}_{a}" for w in ("ACCOFFS", "ACCSCAL", "GYROFFS") for a in "XYZ"] + ["AHRS_ORIENTATION"]
    # src/AutoPilotPlugins/APM/APMPowerComponent.cc
    + ["BATT_MONITOR", "BATT_CAPACITY"]
)


def test_every_parameter_qgroundcontrols_arduplane_setup_reads_exists():
    assert [n for n in QGC_PARAMS if n not in BY_NAME] == []


def test_the_setup_reads_as_done_to_qgroundcontrol():
    """APMRadioComponent: a mapped channel off 1100/1900/1500; APMSensorsComponent: a used compass
    with no zero offset, an accelerometer offset not all zero."""
    p = Params()
    assert any((p[f"RC{ch}_MIN"], p[f"RC{ch}_MAX"], p[f"RC{ch}_TRIM"]) != (1100, 1900, 1500)
               for ch in (int(p[f"RCMAP_{a}"]) for a in ("ROLL", "PITCH", "YAW", "THROTTLE")))
    for k, dev in (("", "COMPASS_DEV_ID"), ("2", "COMPASS_DEV_ID2"), ("3", "COMPASS_DEV_ID3")):
        if p[dev] and p["COMPASS_USE" + k]:
            assert all(p[f"COMPASS_OFS{k}_{a}"] != 0 for a in "XYZ")
    assert any(p[f"INS_ACCOFFS_{a}"] != 0 for a in "XYZ")


def test_compass_offsets_cancel_the_simulated_hard_iron():
    from sitl.sensors import MAG_HARD_IRON_T
    p = Params()
    assert [p[f"COMPASS_OFS_{a}"] for a in "XYZ"] == [round(h * 1e7) for h in MAG_HARD_IRON_T]
    assert math.isclose(MAG_HARD_IRON_T[0], 5e-7)
