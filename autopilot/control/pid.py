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
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from uavmath.rotations import wrap_pi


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


class PID:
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
    ) -> None:
        self.set_gains(kp, ki, kd)
        self.set_limits(out_min, out_max, integrator_limit)
        self.d_filter_tau_s = _finite("d_filter_tau_s", d_filter_tau_s)
        if self.d_filter_tau_s < 0.0:
            raise ValueError(f"d_filter_tau_s must be >= 0, got {d_filter_tau_s!r}")
        self.wrap_error = bool(wrap_error)
        self._alpha_dt = self._alpha_tau = self._alpha = math.nan  # the filter's coefficient for one dt, tau
        # The last update's terms, in PIDInfo's field order; the PIDInfo itself is built only
        # when asked for (building one per update costs more than the update's arithmetic).
        self._terms = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False)
        self._info: PIDInfo | None = None
        self.reset()

    # Gains are plain attributes guarded by properties: settable in flight, state untouched.
    @property
    def kp(self) -> float:
        return self._kp

    @kp.setter
    def kp(self, value: float) -> None:
        self._kp = _finite("kp", value)

    @property
    def ki(self) -> float:
        return self._ki

    @ki.setter
    def ki(self, value: float) -> None:
        self._ki = _finite("ki", value)

    @property
    def kd(self) -> float:
        return self._kd

    @kd.setter
    def kd(self, value: float) -> None:
        self._kd = _finite("kd", value)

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
        self.out_min = out_min
        self.out_max = out_max
        self.integrator_limit = integrator_limit

    def reset(self, measurement: float | None = None) -> None:
        """Clear integrator and derivative memory (mode change, re-engagement).

        With a measurement the next update differentiates against it; without one the
        next update uses a zero derivative. Either way there is no derivative spike.
        """
        if measurement is not None:
            measurement = _finite("measurement", measurement)
        self._integral = 0.0
        self._d_rate = 0.0  # filtered d(measurement)/dt
        self._prev_measurement = measurement

    @property
    def integrator(self) -> float:
        """Integral term, output units."""
        return self._integral

    def set_integrator(self, value: float) -> None:
        """Start the integral term at `value` (output units, within integrator_limit): engaging at a
        known steady state without the transient of winding up to it."""
        value = _finite("value", value)
        lim = self.integrator_limit
        self._integral = value if lim is None else min(lim, max(-lim, value))

    @property
    def info(self) -> PIDInfo:
        if self._info is None:
            self._info = PIDInfo(*self._terms)
        return self._info

    def update(
        self,
        target: float,
        measurement: float,
        dt: float,
        ff: float = 0.0,
        measurement_rate: float | None = None,
    ) -> float:
        # Validate everything before touching state. One sum catches any NaN or inf (this runs
        # seven times per control step); only then is each input examined and the culprit named.
        # A sum of huge finite inputs may overflow: the slow path then finds nothing and goes on.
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

        error = target - measurement
        if self.wrap_error:
            error = wrap_pi(error)

        # Derivative of the measurement (not of the error): no kick on setpoint steps.
        if measurement_rate is not None:
            rate = measurement_rate
        elif self._prev_measurement is None:
            rate = 0.0
        else:
            delta = measurement - self._prev_measurement
            if self.wrap_error:
                delta = wrap_pi(delta)  # crossing +-pi is not a 2 pi jump
            raw = delta / dt
            tau = self.d_filter_tau_s
            if dt != self._alpha_dt or tau != self._alpha_tau:  # nearly always the same: one exp
                # Exact discretisation of 1/(tau s + 1): stable for any dt.
                self._alpha = 1.0 if tau == 0.0 else 1.0 - math.exp(-dt / tau)
                self._alpha_dt, self._alpha_tau = dt, tau
            rate = self._d_rate + self._alpha * (raw - self._d_rate)
        self._d_rate = rate
        self._prev_measurement = measurement

        p = self._kp * error
        d = -self._kd * rate
        base = p + d + ff

        # Conditional integration: integrate freely inside the limits, but never push the
        # output further into saturation; stop exactly at the boundary.
        # (Conditionals rather than min/max: this runs seven times a step, and calls cost.)
        integral = self._integral
        step = self._ki * error * dt
        trial = integral + step
        held = False  # integration cut short by the output limit: the loop is saturated
        out_min, out_max = self.out_min, self.out_max
        if step > 0.0 and base + trial > out_max:
            room = out_max - base
            trial, held = (room if room > integral else integral), True
        elif step < 0.0 and base + trial < out_min:
            room = out_min - base
            trial, held = (room if room < integral else integral), True
        lim = self.integrator_limit
        if lim is not None:
            trial = lim if trial > lim else (-lim if trial < -lim else trial)
        self._integral = trial

        unclamped = p + trial + d + ff  # same order as PIDInfo documents
        output = out_max if unclamped > out_max else (out_min if unclamped < out_min else unclamped)
        self._terms = (target, measurement, p, trial, d, ff, output, held or unclamped != output)
        self._info = None
        return output
