"""STALL_PREVENTION as ArduPlane's: the bank is limited to what AIRSPEED_MIN allows at the present
airspeed, and in a bank the airspeed commanded is at least AIRSPEED_MIN / sqrt(cos(bank)) (TECS's
minimum times the load factor's square root). 0 turns both off."""
import math

import pytest

from autopilot.control.from_params import limits_from
from autopilot.control.stability import PAPER_GAINS, StabilityController
from autopilot.params import Params


def _controller(**values) -> StabilityController:
    p = Params()
    for k, v in values.items():
        p.set(k, v)
    return StabilityController(PAPER_GAINS, limits_from(p))


def test_airspeed_floor_is_the_minimum_times_the_square_root_of_the_load_factor():
    c = _controller()
    vmin = c.limits.airspeed_min
    assert c.airspeed_floor(0.0, 20.0) == pytest.approx(vmin)
    assert c.airspeed_floor(math.radians(30.0), 20.0) == pytest.approx(vmin / math.sqrt(math.cos(math.radians(30.0))))
    assert c.airspeed_floor(math.radians(-45.0), 25.0) == pytest.approx(vmin / math.sqrt(math.cos(math.radians(45.0))))
    # the bank it can fly, not the bank asked for: ROLL_LIMIT_DEG caps the floor's bank
    assert c.airspeed_floor(math.radians(80.0), 30.0) == pytest.approx(c.airspeed_floor(c.limits.roll, 30.0))


def test_bank_limit_follows_the_airspeed_and_stall_prevention_0_removes_both():
    c = _controller()
    vmin = c.limits.airspeed_min
    assert c.bank_limit(vmin * 0.9) == pytest.approx(math.radians(10.0))
    assert c.bank_limit(vmin * math.sqrt(2.0)) == pytest.approx(math.radians(60.0))
    off = _controller(STALL_PREVENTION=0)
    assert off.bank_limit(vmin * 0.9) == off.limits.roll
    assert off.airspeed_floor(math.radians(45.0), 20.0) == off.limits.airspeed_min


def test_stall_prevention_is_arduplanes_int8_on_by_default():
    p = Params()
    assert p["STALL_PREVENTION"] == 1
    with pytest.raises(ValueError):
        p.set("STALL_PREVENTION", 2)
