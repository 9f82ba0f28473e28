"""Behaviour of the one PID used by every autopilot loop."""
import math
import random

import numpy as np
import pytest

from autopilot.control.pid import PID, PIDInfo

DT = 0.01


def test_p_only_step_gives_kp_times_error():
    pid = PID(kp=2.0, ki=0.0, kd=0.0, out_min=-10.0, out_max=10.0)
    assert pid.update(1.0, 0.25, DT) == pytest.approx(2.0 * 0.75)
    assert pid.info.p == pytest.approx(1.5)
    assert pid.info.i == 0.0 and pid.info.d == 0.0


def test_integrator_ramps_at_ki_error_dt():
    ki, error = 0.5, 2.0
    pid = PID(kp=0.0, ki=ki, kd=0.0, out_min=-100.0, out_max=100.0)
    outputs = [pid.update(error, 0.0, DT) for _ in range(100)]
    steps = [b - a for a, b in zip(outputs, outputs[1:])]
    assert all(s == pytest.approx(ki * error * DT) for s in steps)
    assert outputs[-1] == pytest.approx(100 * ki * error * DT)


def test_saturation_clamps_and_stops_windup():
    # Plant stuck (measurement held) with a persistent error: a naive integrator would
    # reach ki * e * T = 20 and need ~100 s to unwind once the error reverses.
    pid = PID(kp=0.2, ki=1.0, kd=0.0, out_min=-1.0, out_max=1.0)
    for _ in range(int(20.0 / DT)):
        out = pid.update(1.0, 0.0, DT)
        assert out <= 1.0
    assert out == 1.0 and pid.info.saturated
    assert pid.integrator == pytest.approx(1.0 - 0.2)  # stopped at the saturation boundary

    # Error reverses: output must leave saturation at once and cross zero within seconds.
    first = pid.update(-0.2, 0.0, DT)
    assert first < 1.0 and not pid.info.saturated
    t = DT
    while pid.update(-0.2, 0.0, DT) > 0.0:
        t += DT
        assert t < 5.0, "output stayed positive: integrator wound up"


def test_saturation_low_side_symmetric():
    pid = PID(kp=0.2, ki=1.0, kd=0.0, out_min=-1.0, out_max=1.0)
    for _ in range(2000):
        pid.update(-1.0, 0.0, DT)
    assert pid.info.output == -1.0
    assert pid.integrator == pytest.approx(-0.8)
    assert pid.update(0.2, 0.0, DT) > -1.0


def test_integrator_may_still_unwind_while_saturated():
    # Saturated high by a large feed-forward: integrating downwards must still be allowed.
    pid = PID(kp=0.0, ki=1.0, kd=0.0, out_min=-1.0, out_max=1.0)
    for _ in range(50):
        pid.update(1.0, 0.0, DT)
    before = pid.integrator
    pid.update(-1.0, 0.0, DT, ff=5.0)
    assert pid.info.saturated
    assert pid.integrator == pytest.approx(before - DT)


def test_integrator_limit_is_symmetric():
    pid = PID(kp=0.0, ki=1.0, kd=0.0, out_min=-10.0, out_max=10.0, integrator_limit=0.3)
    for _ in range(200):
        pid.update(1.0, 0.0, DT)
    assert pid.integrator == pytest.approx(0.3)
    for _ in range(400):
        pid.update(-1.0, 0.0, DT)
    assert pid.integrator == pytest.approx(-0.3)


def test_no_derivative_kick_on_setpoint_step():
    pid = PID(kp=1.0, ki=0.0, kd=0.5, out_min=-100.0, out_max=100.0)
    for _ in range(10):
        pid.update(0.0, 0.0, DT)
    # Derivative-of-error would add kd * 10 / dt = 500 here.
    assert pid.update(10.0, 0.0, DT) == pytest.approx(10.0)
    assert pid.info.d == 0.0


def test_derivative_opposes_measurement_motion():
    pid = PID(kp=0.0, ki=0.0, kd=1.0, out_min=-100.0, out_max=100.0, d_filter_tau_s=0.0)
    pid.update(0.0, 0.0, DT)
    assert pid.update(0.0, 0.01, DT) == pytest.approx(-1.0)  # rising at 1 unit/s


def test_measurement_rate_replaces_differentiation():
    pid = PID(kp=0.0, ki=0.0, kd=0.5, out_min=-100.0, out_max=100.0)
    pid.update(0.0, 0.0, DT)
    # The measurement jump is ignored: the given (gyro) rate is used, unfiltered.
    assert pid.update(0.0, 3.0, DT, measurement_rate=2.0) == pytest.approx(-1.0)


def _steady_amplitude(pid, amplitude, omega, dt, periods=10, settle=0.3):
    t, peak = 0.0, 0.0
    t_end = settle + periods * 2.0 * math.pi / omega
    while t < t_end:
        out = pid.update(0.0, amplitude * math.sin(omega * t), dt)
        if t > settle:
            peak = max(peak, abs(out))
        t += dt
    return peak


@pytest.mark.parametrize("freq_hz", [0.5, 8.0, 20.0, 50.0])
def test_derivative_filter_matches_first_order_gain(freq_hz):
    tau, amp = 0.02, 0.1
    omega = 2.0 * math.pi * freq_hz
    dt = 0.01 / omega  # fine enough that differencing and sampling errors are < 0.1 %
    pid = PID(kp=0.0, ki=0.0, kd=1.0, out_min=-1e9, out_max=1e9, d_filter_tau_s=tau)
    measured = _steady_amplitude(pid, amp, omega, dt)
    expected = amp * omega / math.sqrt(1.0 + (omega * tau) ** 2)
    assert measured == pytest.approx(expected, rel=0.01)


def test_derivative_filter_attenuates_noise_against_unfiltered():
    omega, dt, amp = 2.0 * math.pi * 40.0, 1e-4, 0.1
    raw = _steady_amplitude(PID(0.0, 0.0, 1.0, -1e9, 1e9, d_filter_tau_s=0.0), amp, omega, dt)
    filt = _steady_amplitude(PID(0.0, 0.0, 1.0, -1e9, 1e9, d_filter_tau_s=0.02), amp, omega, dt)
    assert raw == pytest.approx(amp * omega, rel=0.01)
    assert filt < 0.25 * raw  # 1/sqrt(1 + (omega tau)^2) = 0.195


def test_wrap_error_takes_the_short_way():
    pid = PID(kp=1.0, ki=0.0, kd=0.0, out_min=-10.0, out_max=10.0, wrap_error=True)
    assert pid.update(math.radians(179.0), math.radians(-179.0), DT) == pytest.approx(math.radians(-2.0))
    assert pid.update(math.radians(-179.0), math.radians(179.0), DT) == pytest.approx(math.radians(2.0))
    plain = PID(kp=1.0, ki=0.0, kd=0.0, out_min=-10.0, out_max=10.0)
    assert plain.update(math.radians(179.0), math.radians(-179.0), DT) == pytest.approx(math.radians(358.0))


def test_wrap_error_derivative_has_no_spike_across_pi():
    pid = PID(kp=0.0, ki=0.0, kd=1.0, out_min=-100.0, out_max=100.0, d_filter_tau_s=0.0, wrap_error=True)
    pid.update(0.0, math.radians(179.0), DT)
    out = pid.update(0.0, math.radians(-179.0), DT)  # moved +2 deg, not -358 deg
    assert out == pytest.approx(-math.radians(2.0) / DT)


def test_reset_clears_integrator_and_derivative_memory():
    pid = PID(kp=1.0, ki=1.0, kd=1.0, out_min=-100.0, out_max=100.0)
    for k in range(100):
        pid.update(1.0, 0.01 * k, DT)
    assert pid.integrator != 0.0
    pid.reset()
    assert pid.integrator == 0.0
    out = pid.update(1.0, 50.0, DT)  # a huge jump from the old measurement: no spike
    assert pid.info.d == 0.0
    assert out == pytest.approx(-49.0 + 1.0 * -49.0 * DT)


def test_reset_with_measurement_primes_the_derivative():
    pid = PID(kp=0.0, ki=0.0, kd=1.0, out_min=-100.0, out_max=100.0, d_filter_tau_s=0.0)
    pid.reset(measurement=2.0)
    assert pid.update(0.0, 2.0, DT) == 0.0
    assert pid.update(0.0, 2.01, DT) == pytest.approx(-1.0)


def test_info_terms_are_consistent():
    rng = random.Random(7)
    pid = PID(kp=1.3, ki=0.7, kd=0.05, out_min=-0.5, out_max=0.8, integrator_limit=0.4)
    for _ in range(500):
        target, meas, ff = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3)
        out = pid.update(target, meas, DT, ff=ff)
        info = pid.info
        assert isinstance(info, PIDInfo)
        assert (info.target, info.actual, info.ff) == (target, meas, ff)
        total = info.p + info.i + info.d + info.ff
        assert out == info.output == min(0.8, max(-0.5, total))
        if total > 0.8 or total < -0.5:
            assert info.saturated
        if info.saturated:
            assert out in (0.8, -0.5)
        assert abs(info.i) <= 0.4


def test_gain_change_keeps_state_and_does_not_bump():
    pid = PID(kp=1.0, ki=1.0, kd=0.0, out_min=-10.0, out_max=10.0)
    for _ in range(100):
        pid.update(1.0, 0.0, DT)
    held = pid.integrator
    pid.set_gains(ki=3.0)
    pid.kp = 2.0
    assert pid.integrator == held
    assert pid.update(0.0, 0.0, DT) == pytest.approx(held)  # zero error: output = stored integral


@pytest.mark.parametrize("dt", [0.0, -0.01, math.nan, math.inf])
def test_bad_dt_raises_and_leaves_state_untouched(dt):
    pid = PID(kp=1.0, ki=1.0, kd=1.0, out_min=-10.0, out_max=10.0)
    pid.update(1.0, 0.0, DT)
    before = (pid.integrator, pid.info)
    with pytest.raises(ValueError, match="dt"):
        pid.update(1.0, 0.0, dt)
    assert (pid.integrator, pid.info) == before


@pytest.mark.parametrize("arg", ["target", "measurement", "ff", "measurement_rate"])
def test_non_finite_inputs_raise_naming_the_argument(arg):
    pid = PID(kp=1.0, ki=1.0, kd=1.0, out_min=-10.0, out_max=10.0)
    pid.update(1.0, 0.0, DT)
    twin = PID(kp=1.0, ki=1.0, kd=1.0, out_min=-10.0, out_max=10.0)
    twin.update(1.0, 0.0, DT)
    kwargs = {"target": 1.0, "measurement": 0.0, "dt": DT, "ff": 0.0, "measurement_rate": None}
    kwargs[arg] = math.nan
    with pytest.raises(ValueError, match=arg):
        pid.update(**kwargs)
    # No NaN got into the state: it still behaves exactly like its twin.
    assert pid.update(0.5, 0.1, DT) == twin.update(0.5, 0.1, DT)


def test_constructor_rejects_bad_limits():
    with pytest.raises(ValueError, match="out_min"):
        PID(1.0, 0.0, 0.0, out_min=1.0, out_max=1.0)
    with pytest.raises(ValueError, match="integrator_limit"):
        PID(1.0, 0.0, 0.0, -1.0, 1.0, integrator_limit=-0.1)
    with pytest.raises(ValueError, match="d_filter_tau_s"):
        PID(1.0, 0.0, 0.0, -1.0, 1.0, d_filter_tau_s=-0.01)


# --- the stability controller's compiled loops ----------------------------------------------

_CONTROLLER_SCRIPT = """
import json, random, sys
from autopilot.control.kernels import kernels
from autopilot.control.from_params import gains_from, limits_from
from autopilot.control.stability import StabilityController
from autopilot.params import Params
c = StabilityController(gains_from(Params()), limits_from(Params()))
rng = random.Random(5)
out = []
for k in range(3000):   # every loop through saturation, wrap-around, the underspeed and back
    v = rng.uniform(5.0, 30.0) if k % 500 < 250 else rng.uniform(13.0, 20.0)
    args = (0.02, rng.uniform(10, 25), rng.uniform(-4, 4), rng.uniform(50, 150), v, rng.uniform(-4, 4),
            rng.uniform(50, 150), rng.uniform(-5, 5), rng.uniform(-1, 1), rng.uniform(-0.5, 0.5),
            rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-1, 1))
    out.append(c.step(*args))
    out.append(c.attitude(0.02, *args[8:11], *args[11:13], v, rng.uniform(-1, 1), rng.uniform(-0.5, 0.5)))
    out.append((c.course_to_roll(0.02, args[2], args[5], 0.1), c.altitude_to_pitch(0.02, *args[3:5], 0.5, v),
                c.airspeed_to_throttle(0.02, args[1], v, accel=0.3 if k % 2 else None), c.underspeed))
print(json.dumps({"jit": kernels().enabled, "out": [repr(o) for o in out]}))
"""


def test_compiled_and_python_controllers_give_the_same_commands_bit_for_bit():
    """numba is an accelerator, not a second controller: with UAV_CONTROL_JIT=0 the same loops
    run as Python and every command of 3000 hostile steps is the same to the last bit."""
    import importlib.util
    import json
    import os
    import subprocess
    import sys
    runs = {}
    for flag in ("1", "0"):
        out = subprocess.run([sys.executable, "-c", _CONTROLLER_SCRIPT], env={**os.environ, "UAV_CONTROL_JIT": flag},
                             capture_output=True, text=True, check=True, timeout=300).stdout
        runs[flag] = json.loads(out.splitlines()[-1])
    assert runs["0"]["jit"] is False and runs["1"]["jit"] is (importlib.util.find_spec("numba") is not None)
    assert runs["1"]["out"] == runs["0"]["out"]
    assert any("True" in o for o in runs["0"]["out"])   # the underspeed was flown


def test_the_kernels_read_each_limit_from_its_own_slot():
    from dataclasses import fields
    from autopilot.control import stability as S
    from autopilot.control.from_params import limits_from
    from autopilot.params import Params
    L = limits_from(Params())
    packed = S._packed(L)
    for f in fields(L):
        assert packed[getattr(S, f.name.upper())] == float(getattr(L, f.name)), f.name


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_input_to_a_loop_is_refused_by_name_and_changes_nothing(bad):
    from autopilot.control.from_params import gains_from, limits_from
    from autopilot.control.stability import StabilityController
    from autopilot.params import Params
    c = StabilityController(gains_from(Params()), limits_from(Params()))
    c.step(0.02, 18.0, 0.1, 100.0, 17.0, 0.0, 99.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    before = c._pids.copy(), c._mem.copy()
    with pytest.raises(ValueError, match="attitude: q must be finite"):
        c.attitude(0.02, 0.0, 0.0, 0.0, bad, 0.0, 18.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="step: climb_rate must be finite"):
        c.step(0.02, 18.0, 0.1, 100.0, 17.0, 0.0, 99.0, bad, 0.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="airspeed_to_throttle: dt must be > 0"):
        c.airspeed_to_throttle(0.0, 18.0, 17.0)
    assert np.array_equal(c._pids, before[0], equal_nan=True) and np.array_equal(c._mem, before[1])


def test_a_copied_controller_flies_on_alone():
    """The Monte Carlo continues one trimmed flight three ways from copies: a copy's PIDs are its
    own rows, not the original's."""
    import copy
    from autopilot.control.from_params import gains_from, limits_from
    from autopilot.control.stability import StabilityController
    from autopilot.params import Params
    c = StabilityController(gains_from(Params()), limits_from(Params()))
    args = (0.02, 18.0, 0.3, 105.0, 17.0, 0.0, 99.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    c.step(*args)
    twin = copy.deepcopy(c)
    assert twin.roll.row.base is twin._pids and np.array_equal(twin._pids, c._pids, equal_nan=True)
    first = twin.step(*args)
    assert not np.array_equal(twin._pids, c._pids, equal_nan=True)   # the copy moved, the original did not
    assert c.step(*args) == first
