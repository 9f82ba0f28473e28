"""The SIM_ parameters applied to the simulated world: weather, sensor faults, the pack, the motor.

Pure: `SimSettings.set(sim, name, value)` changes the models the simulator already has (its wind
model, its sensors, its pack, its motor command) and returns the value now held. The table of
names, ranges and meanings is the HIL contract's (uavlink/sim_params.py, ArduPilot 4.5 SITL's
names); a value outside it is refused and the old one kept. Setting a value the simulator already
holds changes nothing (a resent PARAM_SET is harmless). Until a SIM_ is set the simulator flies
its own configuration: the wind from --wind, the airframe's pack and sensors.

Effects (docs/hil.md):
  SIM_WIND_SPD/DIR/TURB  the steady wind and the Dryden W20 of the wind model, from the next wind step
  SIM_GPS_DISABLE        no fix delivered (no HIL_GPS)        SIM_GPS_GLITCH_X/Y/Z  offset of the fix
  SIM_GPS_NUMSATS        satellites reported                  SIM_GPS_LAG_MS        the fix's latency
  SIM_ARSPD_FAIL         0 Pa differential pressure           SIM_ARSPD_RATIO       pressure x 1.99/ratio
  SIM_BARO_DRIFT         the baro's altitude errs by drift x time
  SIM_MAG1_OFS_X/Y/Z     the compass's hard iron              SIM_GYR1_RND/ACC1_RND extra white noise
  SIM_BATT_VOLTAGE/CAP_AH the pack's charge (re-initialised from the resting voltage) and capacity
  SIM_ENGINE_FAIL/MUL    the motor's throttle times MUL when bit 2 (output channel 3) is set
"""
from __future__ import annotations

import math
import random
from dataclasses import replace

from uavlink.sim_params import SIM_BY_NAME, sim_param_check

from .state import I_CHARGE
from .wind import WindModel

MOTOR_CHANNEL_BIT = 1 << 2   # ArduPlane's throttle is output channel 3
MG_TO_T = 1e-7


def resting_voltage(af, charge_used_ah: float) -> float:
    """The pack's open-circuit voltage (no current) with this charge drawn (Shepherd, battery.py)."""
    from .battery import terminal_voltage
    return terminal_voltage(af, charge_used_ah, 0.0)


def charge_used_at(af, volts: float) -> float:
    """The charge drawn (A h) at which the resting voltage is `volts` (full when it is at or above
    the full pack's): bisection, the resting voltage falls as charge is drawn."""
    if volts >= resting_voltage(af, 0.0):
        return 0.0
    lo, hi = 0.0, af.batt_C * (1.0 - af.batt_min_left)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if resting_voltage(af, mid) > volts:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class SimSettings:
    """The SIM_ values the simulator holds; the wind's three start from its wind model."""

    def __init__(self, sim) -> None:
        self.values = {p.name: float(p.default) for p in SIM_BY_NAME.values()}
        n, e, _ = sim.wind.steady_ned
        speed = math.hypot(n, e)
        self.values["SIM_WIND_SPD"] = speed
        if speed > 0.0:
            self.values["SIM_WIND_DIR"] = math.degrees(math.atan2(-e, -n)) % 360.0
        self.values["SIM_WIND_TURB"] = sim.wind.w20_mps
        self.values["SIM_GPS_LAG_MS"] = float(round(sim.af.gps_latency * 1000.0))
        self.values["SIM_BATT_CAP_AH"] = float(sim.af.batt_C)

    def set(self, sim, name: str, value: float) -> float:
        """Apply one SIM_ value; returns the value held afterwards (the old one when refused)."""
        v = sim_param_check(name, value)
        if v is None:
            return self.values.get(name, math.nan)
        if v == self.values[name]:
            return v
        self.values[name] = v
        getattr(self, _EFFECTS[name])(sim)
        return v

    # --- the effects, each reading the values it needs ------------------------------------------
    def _wind(self, sim) -> None:
        _, _, down = sim.wind.steady_ned
        sim.wind.set_steady(WindModel.steady_from(self.values["SIM_WIND_SPD"], self.values["SIM_WIND_DIR"], down))

    def _wind_turb(self, sim) -> None:
        sim.wind.set_w20(self.values["SIM_WIND_TURB"])

    def _gps_disable(self, sim) -> None:
        sim.sensors.gps_enabled = self.values["SIM_GPS_DISABLE"] == 0

    def _gps_glitch(self, sim) -> None:
        v = self.values
        sim.sensors.gps_glitch = (v["SIM_GPS_GLITCH_X"], v["SIM_GPS_GLITCH_Y"], v["SIM_GPS_GLITCH_Z"])

    def _gps_numsats(self, sim) -> None:
        sim.sensors.gps_satellites = int(self.values["SIM_GPS_NUMSATS"])

    def _gps_lag_ms(self, sim) -> None:
        sim.sensors.gps_latency = self.values["SIM_GPS_LAG_MS"] / 1000.0

    def _arspd_fail(self, sim) -> None:
        sim.sensors.airspeed_failed = self.values["SIM_ARSPD_FAIL"] != 0

    def _arspd_ratio(self, sim) -> None:
        sim.sensors.airspeed_scale = 1.99 / self.values["SIM_ARSPD_RATIO"]

    def _baro_drift(self, sim) -> None:
        sim.sensors.baro_drift = self.values["SIM_BARO_DRIFT"]

    def _mag1_ofs(self, sim) -> None:
        v = self.values
        sim.sensors.mag_offset = (v["SIM_MAG1_OFS_X"] * MG_TO_T, v["SIM_MAG1_OFS_Y"] * MG_TO_T,
                                  v["SIM_MAG1_OFS_Z"] * MG_TO_T)

    def _imu_noise(self, sim) -> None:
        sim.sensors.set_extra_noise(math.radians(self.values["SIM_GYR1_RND"]), self.values["SIM_ACC1_RND"],
                                    random.Random(f"{sim.seed}/imu-noise"))

    def _batt_voltage(self, sim) -> None:
        sim.x[I_CHARGE] = charge_used_at(sim.af, self.values["SIM_BATT_VOLTAGE"])
        sim._state_changed()

    def _batt_cap_ah(self, sim) -> None:
        sim.af = replace(sim.af, batt_C=self.values["SIM_BATT_CAP_AH"])
        self._batt_voltage(sim)

    def _engine(self, sim) -> None:
        failed = int(self.values["SIM_ENGINE_FAIL"]) & MOTOR_CHANNEL_BIT
        sim.motor_scale = self.values["SIM_ENGINE_MUL"] if failed else 1.0



# which effect each parameter drives (several share one: the wind's speed and direction, ...)
_EFFECTS = {
    "SIM_WIND_SPD": "_wind", "SIM_WIND_DIR": "_wind", "SIM_WIND_TURB": "_wind_turb",
    "SIM_GPS_DISABLE": "_gps_disable", "SIM_GPS_GLITCH_X": "_gps_glitch", "SIM_GPS_GLITCH_Y": "_gps_glitch",
    "SIM_GPS_GLITCH_Z": "_gps_glitch", "SIM_GPS_NUMSATS": "_gps_numsats", "SIM_GPS_LAG_MS": "_gps_lag_ms",
    "SIM_ARSPD_FAIL": "_arspd_fail", "SIM_ARSPD_RATIO": "_arspd_ratio", "SIM_BARO_DRIFT": "_baro_drift",
    "SIM_MAG1_OFS_X": "_mag1_ofs", "SIM_MAG1_OFS_Y": "_mag1_ofs", "SIM_MAG1_OFS_Z": "_mag1_ofs",
    "SIM_GYR1_RND": "_imu_noise", "SIM_ACC1_RND": "_imu_noise",
    "SIM_BATT_VOLTAGE": "_batt_voltage", "SIM_BATT_CAP_AH": "_batt_cap_ah",
    "SIM_ENGINE_FAIL": "_engine", "SIM_ENGINE_MUL": "_engine",
}
assert set(_EFFECTS) == set(SIM_BY_NAME), "every SIM_ parameter does something"
