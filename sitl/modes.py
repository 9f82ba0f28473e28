"""Linearisation about trim and the classical modes of motion.

The Jacobian of the same nonlinear model the simulator flies is taken by central differences in the
states (u, v, w, p, q, r, roll, pitch, yaw), with the controls and motor speed held at trim (stick
fixed, constant thrust). Longitudinal (u, w, q, pitch) and lateral (v, p, r, roll) blocks give the
modes: the faster longitudinal pair is the short period, the slower the phugoid; the lateral
complex pair is the Dutch roll, the fast real root the roll subsidence, the slow one the spiral.
Yaw only contributes a zero eigenvalue and is left out.
"""
from __future__ import annotations

import math

import numpy as np

from uavmath.rotations import euler_to_quat, quat_to_euler
from uavmath.surfaces import mix

from .airframe import Airframe
from .dynamics import Model
from .state import I_OMEGA, I_SURF1, I_SURF2, I_U, QUAT, RATES, VEL_BODY
from .trim import TrimCondition, trimmed_point

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw")
LONGITUDINAL = (0, 2, 4, 7)
LATERAL = (1, 3, 5, 6)


def _euler_derivative(model: Model, x0: list[float], inp, y: np.ndarray) -> np.ndarray:
    x = list(x0)
    x[VEL_BODY] = y[0:3]
    x[RATES] = y[3:6]
    phi, theta, psi = y[6:9]
    x[QUAT] = euler_to_quat(phi, theta, psi)
    dx = model.derivative(x, inp)
    p, q, r = y[3:6]
    sp, cp, ct, tt = math.sin(phi), math.cos(phi), math.cos(theta), math.tan(theta)
    return np.array([*dx[VEL_BODY], *dx[RATES],
                     p + tt * (q * sp + r * cp), q * cp - r * sp, (q * sp + r * cp) / ct])


def linearise(af: Airframe, cond: TrimCondition):
    """(A matrix 9x9 over STATE_NAMES, trim result)."""
    result, model, x0, inp = trimmed_point(af, cond)
    y0 = np.array([*x0[VEL_BODY], *x0[RATES], *quat_to_euler(*x0[QUAT])])
    steps = np.array([1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5])
    a = np.zeros((9, 9))
    for j, h in enumerate(steps):
        e = np.zeros(9)
        e[j] = h
        a[:, j] = (_euler_derivative(model, x0, inp, y0 + e) - _euler_derivative(model, x0, inp, y0 - e)) / (2 * h)
    return a, result


def control_derivatives(af: Airframe, cond: TrimCondition) -> np.ndarray:
    """B matrix (9 x 3): state derivatives per unit elevator (rad), aileron (rad) and throttle.

    Throttle acts through the motor's steady speed at the trim airspeed (the motor settles in
    tens of milliseconds, far faster than the airspeed loop it serves).
    """
    from .propulsion import steady_omega
    from .servos import surface_layout
    result, model, x0, inp0 = trimmed_point(af, cond)
    y0 = np.array([*x0[VEL_BODY], *x0[RATES], *quat_to_euler(*x0[QUAT])])
    z = result.unknowns
    de0, da0 = z[3], z[4]

    def f(de: float, da: float, thr: float) -> np.ndarray:
        x = list(x0)
        x[I_SURF1], x[I_SURF2] = mix(surface_layout(af), de, da)
        x[I_OMEGA] = steady_omega(af, thr, inp0.v_battery, x0[I_U], inp0.rho)
        return _euler_derivative(model, x, inp0._replace(throttle=thr), y0)

    b = np.zeros((9, 3))
    h = (1e-4, 1e-4, 1e-3)
    for j in range(3):
        d = [0.0, 0.0, 0.0]
        d[j] = h[j]
        hi = f(de0 + d[0], da0 + d[1], z[5] + d[2])
        lo = f(de0 - d[0], da0 - d[1], z[5] - d[2])
        b[:, j] = (hi - lo) / (2 * h[j])
    return b


def _describe(lam: complex) -> dict:
    re, im = float(lam.real), abs(float(lam.imag))
    wn = math.hypot(re, im)
    d = {"eigenvalue": {"real": re, "imag": im},
         "natural_frequency_rad_s": wn,
         "damping": -re / wn if wn > 0 else 0.0,
         "stable": re < 0.0}
    if im > 1e-9:
        d["period_s"] = 2.0 * math.pi / im
    if re != 0.0:
        # time constant of the envelope; for an unstable mode the time to double is more telling
        d["time_constant_s"] = 1.0 / abs(re)
        if re > 0:
            d["time_to_double_s"] = math.log(2.0) / re
        else:
            d["time_to_half_s"] = math.log(2.0) / -re
    return d


def classify(a: np.ndarray) -> dict:
    lon = np.linalg.eigvals(a[np.ix_(LONGITUDINAL, LONGITUDINAL)])
    lat = np.linalg.eigvals(a[np.ix_(LATERAL, LATERAL)])
    modes: dict[str, dict] = {}
    lon_osc = sorted([l for l in lon if l.imag > 1e-9], key=abs)
    if len(lon_osc) == 2:
        modes["phugoid"], modes["short_period"] = _describe(lon_osc[0]), _describe(lon_osc[1])
    else:  # a pair has split into real roots: order all by speed and name by position
        ordered = sorted(lon, key=abs)
        modes["phugoid"] = _describe(ordered[0])
        modes["short_period"] = _describe(ordered[-1])
    lat_osc = [l for l in lat if l.imag > 1e-9]
    lat_real = sorted([l for l in lat if abs(l.imag) <= 1e-9], key=abs)
    if lat_osc and len(lat_real) == 2:
        modes["dutch_roll"] = _describe(lat_osc[0])
        modes["spiral"], modes["roll"] = _describe(lat_real[0]), _describe(lat_real[1])
    else:
        ordered = sorted(lat, key=abs)
        modes["spiral"], modes["roll"] = _describe(ordered[0]), _describe(ordered[-1])
        modes["dutch_roll"] = _describe(ordered[1])
    order = ("short_period", "phugoid", "roll", "dutch_roll", "spiral")
    return {k: modes[k] for k in order}


def modes(af: Airframe, cond: TrimCondition) -> dict:
    a, result = linearise(af, cond)
    coupled = np.linalg.eigvals(a[:8, :8])
    return {"airspeed_mps": cond.airspeed, "modes": classify(a),
            "coupled_eigenvalues": [{"real": float(l.real), "imag": float(l.imag)} for l in coupled],
            "trim": {"alpha_deg": result.alpha_deg, "elevator_deg": result.elevator_deg,
                     "throttle": result.throttle}}
