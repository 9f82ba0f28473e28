"""Aerodynamic forces and moments: the paper's coefficient list, in body axes.

    CL = CL0 + CLa a + CLq c q/(2V) + CLde de            (blended to a flat plate past stall)
    CD = CD0 + CDa1 a + CDa2 a^2 + CDde f(de) + CDb1 g(b) + CDb2 b^2
    CY = CYb b + CYp b p/(2V) + CYr b r/(2V) + CYda da
    Cl = Clb b + Clp b p/(2V) + Clr b r/(2V) + Clda da
    Cm = Cm0 + Cma a + Cmq c q/(2V) + Cmde de
    Cn = Cnb b + Cnp b p/(2V) + Cnr b r/(2V) + Cnda da
Lift and drag act in the stability frame (perpendicular and parallel to the airspeed projected in
the symmetry plane), the side force along body y, as in Beard & McLain ch. 4.

`Aerodynamics(af)` is the model of one airframe: the simulator builds it once and calls `loads`
four times per RK4 step, so it keeps the coefficients as plain attributes and does its arithmetic
inline. `aero_loads` and `coefficients` are the same model as one-off functions (trim, tests).
"""
from __future__ import annotations

import math

from .airframe import Airframe

_exp, _sin, _cos, _sqrt, _atan2, _asin, _copysign = (math.exp, math.sin, math.cos, math.sqrt, math.atan2,
                                                   math.asin, math.copysign)


def air_data(ur: float, vr: float, wr: float) -> tuple[float, float, float]:
    """(airspeed, alpha, beta) from the air-relative velocity in body axes."""
    va = _sqrt(ur * ur + vr * vr + wr * wr)
    if va < 1e-9:
        return 0.0, 0.0, 0.0
    s = vr / va
    return va, _atan2(wr, ur), _asin(s if -1.0 < s < 1.0 else (-1.0 if s <= -1.0 else 1.0))  # clamped


class Aerodynamics:
    """The coefficient model of one airframe, its numbers read once."""

    def __init__(self, af: Airframe) -> None:
        # Copy every coefficient onto the instance: one attribute load each in the hot path.
        for name in ("CL0", "CLa", "CLq", "CLde", "CD0", "CDa1", "CDa2", "CDde", "CDb1", "CDb2",
                     "CYb", "CYp", "CYr", "CYda", "Clb", "Clp", "Clr", "Clda",
                     "Cm0", "Cma", "Cmq", "Cmde", "Cnb", "Cnp", "Cnr", "Cnda",
                     "alpha_stall", "stall_blend_M", "min_airspeed", "S", "b", "c"):
            setattr(self, name, getattr(af, name))
        # Forms of the control-surface and sideslip drag terms (see the airframe file).
        self.cdde_abs = af.CDde_form == "abs"
        self.cdde_linear = af.CDde_form == "linear"
        self.cdb1_abs = af.CDb1_form == "abs"

    def stall_blend(self, alpha: float) -> float:
        """Beard & McLain eq. 4.10: 0 in attached flow, 1 when fully stalled."""
        m, a0 = self.stall_blend_M, self.alpha_stall
        # Clamp the exponents: the blend saturates long before exp() overflows.
        e1 = -m * (alpha - a0)
        e2 = m * (alpha + a0)
        e1 = _exp(60.0 if e1 > 60.0 else e1)
        e2 = _exp(60.0 if e2 > 60.0 else e2)
        return (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))

    def coefficients(self, alpha: float, beta: float, p_hat: float, q_hat: float, r_hat: float,
                     de: float, da: float, sa: float, ca: float):
        """(CL, CD, CY, Cl, Cm, Cn); p_hat = b p/(2V), q_hat = c q/(2V), r_hat = b r/(2V);
        sa, ca = sin(alpha), cos(alpha)."""
        sigma = self.stall_blend(alpha)
        attached = 1.0 - sigma
        cl_flat = 2.0 * _copysign(sa * sa * ca, alpha)
        cl = attached * (self.CL0 + self.CLa * alpha) + sigma * cl_flat + self.CLq * q_hat + self.CLde * de
        f_de = abs(de) if self.cdde_abs else (de if self.cdde_linear else de * de)
        g_b = abs(beta) if self.cdb1_abs else beta
        cd_attached = self.CD0 + self.CDa1 * alpha + self.CDa2 * alpha * alpha
        cd = (attached * cd_attached + sigma * 2.0 * sa * sa
              + self.CDde * f_de + self.CDb1 * g_b + self.CDb2 * beta * beta)
        cy = self.CYb * beta + self.CYp * p_hat + self.CYr * r_hat + self.CYda * da
        cl_roll = self.Clb * beta + self.Clp * p_hat + self.Clr * r_hat + self.Clda * da
        cm = self.Cm0 + self.Cma * alpha + self.Cmq * q_hat + self.Cmde * de
        cn = self.Cnb * beta + self.Cnp * p_hat + self.Cnr * r_hat + self.Cnda * da
        return cl, cd, cy, cl_roll, cm, cn

    def loads(self, rho: float, ur: float, vr: float, wr: float, p: float, q: float, r: float,
              de: float, da: float):
        """(Fx, Fy, Fz, L, M, N, Va, alpha, beta): body-axis forces (N) and moments (N m), from
        the air-relative velocity (ur, vr, wr) and the body rates, both in body axes."""
        va, alpha, beta = air_data(ur, vr, wr)
        if va < self.min_airspeed:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, va, alpha, beta
        span, chord = self.b, self.c
        k_lat, k_lon = span / (2.0 * va), chord / (2.0 * va)
        sa, ca = _sin(alpha), _cos(alpha)
        cl, cd, cy, cl_roll, cm, cn = self.coefficients(alpha, beta, k_lat * p, k_lon * q, k_lat * r,
                                                        de, da, sa, ca)
        qs = 0.5 * rho * va * va * self.S
        return (
            qs * (-cd * ca + cl * sa),
            qs * cy,
            qs * (-cd * sa - cl * ca),
            qs * span * cl_roll,
            qs * chord * cm,
            qs * span * cn,
            va, alpha, beta,
        )


def stall_blend(af: Airframe, alpha: float) -> float:
    """Beard & McLain eq. 4.10: 0 in attached flow, 1 when fully stalled."""
    return Aerodynamics(af).stall_blend(alpha)


def coefficients(af: Airframe, alpha: float, beta: float, p_hat: float, q_hat: float, r_hat: float,
                 de: float, da: float) -> tuple[float, float, float, float, float, float]:
    """(CL, CD, CY, Cl, Cm, Cn); p_hat = b p/(2V), q_hat = c q/(2V), r_hat = b r/(2V)."""
    return Aerodynamics(af).coefficients(alpha, beta, p_hat, q_hat, r_hat, de, da,
                                         math.sin(alpha), math.cos(alpha))


def aero_loads(af: Airframe, rho: float, ur: float, vr: float, wr: float,
               p: float, q: float, r: float, de: float, da: float) -> tuple[float, ...]:
    """(Fx, Fy, Fz, L, M, N, Va, alpha, beta): body-axis forces (N) and moments (N m)."""
    return Aerodynamics(af).loads(rho, ur, vr, wr, p, q, r, de, da)
