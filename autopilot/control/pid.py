"""The one PID controller used by every loop of the autopilot.

Design choices:
- derivative on measurement, so setpoint steps never kick the output;
- the finite-difference derivative is low-passed (first order, time constant d_filter_tau_s);
  a measured rate (e.g. gyro for an angle loop) replaces it and is used unfiltered, because
  the estimator already filters it and extra lag in the damping path costs phase margin;
- the integrator stores the integral *term* (ki already applied, output units), so changing
  ki in flight does not bump the output, and integrator_limit is in output units;
- anti-windup by conditional integration: never integrate in the direction that deepens
  output saturation, and stop exactly at the saturation boundary;
- inputs are validated before any state changes, so a NaN can never get into the state.

The arithmetic is one function, `pid_update`, over a PID's row of floats (gains, limits, memory
and the last update's terms, slots named below). The stability controller keeps its seven PIDs
as the rows of one array and runs whole loops in compiled kernels (stability.py, kernels.py)
that compile it in; `PID` is the object view of one row.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavmath.rotations import wrap_pi

from .kernels import kernels

# A PID's row: its gains and limits, its memory, then the last update's terms (PIDInfo's order).
(KP, KI, KD, OUT_MIN, OUT_MAX, I_LIMIT, TAU, WRAP, INTEGRAL, D_RATE, PREV, HAS_PREV, ALPHA_DT, ALPHA_TAU, ALPHA,
 TARGET, ACTUAL, P, I, D, FF, OUTPUT, SATURATED) = range(23)
WIDTH = 23


@dataclass(frozen=True)
class PIDInfo:
    """Terms of the last update, for logs and tests.

    output == clamp(p + i + d + ff); saturated: the output sits at a limit because the
    controller asked for more (including when the integrator was held at the boundary).
    """

    target: float
    actual: float
    p: float
    i: float
    d: float
    ff: float
    output: float
    saturated: bool


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def pid_update(s, target: float, measurement: float, dt: float, ff: float, rate_in: float, has_rate: bool) -> float:
    """One update of the PID in row `s` (inputs already checked finite, dt > 0): its output."""
    error = target - measurement
    wrap = s[WRAP] != 0.0
    if wrap:
        error = wrap_pi(error)

    # Derivative of the measurement (not of the error): no kick on setpoint steps.
    if has_rate:
        rate = rate_in
    elif s[HAS_PREV] == 0.0:
        rate = 0.0
    else:
        delta = measurement - s[PREV]
        if wrap:
            delta = wrap_pi(delta)  # crossing +-pi is not a 2 pi jump
        raw = delta / dt
        tau = s[TAU]
        if dt != s[ALPHA_DT] or tau != s[ALPHA_TAU]:  # nearly always the same: one exp
            # Exact discretisation of 1/(tau s + 1): stable for any dt.
            s[ALPHA] = 1.0 if tau == 0.0 else 1.0 - math.exp(-dt / tau)
            s[ALPHA_DT] = dt
            s[ALPHA_TAU] = tau
        rate = s[D_RATE] + s[ALPHA] * (raw - s[D_RATE])
    s[D_RATE] = rate
    s[PREV] = measurement
    s[HAS_PREV] = 1.0

    p = s[KP] * error
    d = -s[KD] * rate
    base = p + d + ff

    # Conditional integration: integrate freely inside the limits, but never push the
    # output further into saturation; stop exactly at the boundary.
    integral = s[INTEGRAL]
    step = s[KI] * error * dt
    trial = integral + step
    held = False  # integration cut short by the output limit: the loop is saturated
    out_min, out_max = s[OUT_MIN], s[OUT_MAX]
    if step > 0.0 and base + trial > out_max:
        room = out_max - base
        trial = room if room > integral else integral
        held = True
    elif step < 0.0 and base + trial < out_min:
        room = out_min - base
        trial = room if room < integral else integral
        held = True
    lim = s[I_LIMIT]   # inf: no limit
    trial = lim if trial > lim else (-lim if trial < -lim else trial)
    s[INTEGRAL] = trial

    unclamped = p + trial + d + ff  # same order as PIDInfo documents
    output = out_max if unclamped > out_max else (out_min if unclamped < out_min else unclamped)
    s[TARGET] = target
    s[ACTUAL] = measurement
    s[P] = p
    s[I] = trial
    s[D] = d
    s[FF] = ff
    s[OUTPUT] = output
    s[SATURATED] = 1.0 if held or unclamped != output else 0.0
    return output


class PID:
    """One loop's PID: the object view of its row (`row`: a row of a controller's array, or its own)."""

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        out_min: float,
        out_max: float,
        d_filter_tau_s: float = 0.02,
        integrator_limit: float | None = None,
        wrap_error: bool = False,
        row: np.ndarray | None = None,
    ) -> None:
        kernels()   # compiled (or loaded) now, not at the first update
        self.row = np.zeros(WIDTH) if row is None else row
        self.row[ALPHA_DT] = self.row[ALPHA_TAU] = math.nan  # the filter's coefficient: for no dt yet
        self.set_gains(kp, ki, kd)
        self.set_limits(out_min, out_max, integrator_limit)
        self.d_filter_tau_s = d_filter_tau_s
        self.row[WRAP] = 1.0 if wrap_error else 0.0
        self.reset()

    # Gains and limits are slots of the row guarded by properties: settable in flight, state untouched.
    def _slot(index: int, name: str):
        def get(self) -> float:
            return float(self.row[index])

        def put(self, value: float) -> None:
            self.row[index] = _finite(name, value)
        return property(get, put)

    kp = _slot(KP, "kp")
    ki = _slot(KI, "ki")
    kd = _slot(KD, "kd")
    out_min = property(lambda self: float(self.row[OUT_MIN]))
    out_max = property(lambda self: float(self.row[OUT_MAX]))
    del _slot

    @property
    def d_filter_tau_s(self) -> float:
        return float(self.row[TAU])

    @d_filter_tau_s.setter
    def d_filter_tau_s(self, value: float) -> None:
        value = _finite("d_filter_tau_s", value)
        if value < 0.0:
            raise ValueError(f"d_filter_tau_s must be >= 0, got {value!r}")
        self.row[TAU] = value

    @property
    def wrap_error(self) -> bool:
        return bool(self.row[WRAP])

    @property
    def integrator_limit(self) -> float | None:
        lim = float(self.row[I_LIMIT])
        return None if lim == math.inf else lim

    def set_gains(self, kp: float | None = None, ki: float | None = None, kd: float | None = None) -> None:
        """Change any of the gains without touching integrator or derivative state."""
        if kp is not None:
            self.kp = kp
        if ki is not None:
            self.ki = ki
        if kd is not None:
            self.kd = kd

    def set_limits(self, out_min: float, out_max: float, integrator_limit: float | None) -> None:
        """Change output limits and integrator limit (all three, so none is dropped by accident)."""
        out_min = _finite("out_min", out_min)
        out_max = _finite("out_max", out_max)
        if not out_min < out_max:
            raise ValueError(f"out_min ({out_min}) must be < out_max ({out_max})")
        if integrator_limit is not None:
            integrator_limit = _finite("integrator_limit", integrator_limit)
            if integrator_limit < 0.0:
                raise ValueError(f"integrator_limit must be >= 0, got {integrator_limit!r}")
        self.row[OUT_MIN] = out_min
        self.row[OUT_MAX] = out_max
        self.row[I_LIMIT] = math.inf if integrator_limit is None else integrator_limit

    def reset(self, measurement: float | None = None) -> None:
        """Clear integrator and derivative memory (mode change, re-engagement).

        With a measurement the next update differentiates against it; without one the
        next update uses a zero derivative. Either way there is no derivative spike.
        """
        if measurement is not None:
            measurement = _finite("measurement", measurement)
        self.row[INTEGRAL] = 0.0
        self.row[D_RATE] = 0.0  # filtered d(measurement)/dt
        self.row[PREV] = 0.0 if measurement is None else measurement
        self.row[HAS_PREV] = 0.0 if measurement is None else 1.0

    @property
    def integrator(self) -> float:
        """Integral term, output units."""
        return float(self.row[INTEGRAL])

    def set_integrator(self, value: float) -> None:
        """Start the integral term at `value` (output units, within integrator_limit): engaging at a
        known steady state without the transient of winding up to it."""
        value = _finite("value", value)
        lim = float(self.row[I_LIMIT])
        self.row[INTEGRAL] = min(lim, max(-lim, value))

    @property
    def info(self) -> PIDInfo:
        r = self.row
        return PIDInfo(*(float(v) for v in r[TARGET:SATURATED]), bool(r[SATURATED]))

    def update(
        self,
        target: float,
        measurement: float,
        dt: float,
        ff: float = 0.0,
        measurement_rate: float | None = None,
    ) -> float:
        # Validate everything before touching state. One sum catches any NaN or inf; only then is
        # each input examined and the culprit named. A sum of huge finite inputs may overflow:
        # the slow path then finds nothing and goes on.
        rate_in = 0.0 if measurement_rate is None else measurement_rate
        if not (math.isfinite(target + measurement + dt + ff + rate_in) and dt > 0.0):
            target = _finite("target", target)
            measurement = _finite("measurement", measurement)
            dt = _finite("dt", dt)
            if dt <= 0.0:
                raise ValueError(f"dt must be > 0, got {dt!r}")
            ff = _finite("ff", ff)
            if measurement_rate is not None:
                measurement_rate = _finite("measurement_rate", measurement_rate)
        return float(kernels().update(self.row, float(target), float(measurement), float(dt), float(ff), float(rate_in),
                             measurement_rate is not None))
