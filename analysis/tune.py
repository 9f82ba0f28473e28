"""Successive loop closure of the seven cascaded loops on the linearised flight model.

Beard & McLain, "Small Unmanned Aircraft", ch. 6: each loop is closed on a low-order transfer
function read off the linear model (A, B from `sitl.modes`), the inner loop first, each outer loop
a fixed bandwidth ratio slower than the one inside it. The inner loops are designed as PD pairs
(angle P + rate damping) and mapped onto the paper's cascade: rate loop P = the PD's rate gain,
angle loop P = PD angle gain / rate gain. Margins are then computed for each loop with the servo
(second order, from the airframe) and the 50 Hz sample-and-hold in the loop, at several airspeeds,
with the gains fixed at the design point.
"""
from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from autopilot.control.stability import Gains, LoopGains
from sitl.airframe import Airframe
from sitl.modes import control_derivatives, linearise
from sitl.trim import TrimCondition
from uavmath.constants import STANDARD_GRAVITY as G

# Design choices (bandwidths in rad/s). The servo (40 rad/s) and the 50 Hz loop bound the inner
# loops; each outer loop is 10-20x slower than the loop it commands, as B&M recommend.
ROLL_WN, ROLL_ZETA = 10.0, 0.9
PITCH_ERR_FULL = math.radians(45.0)   # pitch error that commands full elevator (B&M kp = de_max/e_max)
PITCH_ZETA = 0.8
COURSE_RATIO, COURSE_ZETA = 30.0, 1.0
ALT_RATIO, ALT_ZETA = 20.0, 0.9
AIRSPEED_WN, AIRSPEED_ZETA = 2.0, 0.9
ROLL_RATE_I_ZERO = 0.5    # rad/s: rate-loop integrator zeros, below each loop's crossover
PITCH_RATE_I_ZERO = 3.0
CONTROL_DT = 0.02


def transfer_coefficients(af: Airframe, airspeed: float) -> dict:
    cond = TrimCondition(airspeed)
    a, _ = linearise(af, cond)
    b = control_derivatives(af, cond)
    iu, iw, ip, iq = 0, 2, 3, 4
    return {
        "a_phi1": -a[ip, ip], "a_phi2": b[ip, 1],
        "a_theta1": -(a[iw, iw] + a[iq, iq]),
        "a_theta2": a[iw, iw] * a[iq, iq] - a[iq, iw] * a[iw, iq],
        "a_theta3": -b[iq, 0],  # nose-up acceleration per negative (trailing edge up) elevator
        "a_V1": -a[iu, iu], "a_V2": b[iu, 2], "z_w": -a[iw, iw], "airspeed": airspeed,
    }


def design(af: Airframe, airspeed: float = 18.0) -> tuple[LoopGains, dict]:
    c = transfer_coefficients(af, airspeed)
    travel = af.servo_travel
    # Roll: PD  da = kp (phi_c - phi) - kd p  placing s^2 + (a1 + a2 kd) s + a2 kp.
    kp_phi = ROLL_WN ** 2 / c["a_phi2"]
    kd_phi = max((2 * ROLL_ZETA * ROLL_WN - c["a_phi1"]) / c["a_phi2"], 0.002)
    # Pitch: PD on the short-period pair; kp from full elevator at PITCH_ERR_FULL.
    kp_th = travel / PITCH_ERR_FULL
    wn_th = math.sqrt(c["a_theta2"] + kp_th * c["a_theta3"])
    kd_th = max((2 * PITCH_ZETA * wn_th - c["a_theta1"]) / c["a_theta3"], 0.002)
    dc_th = kp_th * c["a_theta3"] / wn_th ** 2
    # Course: chi/phi = (g/V)/s, PI.  Altitude: h/theta = V/s, PI.  Airspeed: a_V2/(s + a_V1), PI.
    w_chi = ROLL_WN / COURSE_RATIO
    w_h = wn_th / ALT_RATIO
    v = airspeed
    gains = LoopGains(
        roll_rate=Gains(kd_phi, kd_phi * ROLL_RATE_I_ZERO, 0.0),
        roll=Gains(kp_phi / kd_phi, 0.0, 0.0),
        # a quarter of B&M's course integral: the full one winds up through every fillet turn
        # and doubles the cross-track error on survey legs (median 3 m -> 15 m on a lawnmower)
        course=Gains(2 * COURSE_ZETA * w_chi * v / G, 0.25 * w_chi ** 2 * v / G, 0.0),
        pitch_rate=Gains(kd_th, kd_th * PITCH_RATE_I_ZERO, 0.0),
        pitch=Gains(kp_th / kd_th, 0.5 * kp_th / kd_th, 0.0),
        # climb-rate damping (D on the measured climb rate): the pitch loop and phugoid lag the
        # altitude loop; a quarter second of rate lead takes its overshoot from 53 % to 24 %
        altitude=Gains(2 * ALT_ZETA * w_h / v, w_h ** 2 / v, 0.25 * 2 * ALT_ZETA * w_h / v),
        airspeed=Gains((2 * AIRSPEED_ZETA * AIRSPEED_WN - c["a_V1"]) / c["a_V2"],
                       AIRSPEED_WN ** 2 / c["a_V2"], 0.0),
    )
    report = {"coefficients": c, "roll_wn": ROLL_WN, "pitch_wn": wn_th, "pitch_dc_gain_pd": dc_th,
              "course_wn": w_chi, "altitude_wn": w_h, "airspeed_wn": AIRSPEED_WN}
    return gains, report


def _servo(af: Airframe, s):
    wn, z = af.servo_wn, af.servo_zeta
    return wn * wn / (s * s + 2 * z * wn * s + wn * wn)


def _delay(s):
    # sample-and-hold plus one sample of computation, as a pure delay of 1.5 samples
    return np.exp(-1.5 * CONTROL_DT * s)


def _margins(loop) -> dict:
    """Phase margin at the first gain crossover and gain margin at the first -180 deg crossing,
    from the continuous phase (unwrapped from low frequency, where it lies in (-360, 0])."""
    w = np.logspace(-2, 3, 20000)
    l = loop(1j * w)
    mag = np.abs(l)
    ph = np.unwrap(np.angle(l))
    if ph[0] > 0:
        ph = ph - 2 * math.pi
    out = {"crossover_rad_s": None, "phase_margin_deg": None, "gain_margin_db": None}
    idx = np.where((mag[:-1] >= 1) & (mag[1:] < 1))[0]
    if len(idx):
        k = idx[0]
        out["crossover_rad_s"] = float(w[k])
        out["phase_margin_deg"] = float(180.0 + math.degrees(ph[k]))
    cross = np.where((ph[:-1] > -math.pi) & (ph[1:] <= -math.pi))[0]
    if len(cross):
        out["gain_margin_db"] = float(-20 * math.log10(mag[cross[0]]))
    return out


def _pi(g: Gains, s):
    return g.kp + g.ki / s


def _open_loops(af: Airframe, gains: LoopGains, c: dict) -> dict:
    """Each loop's open-loop transfer function (broken at its output, the loops inside it closed)."""
    def roll_rate_loop(s):
        return _pi(gains.roll_rate, s) * _servo(af, s) * _delay(s) * c["a_phi2"] / (s + c["a_phi1"])

    def roll_loop(s):
        lp = roll_rate_loop(s)
        return _pi(gains.roll, s) * lp / (1 + lp) / s

    def pitch_rate_loop(s):
        # q / (-elevator) on the short-period pair: zero at the heave damping -Zw
        plant = c["a_theta3"] * (s + c["z_w"]) / (s * s + c["a_theta1"] * s + c["a_theta2"])
        return _pi(gains.pitch_rate, s) * _servo(af, s) * _delay(s) * plant

    def pitch_loop(s):
        lq = pitch_rate_loop(s)
        return _pi(gains.pitch, s) * lq / (1 + lq) / s

    def course_loop(s):
        # chi / phi = (g/V) / s (coordinated turn)
        lr = roll_loop(s)
        return _pi(gains.course, s) * lr / (1 + lr) * G / c["airspeed"] / s

    def altitude_loop(s):
        # h / theta = V/s through the flight path, which lags the pitch by the heave time 1/Zw;
        # the loop's D acts on the measured climb rate, so it sits in the loop as kd s
        lt = pitch_loop(s)
        h_theta = c["airspeed"] * c["z_w"] / (s + c["z_w"]) / s
        return (_pi(gains.altitude, s) + gains.altitude.kd * s) * lt / (1 + lt) * h_theta

    def airspeed_loop(s):
        # throttle -> airspeed a_V2 / (s + a_V1) (the motor settles far faster), the loop's delay
        return _pi(gains.airspeed, s) * _delay(s) * c["a_V2"] / (s + c["a_V1"])

    return {"roll_rate": roll_rate_loop, "roll": roll_loop, "pitch_rate": pitch_rate_loop,
            "pitch": pitch_loop, "course": course_loop, "altitude": altitude_loop,
            "airspeed": airspeed_loop}


INNER_LOOPS = ("roll_rate", "roll", "pitch_rate", "pitch")


def inner_loop_margins(af: Airframe, gains: LoopGains, airspeed: float,
                       coefficients: dict | None = None) -> dict:
    """Loop-at-a-time margins of the four attitude loops (outer loop broken, inner closed).
    `coefficients`: transfer_coefficients(af, airspeed), when the caller has them already."""
    return loop_margins(af, gains, airspeed, coefficients, INNER_LOOPS)


def loop_margins(af: Airframe, gains: LoopGains, airspeed: float, coefficients: dict | None = None,
                 loops: tuple[str, ...] | None = None) -> dict:
    """Loop-at-a-time margins of the seven loops (or of `loops`): the attitude loops as in
    inner_loop_margins, the course, altitude and airspeed loops on their B&M low-order plants
    with the attitude loops closed inside them."""
    c = coefficients or transfer_coefficients(af, airspeed)
    tfs = _open_loops(af, gains, c)
    return {name: _margins(tfs[name]) for name in (loops or tuple(tfs))}


def rounded(g: LoopGains, digits: int = 4) -> LoopGains:
    def r(x: float) -> float:
        return float(f"{x:.{digits}g}")
    return LoopGains(**{k: Gains(r(v.kp), r(v.ki), r(v.kd)) for k, v in
                        ((n, getattr(g, n)) for n in asdict(g))})
