"""The stability controller's gains and limits from the parameter table.

The vehicle builds its controller from these, and re-applies them when a parameter changes; the
step responses and the pre-flight mission check build theirs the same way, so they fly what the
vehicle flies.
"""
from __future__ import annotations

from ..params import Params
from .stability import Gains, Limits, LoopGains, PAPER_GAINS, StabilityController


def gains_from(params: Params) -> LoopGains:
    if params["CTRL_GAIN_SET"] == 0:
        return PAPER_GAINS
    def g(prefix: str) -> Gains:
        return Gains(params[prefix + "_P"], params[prefix + "_I"], params[prefix + "_D"])
    return LoopGains(g("PTCH_RATE"), g("PTCH_ANG"), g("ALT"), g("RLL_RATE"), g("RLL_ANG"), g("CRS"), g("ARSPD"))


def limits_from(params: Params) -> Limits:
    si = params.si
    return Limits(surface=si("SERVO_TRAVEL"), roll=si("ROLL_LIMIT_DEG"), pitch_max=si("PTCH_LIM_MAX_DEG"),
                  pitch_min=si("PTCH_LIM_MIN_DEG"), roll_rate=si("RLL_RATE_MAX"), pitch_rate=si("PTCH_RATE_MAX"),
                  climb_rate=si("TECS_CLMB_MAX"), sink_rate=si("TECS_SINK_MAX"), altitude_zone=si("ALT_HOLD_ZONE"),
                  throttle_min=si("THR_MIN"), throttle_max=si("THR_MAX"), throttle_trim=si("TRIM_THROTTLE"),
                  airspeed_min=si("AIRSPEED_MIN"), stall_prevention=bool(params["STALL_PREVENTION"]))


def retune(control: StabilityController, params: Params) -> None:
    """A running controller takes changed parameters: new gains, new limits, and the PIDs' output
    clamps the constructor derived from the limits (their integrators and state are kept)."""
    control.set_gains(gains_from(params))
    L = control.limits = limits_from(params)
    c = control
    for pid, lo, hi in ((c.pitch_rate, -L.surface, L.surface), (c.pitch, -L.pitch_rate, L.pitch_rate),
                        (c.altitude, L.pitch_min, L.pitch_max), (c.roll_rate, -L.surface, L.surface),
                        (c.roll, -L.roll_rate, L.roll_rate), (c.course, -L.roll, L.roll),
                        (c.airspeed, L.throttle_min - L.throttle_trim, L.throttle_max - L.throttle_trim)):
        pid.set_limits(lo, hi, pid.integrator_limit)
