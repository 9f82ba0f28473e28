"""The SIM_ parameters: the simulated world's settings a ground station changes in flight.

Part of the HIL contract (docs/hil.md), so declared here, once, for both programs: the autopilot
lists them among its parameters (autopilot/params.py adds these rows to its table) and relays a
change to the simulator as PARAM_SET on the HIL link; the simulator (sitl/faults.py) applies it
and confirms with PARAM_VALUE. Names and meanings are ArduPilot 4.5 SITL's (libraries/SITL:
SITL.cpp, SITL_Airspeed.cpp, SITL_Baro.cpp, SIM_GPS.cpp); a default is this simulator's own
configuration where ArduPilot's describes its own models (the pack, the receiver's latency and
satellites, the compass's hard iron), so a flight with every SIM_ at its default is today's flight.
"""
from __future__ import annotations

from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

SIM_COMPONENT = mavlink.MAV_COMP_ID_USER1  # the simulator's component id on the HIL link


class SimParamDef(NamedTuple):
    name: str
    default: float
    min: float
    max: float
    units: str
    type: str            # AP_Param's: "INT8", "INT16", "INT32", "FLOAT"
    description: str


_W20 = "MIL-F-8785C W20 of the Dryden turbulence, as --wind's third field (ArduPilot: random variation)"
SIM_PARAMS: tuple[SimParamDef, ...] = (
    SimParamDef("SIM_WIND_SPD", 0, 0, 50, "m/s", "FLOAT", "Simulated steady wind speed"),
    SimParamDef("SIM_WIND_DIR", 180, 0, 360, "deg", "FLOAT", "Direction the simulated wind comes from (true)"),
    SimParamDef("SIM_WIND_TURB", 0, 0, 30, "m/s", "FLOAT", f"Simulated turbulence: {_W20}"),
    SimParamDef("SIM_GPS_DISABLE", 0, 0, 1, "", "INT8",
                "Simulated GPS: 1 silent (no HIL_GPS; the autopilot reports no GPS after 4 s)"),
    SimParamDef("SIM_GPS_GLITCH_X", 0, -1, 1, "deg", "FLOAT", "Simulated GPS glitch: latitude offset"),
    SimParamDef("SIM_GPS_GLITCH_Y", 0, -1, 1, "deg", "FLOAT", "Simulated GPS glitch: longitude offset"),
    SimParamDef("SIM_GPS_GLITCH_Z", 0, -1000, 1000, "m", "FLOAT", "Simulated GPS glitch: altitude offset"),
    SimParamDef("SIM_GPS_NUMSATS", 12, 0, 50, "", "INT16", "Satellites the simulated GPS reports"),
    SimParamDef("SIM_GPS_LAG_MS", 200, 0, 2000, "ms", "INT16",
                "Simulated GPS latency: a fix arrives this long after it was measured"),
    SimParamDef("SIM_ARSPD_FAIL", 0, 0, 1, "", "INT8",
                "Simulated airspeed sensor failure: 1 reads 0 Pa differential pressure (SIM_ARSPD_FAILP's default)"),
    SimParamDef("SIM_ARSPD_RATIO", 1.99, 0.1, 10, "", "FLOAT",
                "Simulated airspeed sensor ratio: its pressure is the true one times 1.99 / this"),
    SimParamDef("SIM_BARO_DRIFT", 0, -10, 10, "m/s", "FLOAT",
                "Simulated barometer drift: its altitude errs by this times the simulator's time"),
    SimParamDef("SIM_MAG1_OFS_X", 5, -3000, 3000, "mGauss", "FLOAT",
                "Simulated compass hard-iron offset X, subtracted from the field (COMPASS_OFS_X adds it back)"),
    SimParamDef("SIM_MAG1_OFS_Y", 13, -3000, 3000, "mGauss", "FLOAT", "Simulated compass hard-iron offset Y"),
    SimParamDef("SIM_MAG1_OFS_Z", -18, -3000, 3000, "mGauss", "FLOAT", "Simulated compass hard-iron offset Z"),
    SimParamDef("SIM_GYR1_RND", 0, 0, 100, "deg/s", "FLOAT", "Simulated gyro: white noise added (standard deviation)"),
    SimParamDef("SIM_ACC1_RND", 0, 0, 100, "m/s/s", "FLOAT",
                "Simulated accelerometer: white noise added (standard deviation)"),
    SimParamDef("SIM_BATT_VOLTAGE", 16.8, 0, 60, "V", "FLOAT",
                "Simulated pack's resting voltage, clipped to its full 16.8 V: a change re-initialises its charge"),
    SimParamDef("SIM_BATT_CAP_AH", 2.191, 0.05, 100, "Ah", "FLOAT",
                "Simulated pack's capacity: a change re-initialises its charge from SIM_BATT_VOLTAGE"),
    SimParamDef("SIM_ENGINE_FAIL", 0, 0, (1 << 16) - 1, "", "INT32",
                "Simulated engine failure, a mask of output channels: bit 2 (4) the motor, ArduPlane's channel 3"),
    SimParamDef("SIM_ENGINE_MUL", 0, 0, 1, "", "FLOAT",
                "Throttle multiplier of the motors SIM_ENGINE_FAIL selects (0: stopped)"),
)
SIM_BY_NAME = {p.name: p for p in SIM_PARAMS}


def sim_name(name: str) -> str:
    """A SIM_ parameter's name as an expectations file's [sim] and --sim take it: SIM_WIND_SPD or WIND_SPD."""
    name = name.strip().upper()
    return name if name.startswith("SIM_") else "SIM_" + name


def sim_param_check(name: str, value: float) -> float | None:
    """The value as the simulator takes it, or None when it is not one (unknown name, out of range)."""
    p = SIM_BY_NAME.get(name)
    if p is None or not (p.min <= value <= p.max):  # (NaN fails the comparison)
        return None
    return float(round(value)) if p.type != "FLOAT" else float(value)
