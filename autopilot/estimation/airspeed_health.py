"""The pitot's health as ArduPilot judges it (AP_Airspeed_Health.cpp, ARSPD_OPTIONS bit 3).

Every 0.2 s in flight, the pitot's airspeed is compared with what the EKF predicts from the GPS
velocity and its wind estimate: beyond ARSPD_WIND_GATE standard deviations of that innovation the
reading is inconsistent. A health probability decays by 0.9 per inconsistent check and grows by
2 % per consistent one; below 0.5 it warns, below 0.1 it sets ARSPD_USE 0 (bit 0: the loops fly the
EKF's synthetic airspeed) and, with bit 1, gives it back above 0.95. Pure: time and the params
are arguments, words go to `say`.

Differs from ArduPilot: only in flight (ArduPilot checks on the ground too, where an unlearnt
wind makes a parked aircraft's pitot look wrong), and not the AHRS_WIND_MAX check, which is off by
ArduPlane's default.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

CHECK_PERIOD_S = 0.2
BAD_DECAY, GOOD_GROWTH = 0.90, 0.98
DISABLE_BELOW, WARN_BELOW, REENABLE_ABOVE = 0.1, 0.5, 0.95
OPT_DISABLE, OPT_REENABLE, OPT_EKF_CONSISTENCY = 1 << 0, 1 << 1, 1 << 3   # ARSPD_OPTIONS bits


class AirspeedHealth:
    def __init__(self) -> None:
        self.probability = 1.0
        self._next_check = -math.inf
        self._warned = False
        self._disabled_by_check = False   # ArduPilot's param_use_backup: it was we who set ARSPD_USE 0

    def update(self, t: float, innovation: float | None, variance: float, params, say) -> None:
        """`innovation`: pitot minus the EKF's predicted airspeed (m/s) at its latest check, None
        when there is none (on the ground, the EKF not aligned); `variance` its variance."""
        options = int(params["ARSPD_OPTIONS"])
        if t < self._next_check or innovation is None or not options & OPT_EKF_CONSISTENCY:
            return
        self._next_check = t + CHECK_PERIOD_S
        gate = params["ARSPD_WIND_GATE"]
        if innovation * innovation > gate * gate * variance:
            self.probability *= BAD_DECAY
        else:
            self.probability = GOOD_GROWTH * self.probability + (1.0 - GOOD_GROWTH)
        in_use = params["ARSPD_USE"] > 0
        if in_use and options & OPT_DISABLE:
            if self.probability < DISABLE_BELOW:
                say(mavlink.MAV_SEVERITY_ERROR, "Airspeed sensor 1 failure. Disabling")
                params.set_and_notify("ARSPD_USE", 0)
                self._disabled_by_check = True
            elif self.probability < WARN_BELOW and not self._warned:
                self._warned = True
                say(mavlink.MAV_SEVERITY_WARNING, "Airspeed sensor 1 warning")
            elif self.probability > REENABLE_ABOVE:
                self._warned = False
        elif (not in_use and options & OPT_REENABLE and self._disabled_by_check
              and self.probability > REENABLE_ABOVE):
            say(mavlink.MAV_SEVERITY_NOTICE, "Airspeed sensor 1 now OK. Re-enabled")
            params.set_and_notify("ARSPD_USE", 1)
            self._disabled_by_check = False
            self._warned = False
