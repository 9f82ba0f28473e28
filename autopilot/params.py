"""The parameter table: every gain, limit and threshold of the autopilot, declared once.

Names follow ArduPlane where the meaning is the same (at most 16 characters, as MAVLink allows).
Values are in the units users see (degrees, percent, metres, seconds, as ArduPlane shows them);
`Params.si(name)` applies the declared scale, so code inside reads SI only and the conversion
happens here, once. `docs/parameters.md` is generated from this table (`uav-gcs params-doc`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from uavlink.sim_params import SIM_PARAMS

from .control.mixer import SERVO_FUNCTIONS

D2R = math.pi / 180.0


class ApType(IntEnum):
    """AP_Param's scalar types (AP_Param.h's ap_var_type): AP_Int8, AP_Int16, AP_Int32, AP_Float.
    The numbers are the type codes param.pck carries; PARAM_VALUE carries the MAV_PARAM_TYPE of the
    same width (services/param_service.py)."""
    INT8 = 1
    INT16 = 2
    INT32 = 3
    FLOAT = 4


INT8, INT16, INT32, FLOAT = ApType.INT8, ApType.INT16, ApType.INT32, ApType.FLOAT
# the values an integer type can hold: a PARAM_SET outside them is refused whatever the row says
TYPE_RANGE = {INT8: (-(1 << 7), (1 << 7) - 1), INT16: (-(1 << 15), (1 << 15) - 1),
              INT32: (-(1 << 31), (1 << 31) - 1)}
TYPE_BYTES = {INT8: 1, INT16: 2, INT32: 4, FLOAT: 4}


@dataclass(frozen=True)
class ParamDef:
    name: str
    default: float
    min: float
    max: float
    units: str
    description: str
    type: ApType = FLOAT  # as ArduPlane declares it (its own parameters: the smallest that fits)
    si_scale: float = 1.0  # multiply the value by this to get SI (deg -> rad, % -> fraction)
    allowed: tuple[float, ...] = ()  # when given, the only values accepted
    read_only: bool = False  # calibration data that is what the simulated sensor is: PARAM_SET refused

    @property
    def integer(self) -> bool:
        return self.type != FLOAT


def _p(name, default, lo, hi, units, desc, type=FLOAT, scale=1.0, allowed=()) -> ParamDef:
    return ParamDef(name, float(default), float(lo), float(hi), units, desc, ApType(type), scale,
                    tuple(float(v) for v in allowed))


# SERVOn_FUNCTION: ArduPilot accepts any SRV_Channel function on any output; here channels 1 and 2
# are the two surfaces of the HIL link's controls[0] and [1], so only the functions the surface
# mixer can serve (autopilot/control/mixer.py) are accepted and anything else is refused.
_SURFACE_FUNCTIONS = ", ".join(f"{n} {name}" for n, (name, _, _) in SERVO_FUNCTIONS.items())


# ARMING_CHECK's bits (AP_Arming.h, ArduPilot 4.5) that this vehicle's checks fall under; the
# others (baro 2, compass 4, GPS 8, voltage 128, airspeed 512, logging 1024, safety switch 2048, GPS
# config 4096, system 8192, mission 16384 ...) are accepted and skip nothing.
ARMING_CHECK_ALL, ARMING_CHECK_INS, ARMING_CHECK_RC, ARMING_CHECK_BATTERY = 1, 1 << 4, 1 << 6, 1 << 8
ARMING_CHECK_PARAMETERS = 1 << 5   # (AP_Arming::terrain_checks falls under it)


# The tuned gains come from successive loop closure on the linear model (`uav-gcs tune`), the
# airspeed loop's and the course integral from `uav-gcs tune --search --seed 0` (README, the controllers);
# CTRL_GAIN_SET = 0 flies the paper's Appendix B gains instead, whatever these say.
TABLE: tuple[ParamDef, ...] = (
    _p("CTRL_GAIN_SET", 1, 0, 1, "", "Gain set: 0 = the paper's Appendix B gains, 1 = the PTCH_/RLL_/ALT_/CRS_/ARSPD_ gains below", INT8),
    _p("PTCH_RATE_P", 0.06642, 0, 5, "rad/(rad/s)", "Pitch-rate loop P: elevator per pitch-rate error"),
    _p("PTCH_RATE_I", 0.1993, 0, 50, "rad/rad", "Pitch-rate loop I"),
    _p("PTCH_RATE_D", 0.0, 0, 1, "rad/(rad/s^2)", "Pitch-rate loop D"),
    _p("PTCH_ANG_P", 8.358, 0, 50, "1/s", "Pitch loop P: pitch-rate command per pitch error"),
    _p("PTCH_ANG_I", 4.179, 0, 50, "1/s^2", "Pitch loop I"),
    _p("PTCH_ANG_D", 0.0, 0, 5, "1", "Pitch loop D (on the gyro pitch rate)"),
    _p("ALT_P", 0.0843, 0, 5, "rad/m", "Altitude loop P: pitch command per altitude error"),
    _p("ALT_I", 0.03948, 0, 5, "rad/(m s)", "Altitude loop I"),
    _p("ALT_D", 0.02108, 0, 5, "rad/(m/s)", "Altitude loop D (on the climb rate)"),
    _p("RLL_RATE_P", 0.01031, 0, 5, "rad/(rad/s)", "Roll-rate loop P: aileron per roll-rate error"),
    _p("RLL_RATE_I", 0.005157, 0, 50, "rad/rad", "Roll-rate loop I"),
    _p("RLL_RATE_D", 0.0, 0, 1, "rad/(rad/s^2)", "Roll-rate loop D"),
    _p("RLL_ANG_P", 30.36, 0, 100, "1/s", "Roll loop P: roll-rate command per roll error"),
    _p("RLL_ANG_I", 0.0, 0, 50, "1/s^2", "Roll loop I"),
    _p("RLL_ANG_D", 0.0, 0, 5, "1", "Roll loop D (on the gyro roll rate)"),
    _p("CRS_P", 1.224, 0, 10, "rad/rad", "Course loop P: bank command per course error"),
    _p("CRS_I", 0.01332, 0, 10, "1/s", "Course loop I"),
    _p("CRS_D", 0.0, 0, 10, "s", "Course loop D"),
    _p("ARSPD_P", 0.4911, 0, 5, "1/(m/s)", "Airspeed loop P: throttle fraction per airspeed error"),
    _p("ARSPD_I", 0.1123, 0, 5, "1/m", "Airspeed loop I"),
    _p("ARSPD_D", 0.0, 0, 5, "s^2/m", "Airspeed loop D (on the longitudinal acceleration)"),
    # limits
    _p("ROLL_LIMIT_DEG", 45, 5, 80, "deg", "Maximum bank angle commanded", scale=D2R),
    _p("PTCH_LIM_MAX_DEG", 20, 0, 60, "deg", "Maximum pitch angle commanded", scale=D2R),
    _p("PTCH_LIM_MIN_DEG", -20, -60, 0, "deg", "Minimum pitch angle commanded", scale=D2R),
    _p("RLL_RATE_MAX", 180, 10, 720, "deg/s", "Maximum roll rate commanded", scale=D2R),
    _p("PTCH_RATE_MAX", 90, 10, 360, "deg/s", "Maximum pitch rate commanded", scale=D2R),
    _p("TECS_CLMB_MAX", 4.0, 0.5, 15, "m/s", "Maximum climb rate"),
    _p("TECS_SINK_MAX", 4.0, 0.5, 15, "m/s", "Maximum sink rate"),
    _p("ALT_HOLD_ZONE", 10.0, 1, 100, "m", "Altitude error beyond which the altitude loop saturates (zone scheme)"),
    _p("SERVO1_FUNCTION", 77, 0, 78, "", f"Output channel 1, HIL controls[0] (to match the airframe's [servos] layout): {_SURFACE_FUNCTIONS}", INT16,
       allowed=SERVO_FUNCTIONS),
    _p("SERVO2_FUNCTION", 78, 0, 78, "", f"Output channel 2, HIL controls[1]: {_SURFACE_FUNCTIONS}", INT16,
       allowed=SERVO_FUNCTIONS),
    _p("SERVO_TRAVEL", 25.0, 5, 60, "deg", "Surface travel at full command (channels 1 and 2), as the airframe's servos are set up", scale=D2R),
    _p("AIRSPEED_CRUISE", 18.0, 9, 30, "m/s", "Cruise airspeed"),
    _p("AIRSPEED_MIN", 13.5, 8, 30, "m/s", "Minimum airspeed commanded (1.2 x the trimmed stall speed, 11.2 m/s, as ArduPilot asks of ARSPD_FBW_MIN); below it pitch is relieved"),
    _p("AIRSPEED_MAX", 26.0, 10, 40, "m/s", "Maximum airspeed commanded"),
    _p("STALL_PREVENTION", 1, 0, 1, "", "Stall prevention: the bank limited to what AIRSPEED_MIN allows at the airspeed, and AIRSPEED_MIN raised by the bank's load factor (1/sqrt(cos bank)) in turns", INT8),
    _p("THR_MAX", 100, 0, 100, "%", "Maximum throttle", INT8, scale=0.01),
    _p("THR_MIN", 0, 0, 100, "%", "Minimum throttle in flight", INT8, scale=0.01),
    _p("TRIM_THROTTLE", 53, 0, 100, "%", "Throttle at cruise, the airspeed loop works about it", scale=0.01),
    # guidance
    _p("NAV_CHI_INF_DEG", 60, 5, 90, "deg", "Vector-field approach angle far from a line", scale=D2R),
    _p("NAV_K_PATH", 0.05, 0.001, 1, "1/m", "Vector-field gain: how sharply a line is approached"),
    _p("NAV_K_ORBIT", 2.0, 0.1, 20, "1", "Vector-field gain for orbits"),
    _p("NAV_PATH_MGR", 1, 0, 1, "", "Path manager: 0 = the paper's switch within WP_RADIUS, 1 = planned turns (fillets; Dubins turns where no fillet fits: connectors, teardrops, the climb-out's join) with half-plane switching", INT8),
    _p("NAV_TURN_RAD", 70.0, 10, 500, "m", "Turn radius of the planned turns: fillets and Dubins paths between legs (45 deg bank at 18 m/s in an 8 m/s wind, 25 deg in calm air)"),
    _p("WP_RADIUS", 20.0, 1, 500, "m", "Waypoint acceptance radius (the paper's switching radius)"),
    _p("WP_LOITER_RAD", 60.0, 20, 1000, "m", "Loiter radius (RTL, LOITER, CIRCLE, loiter items without one)"),
    _p("RTL_ALTITUDE", 100.0, 10, 500, "m", "Altitude above home for RTL"),
    _p("RTL_AUTOLAND", 0, 0, 2, "", "RTL then land (ArduPlane's): 0 loiter at home, 1 once there land by the mission's "
       "DO_LAND_START sequence, 2 go to that sequence at once", INT8),
    # takeoff and landing
    _p("TKOFF_ALT", 50.0, 5, 500, "m", "Takeoff altitude above home for the TAKEOFF mode"),
    _p("TKOFF_LVL_PITCH", 15.0, 0, 30, "deg", "Minimum pitch of the TAKEOFF mode climb (AUTO: the NAV_TAKEOFF item's param1)", scale=D2R),
    _p("TKOFF_THR_MAX", 100, 0, 100, "%", "Throttle during the takeoff climb", INT8, scale=0.01),
    _p("LAND_GLIDE_DEG", 5.0, 1, 15, "deg", "Glide-slope angle of the final approach", scale=D2R),
    _p("LAND_FLARE_ALT", 2.0, 0.5, 10, "m", "Height above ground at which the flare starts"),
    _p("TECS_LAND_SINK", 0.5, 0.1, 3, "m/s", "Sink rate held in the flare, down to touchdown"),
    _p("LAND_PITCH_DEG", 0.0, -20, 20, "deg", "Least pitch in the flare (ArduPlane's): the nose is not pushed below it to hold the sink rate", scale=D2R),
    _p("TECS_LAND_ARSPD", 14.0, -1, 25, "m/s", "Approach airspeed (ArduPlane's), at most AIRSPEED_MAX; below 0 "
       "halfway between AIRSPEED_MIN and AIRSPEED_CRUISE (ArduPlane's default -1). Here 14: 1.25 x the trimmed stall speed"),
    _p("LAND_DISARMDELAY", 2.0, 0, 60, "s", "Disarm this long after touchdown"),
    # failsafes
    _p("FS_GCS_ENABL", 0, 0, 1, "", "Ground-station heartbeat failsafe: 0 off, 1 on", INT8),
    _p("FS_LONG_TIMEOUT", 5.0, 1, 300, "s", "Ground-station silence before the failsafe acts"),
    _p("FS_LONG_ACTN", 1, 0, 2, "", "Ground-station failsafe action: 0 continue, 1 RTL, 2 land", INT8),
    _p("FS_SIM_TIMEOUT", 1.0, 0.1, 30, "s", "Simulator-link (HIL) silence before it is reported lost: STATUSTEXT, sensors unhealthy in SYS_STATUS, state CRITICAL (the simulator's own receiver failsafe idles the motor)"),
    _p("BATT_CAPACITY", 2191, 100, 100000, "mAh", "Pack capacity (the paper's 2.191 Ah)", INT32),
    _p("BATT_LOW_VOLT", 14.4, 0, 60, "V", "Battery low voltage (3.6 V/cell on 4S)"),
    _p("BATT_CRT_VOLT", 13.6, 0, 60, "V", "Battery critical voltage (3.4 V/cell)"),
    _p("BATT_LOW_MAH", 438, 0, 100000, "mAh", "Battery low when this much capacity is left (20 %)"),
    _p("BATT_CRT_MAH", 219, 0, 100000, "mAh", "Battery critical when this much is left (10 %)"),
    _p("BATT_FS_LOW_ACT", 1, 0, 2, "", "Battery low action: 0 none, 1 RTL, 2 land", INT8),
    _p("BATT_FS_CRT_ACT", 2, 0, 2, "", "Battery critical action: 0 none, 1 RTL, 2 land", INT8),
    _p("BATT_ARM_VOLT", 15.2, 0, 60, "V", "Arming refused below this battery voltage"),
    # terrain (AP_Terrain's): the data is the --terrain directory's SRTM tiles
    _p("TERRAIN_ENABLE", 1, 0, 1, "", "Terrain data: 0 unused (terrain-frame items flown above home, no TERRAIN_REPORT or TERRAIN_REQUEST), 1 used: --terrain's tiles, else asked of the ground stations", INT8),
    _p("TERRAIN_LOOKAHD", 2000, 0, 10000, "m", "Terrain lookahead: how far ahead (never past the next waypoint) terrain following looks for rising ground to climb for early, at half TECS_CLMB_MAX (ArduPlane's)", INT16),
    _p("TERRAIN_SPACING", 100, 1, 32767, "m", "Terrain grid spacing: asked of the ground stations (TERRAIN_REQUEST) and reported in TERRAIN_REPORT (ArduPilot's default)", INT16),
    _p("FENCE_ENABLE", 1, 0, 1, "", "Geofence: 0 off, 1 on when a fence is stored", INT8),
    _p("FENCE_ACTION", 1, 0, 2, "", "Fence breach action: 0 report only, 1 RTL, 2 land", INT8),
    _p("FENCE_ALT_MAX", 120.0, 10, 1000, "m", "Maximum altitude above home"),
    _p("ARMING_CHECK", 1, 0, (1 << 21) - 1, "", "Arming checks, AP_Arming's bits: 0 none (not advised), "
       f"{ARMING_CHECK_ALL} all; else {ARMING_CHECK_INS} INS/AHRS, {ARMING_CHECK_RC} RC, {ARMING_CHECK_BATTERY} "
       "battery (the only ones this vehicle has; others are accepted and skip nothing)", INT32),
    _p("SYSID_THISMAV", 1, 1, 255, "", "MAVLink system id of this vehicle", INT16),
    _p("SYSID_MYGCS", 255, 1, 255, "", "System id of the ground station whose heartbeat counts for the failsafe", INT16),
    _p("LOG_DISARMED", 0, 0, 1, "", "Onboard log while disarmed: 0 from arming to disarming only, 1 also disarmed (from "
       "boot; each disarm starts a new log, as with LOG_FILE_DSRMROT 1)", INT8),
)



def _ro(name, default, units, desc, type=FLOAT) -> ParamDef:
    """A read-only row: calibration data, honestly what the simulated sensor is."""
    return ParamDef(name, float(default), float(default), float(default), units, desc, ApType(type), 1.0,
                    read_only=True)


def _rc_and_setup_rows() -> tuple[ParamDef, ...]:
    """What QGroundControl's ArduPlane setup pages read (Radio, Flight Modes, Sensors, Power,
    Safety): RC input (autopilot/rc_input.py), the mode switch, the throttle failsafe, and the
    calibration data. Defaults as ArduPlane SITL ships them (Tools/autotest/default_params/plane.parm
    over Parameters.cpp): RC1-8 calibrated 1000-2000 (RC3_TRIM 1000), RC9-16 the firmware's 1100-1900."""
    rows = [
        _p("RCMAP_ROLL", 1, 1, 16, "", "RC channel of the roll input", INT8),
        _p("RCMAP_PITCH", 2, 1, 16, "", "RC channel of the pitch input", INT8),
        _p("RCMAP_THROTTLE", 3, 1, 16, "", "RC channel of the throttle input", INT8),
        _p("RCMAP_YAW", 4, 1, 16, "", "RC channel of the yaw (rudder) input", INT8),
        _p("RC_OVERRIDE_TIME", 3.0, -1, 120, "s", "RC_CHANNELS_OVERRIDE lapses this long after it was sent: -1 never, 0 overrides ignored"),
    ]
    for n in range(1, 17):
        lo, hi, trim = (1000, 2000, 1000 if n == 3 else 1500) if n <= 8 else (1100, 1900, 1500)
        rows += [
            _p(f"RC{n}_MIN", lo, 800, 2200, "PWM", f"RC channel {n} minimum PWM", INT16),
            _p(f"RC{n}_MAX", hi, 800, 2200, "PWM", f"RC channel {n} maximum PWM", INT16),
            _p(f"RC{n}_TRIM", trim, 800, 2200, "PWM", f"RC channel {n} centre PWM (a stick's zero)", INT16),
            _p(f"RC{n}_REVERSED", 0, 0, 1, "", f"RC channel {n} reversed: 0 normal, 1 reversed", INT8),
            # ArduPlane's init_rc_in sets a default dead zone of 30 on its roll, pitch, throttle, rudder
            _p(f"RC{n}_DZ", 30 if n <= 4 else 0, 0, 200, "PWM", f"RC channel {n} dead zone about TRIM (throttle: above MIN)", INT16),
            _p(f"RC{n}_OPTION", 0, 0, 0, "", f"RC channel {n} auxiliary function: 0 only (do nothing); this vehicle has none of ArduPilot's", INT16),
        ]
    rows += [
        _p("FLTMODE_CH", 8, 1, 16, "", "RC channel of the flight-mode switch (six PWM bands, FLTMODE1..6)", INT8),
        *(_p(f"FLTMODE{i}", m, 0, 25, "", f"Flight mode of switch position {i} (ArduPlane's mode numbers)", INT8)
          for i, m in enumerate((10, 11, 12, 5, 2, 0), start=1)),
        _p("THR_FAILSAFE", 1, 0, 1, "", "RC failsafe (throttle PWM below THR_FS_VALUE, or no RC for 1 s) once RC input has been seen: 0 off, 1 on", INT8),
        _p("THR_FS_VALUE", 950, 925, 2200, "PWM", "Throttle-channel PWM at or below which the RC failsafe starts", INT16),
        _p("FS_SHORT_ACTN", 0, 0, 3, "", "RC short failsafe: 0 CIRCLE from manual modes (AUTO, GUIDED, LOITER carry on), 1 CIRCLE, 2 FBWA, 3 none", INT8),
        # Calibration data. The compass: the simulated magnetometer reads the field less ArduPilot
        # SITL's hard-iron offset SIM_MAG1_OFS (5, 13, -18) mGauss, which COMPASS_OFS adds back
        # (as ArduPilot SITL writes it) in the field the vehicle reports (RAW_IMU).
        _ro("COMPASS_DEV_ID", 97539, "", "Compass 1 device id (ArduPilot SITL's)", INT32),
        _ro("COMPASS_DEV_ID2", 0, "", "Compass 2 device id: none simulated", INT32),
        _ro("COMPASS_DEV_ID3", 0, "", "Compass 3 device id: none simulated", INT32),
        _ro("COMPASS_USE", 1, "", "Compass 1 used (ArduPilot's default); heading is the simulator's truth (AHRS_EKF_TYPE 10)", INT8),
        _ro("COMPASS_USE2", 1, "", "Compass 2 used (ArduPilot's default; there is none)", INT8),
        _ro("COMPASS_USE3", 1, "", "Compass 3 used (ArduPilot's default; there is none)", INT8),
        _p("COMPASS_OFS_X", 5, -3000, 3000, "mGauss", "Compass 1 offset added to its reading (RAW_IMU); 5 cancels the simulator's hard iron"),
        _p("COMPASS_OFS_Y", 13, -3000, 3000, "mGauss", "Compass 1 offset added to its reading (RAW_IMU); 13 cancels the simulator's hard iron"),
        _p("COMPASS_OFS_Z", -18, -3000, 3000, "mGauss", "Compass 1 offset added to its reading (RAW_IMU); -18 cancels the simulator's hard iron"),
        *(_ro(f"COMPASS_OFS{k}_{a}", 0, "mGauss", f"Compass {k} offset: none simulated") for k in (2, 3) for a in "XYZ"),
        _ro("COMPASS_DEC", 0, "rad", "Declination: 0, as ArduPilot's COMPASS_AUTODEC leaves it unset; not used, heading is the truth"),
        # The accelerometer and gyro: ArduPilot SITL's nominal calibration (its plane.parm: small
        # offsets "so INS is recognised as being calibrated"); they act on the IMU reading the vehicle
        # reports (RAW_IMU: (raw - offset) * scale). The simulator's seeded turn-on biases are not
        # measured by any calibration here: the loops fly on the truth or the raw gyro.
        *(_p(f"INS_ACCOFFS_{a}", 0.001, -3.5, 3.5, "m/s/s", f"Accelerometer {a} offset subtracted from its reading (RAW_IMU)") for a in "XYZ"),
        *(_p(f"INS_ACCSCAL_{a}", 1.001, 0.8, 1.2, "", f"Accelerometer {a} scale applied to its reading (RAW_IMU)") for a in "XYZ"),
        *(_p(f"INS_GYROFFS_{a}", 0.0, -0.5, 0.5, "rad/s", f"Gyro {a} offset subtracted from its reading (RAW_IMU)") for a in "XYZ"),
        _p("AHRS_EKF_TYPE", 3, 3, 10, "", "Estimator: 3 the EKF on the sensors (EKF3's design, docs/ekf.md; ArduPlane's default), 10 the simulator's truth "
           "(ArduPilot SITL's). ArduPilot needs a reboot; here it takes effect at the next exchange while disarmed", INT8,
           allowed=(3, 10)),
        _p("ARSPD_USE", 1, 0, 1, "", "Airspeed sensor used by the loops: 0 flies the EKF's synthetic airspeed (|groundspeed - wind|); "
           "the pitot health check sets 0 on a failure (ArduPilot's 2, use at zero throttle only, is not offered)", INT8),
        _p("ARSPD_OPTIONS", 11, 0, 31, "", "Airspeed options (bitmask, ArduPilot's): 1 disable the sensor on a failed health check, "
           "2 re-enable it when healthy again, 8 judge health by the EKF's consistency (the only check here: clear, no check); other bits do nothing here", INT32),
        _p("ARSPD_WIND_GATE", 5.0, 0.0, 10.0, "", "Pitot health: innovations beyond this many standard deviations of the EKF's prediction are inconsistent"),
        # The second estimator's (estimation/dcm.py, sent as AHRS2): ArduPilot's DCM gains, which
        # touch nothing else here either (the EKF has its own)
        _p("AHRS_RP_P", 0.2, 0.1, 0.4, "", "DCM: how fast the accelerometers correct its roll and pitch (AHRS2)"),
        _p("AHRS_YAW_P", 0.2, 0.1, 0.4, "", "DCM: how fast the compass or GPS course corrects its heading (AHRS2)"),
        _p("AHRS_GPS_USE", 1, 0, 1, "", "DCM: 1 uses the GPS for its position and corrections, 0 dead reckons (AHRS2; ArduPilot's 2, GPS height, is not offered)", INT8),
        _ro("AHRS_ORIENTATION", 0, "", "Board orientation: 0 (none), the simulated IMU's axes are the body axes", INT8),
        _ro("BATT_MONITOR", 4, "", "Battery monitor: 4, analog voltage and current (the simulator's BATTERY_STATUS), as ArduPilot SITL", INT8),
    ]
    return tuple(rows)


TABLE += _rc_and_setup_rows()


def _payload_rows() -> tuple[ParamDef, ...]:
    """The payload: output channels a mission sets (autopilot/servo_relay.py), relays, the camera
    (autopilot/camera.py) and the gimbal (autopilot/mount.py), ArduPilot 4.5's names and defaults;
    only those that act here."""
    rows = [_p(f"SERVO{n}_TRIM", 1500, 800, 2200, "PWM",
               f"Output channel {n} trim: the other half of a DO_REPEAT_SERVO cycle", INT16)
            for n in (3, *range(5, 17))]
    rows += [_p(f"RELAY{n}_FUNCTION", 0, 0, 1, "",
                f"Relay {n} (MAVLink relay instance {n - 1}): 0 None (DO_SET_RELAY refused), 1 Relay", INT8)
             for n in range(1, 7)]
    rows += [
        _p("CAM1_TYPE", 0, 0, 1, "", "Camera 1 trigger type: 0 None (no shots), 1 Servo (a shot per trigger; no "
           "output channel carries the shutter here)", INT8),
        _p("CAM1_TRIGG_DIST", 0, 0, 1000, "m", "Camera 1 shot every this many metres moved (0 off); "
           "DO_SET_CAM_TRIGG_DIST sets it"),
        _p("CAM1_INTRVAL_MIN", 0, 0, 10, "s", "Camera 1 minimum time between shots: a trigger sooner waits"),
        _p("CAM_MAX_ROLL", 0, 0, 180, "deg", "Distance triggering postponed while banked more than this (0 never)", INT16),
        _p("CAM_AUTO_ONLY", 0, 0, 1, "", "Distance triggering: 0 in every mode, 1 in AUTO only", INT8),
        # the gimbal (autopilot/mount.py), AP_Mount_Params' names, defaults and types
        _p("MNT1_TYPE", 0, 0, 1, "", "Mount 1 type: 0 None (mount commands FAILED, no gimbal messages), "
           "1 Servo (the simulated three-servo gimbal)", INT8),
        _p("MNT1_DEFLT_MODE", 3, 0, 6, "", "Mount 1 mode at start and after DO_SET_ROI_NONE: 0 Retracted, "
           "1 Neutral, 2 MAVLink targeting, 3 RC targeting (centre sticks here), 4 GPS point, 5 SysID "
           "target (held), 6 Home location", INT8),
        _p("MNT1_ROLL_MIN", -30, -180, 180, "deg", "Mount 1 roll angle minimum", INT16, D2R),
        _p("MNT1_ROLL_MAX", 30, -180, 180, "deg", "Mount 1 roll angle maximum", INT16, D2R),
        _p("MNT1_PITCH_MIN", -90, -90, 90, "deg", "Mount 1 pitch angle minimum", INT16, D2R),
        _p("MNT1_PITCH_MAX", 20, -90, 90, "deg", "Mount 1 pitch angle maximum", INT16, D2R),
        _p("MNT1_YAW_MIN", -180, -180, 180, "deg", "Mount 1 yaw angle minimum (body frame)", INT16, D2R),
        _p("MNT1_YAW_MAX", 180, -180, 180, "deg", "Mount 1 yaw angle maximum (body frame)", INT16, D2R),
    ]
    return tuple(rows)


TABLE += _payload_rows()

# Telemetry streams, ArduPlane's groups and defaults (autopilot/services/streams.py), one set per
# ground-station link as ArduPlane has one per MAVLink channel (SR0_ .. SR6_): the n-th --gcs link
# takes SRn_'s when it starts (ArduPlane: reboot required); REQUEST_DATA_STREAM sets and saves them.
_STREAM_ROWS = (
    ("EXT_STAT", 1, "SYS_STATUS, POWER_STATUS, MISSION_CURRENT, GPS_RAW_INT, NAV_CONTROLLER_OUTPUT"),
    ("RC_CHAN", 1, "SERVO_OUTPUT_RAW, RC_CHANNELS"),
    ("POSITION", 1, "GLOBAL_POSITION_INT, LOCAL_POSITION_NED"),
    ("EXTRA1", 1, "ATTITUDE, SIMSTATE, AHRS2"),
    ("EXTRA2", 1, "VFR_HUD"),
    ("EXTRA3", 1, "AHRS, WIND, SYSTEM_TIME, BATTERY_STATUS, EKF_STATUS_REPORT"),
)
GCS_LINKS = 7
TABLE += tuple(
    row for n in range(GCS_LINKS) for row in (
        *(_p(f"SR{n}_{name}", default, 0, 50, "Hz", f"Link {n}: stream rate of {what}", INT16)
          for name, default, what in _STREAM_ROWS),
        _p(f"SR{n}_PARAMS", 10, 0, 50, "Hz", f"Link {n}: batches of PARAM_VALUE per second in a parameter "
           "list download (0: 10 per second, as ArduPilot never stops it)", INT16)))

# The simulated world's SIM_ parameters, ArduPilot SITL's: declared once in the HIL contract
# (uavlink/sim_params.py); the HIL link (autopilot/hil.py) relays a change to the simulator.
TABLE += tuple(_p(p.name, p.default, p.min, p.max, p.units, p.description, ApType[p.type]) for p in SIM_PARAMS)

# Names ArduPlane 4.5 changed, with the same meaning and units: a saved file that still has the old
# name is read under the new one, as ArduPilot converts its stored parameters (PARAMETER_CONVERSION).
# LAND_AIRSPEED was this project's own name for TECS_LAND_ARSPD (the same metres per second).
RENAMED = {"ARSPD_FBW_MIN": "AIRSPEED_MIN", "ARSPD_FBW_MAX": "AIRSPEED_MAX", "LAND_AIRSPEED": "TECS_LAND_ARSPD"}
RENAMED_SINCE = {"LAND_AIRSPEED": "this vehicle took ArduPlane's name"}   # the others: "ArduPlane 4.5"

BY_NAME: dict[str, ParamDef] = {p.name: p for p in TABLE}
assert len(BY_NAME) == len(TABLE), "duplicate parameter name"
assert all(len(p.name) <= 16 for p in TABLE), "MAVLink parameter names are at most 16 characters"
assert all(TYPE_RANGE[p.type][0] <= p.min <= p.default <= p.max <= TYPE_RANGE[p.type][1]
           for p in TABLE if p.integer), "an integer parameter's range must fit its AP_Param type"


class ParamError(ValueError):
    pass


class Params:
    """Current values. A refused set leaves the value as it was."""

    def __init__(self, values: dict[str, float] | None = None) -> None:
        self._values = {p.name: p.default for p in TABLE}
        self.version = 0
        self.notices: list[str] = []   # set by the vehicle itself, for every ground station to hear
        for name, value in (values or {}).items():
            self.set(name, value)

    def __contains__(self, name: str) -> bool:
        return name in self._values

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def si(self, name: str) -> float:
        return self._values[name] * BY_NAME[name].si_scale

    def names(self) -> list[str]:
        return [p.name for p in TABLE]

    def items(self):
        return ((p.name, self._values[p.name]) for p in TABLE)

    def check(self, name: str, value: float) -> float:
        """The value as it would be stored, or ParamError saying why not."""
        p = BY_NAME.get(name)
        if p is None:
            raise ParamError(f"unknown parameter {name!r}")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ParamError(f"{name}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise ParamError(f"{name}: {v!r} is not finite")
        if p.integer and not TYPE_RANGE[p.type][0] <= v <= TYPE_RANGE[p.type][1]:
            raise ParamError(f"{name}: {v:g} exceeds AP_{p.type.name.title()}")
        if p.read_only and v != p.default:
            raise ParamError(f"{name} is read-only: {p.description}"[:120])
        if not p.min <= v <= p.max:
            raise ParamError(f"{name}: {v:g} is outside [{p.min:g}, {p.max:g}] {p.units}".rstrip())
        if p.integer:
            if abs(v - round(v)) > 1e-6:
                raise ParamError(f"{name}: {v:g} must be an integer")
            v = float(round(v))
        if p.allowed and v not in p.allowed:
            raise ParamError(f"{name}: {v:g} is not one of {', '.join(f'{a:g}' for a in p.allowed)}")
        return v

    def set(self, name: str, value: float) -> float:
        v = self.check(name, value)
        if self._values[name] != v:
            self._values[name] = v
            self.version += 1
        return v

    def set_and_notify(self, name: str, value: float) -> float:
        """A change the vehicle makes itself (AP_Param::set_and_notify): each ground station's
        parameter service sends its PARAM_VALUE. Not saved, as ArduPilot does not save it."""
        v = self.set(name, value)
        self.notices.append(name)
        return v

    def as_dict(self) -> dict[str, float]:
        return dict(self._values)


_TYPE_NAMES = {INT8: "Int8", INT16: "Int16", INT32: "Int32", FLOAT: "Float"}


def markdown_table() -> str:
    lines = ["# Parameters", "",
             "Generated from `autopilot/params.py` by `uav-gcs params-doc`; do not edit by hand.", "",
             "| name | type | default | min | max | units | description |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for p in TABLE:
        fmt = (lambda x: f"{int(x)}") if p.integer else (lambda x: f"{x:g}")
        desc = f"read-only: {p.description}" if p.read_only else p.description
        lines.append(f"| `{p.name}` | {_TYPE_NAMES[p.type]} | {fmt(p.default)} | {fmt(p.min)} | {fmt(p.max)} | {p.units} | {desc} |")
    return "\n".join(lines) + "\n"
