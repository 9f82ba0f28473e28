"""Aerodynamic forces and moments: the paper's coefficient list, in body axes.

    CL = CL0 + CLa a + CLq c q/(2V) + CLde de            (blended to a flat plate past stall)
    CD = CD0 + CDa1 a + CDa2 a^2 + CDde f(de) + CDb1 g(b) + CDb2 b^2
    CY = CYb b + CYp b p/(2V) + CYr b r/(2V) + CYda da
    Cl = Clb b + Clp b p/(2V) + Clr b r/(2V) + Clda da
    Cm = Cm0 + Cma a + Cmq c q/(2V) + Cmde de
    Cn = Cnb b + Cnp b p/(2V) + Cnr b r/(2V) + Cnda da
Lift and drag act in the stability frame (perpendicular and parallel to the airspeed projected in
the symmetry plane), the side force along body y, as in Beard & McLain ch. 4.
"""
from __future__ import annotations

import math

from .airframe import Airframe


def stall_blend(af: Airframe, alpha: float) -> float:
    """Beard & McLain eq. 4.10: 0 in attached flow, 1 when fully stalled."""
    m, a0 = af.stall_blend_M, af.alpha_stall
    # Clamp the exponents: the blend saturates long before exp() overflows.
    e1 = math.exp(min(-m * (alpha - a0), 60.0))
    e2 = math.exp(min(m * (alpha + a0), 60.0))
    return (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))


def air_data(ur: float, vr: float, wr: float) -> tuple[float, float, float]:
    """(airspeed, alpha, beta) from the air-relative velocity in body axes."""
    va = math.sqrt(ur * ur + vr * vr + wr * wr)
    if va < 1e-9:
        return 0.0, 0.0, 0.0
    return va, math.atan2(wr, ur), math.asin(max(-1.0, min(1.0, vr / va)))


def coefficients(af: Airframe, alpha: float, beta: float, p_hat: float, q_hat: float, r_hat: float,
                 de: float, da: float) -> tuple[float, float, float, float, float, float]:
    """(CL, CD, CY, Cl, Cm, Cn); p_hat = b p/(2V), q_hat = c q/(2V), r_hat = b r/(2V)."""
    sigma = stall_blend(af, alpha)
    sa, ca = math.sin(alpha), math.cos(alpha)
    cl_flat = 2.0 * math.copysign(sa * sa * ca, alpha)
    cl = (1.0 - sigma) * (af.CL0 + af.CLa * alpha) + sigma * cl_flat + af.CLq * q_hat + af.CLde * de
    f_de = abs(de) if af.CDde_form == "abs" else (de if af.CDde_form == "linear" else de * de)
    g_b = abs(beta) if af.CDb1_form == "abs" else beta
    cd_attached = af.CD0 + af.CDa1 * alpha + af.CDa2 * alpha * alpha
    cd = ((1.0 - sigma) * cd_attached + sigma * 2.0 * sa * sa
          + af.CDde * f_de + af.CDb1 * g_b + af.CDb2 * beta * beta)
    cy = af.CYb * beta + af.CYp * p_hat + af.CYr * r_hat + af.CYda * da
    cl_roll = af.Clb * beta + af.Clp * p_hat + af.Clr * r_hat + af.Clda * da
    cm = af.Cm0 + af.Cma * alpha + af.Cmq * q_hat + af.Cmde * de
    cn = af.Cnb * beta + af.Cnp * p_hat + af.Cnr * r_hat + af.Cnda * da
    return cl, cd, cy, cl_roll, cm, cn


def aero_loads(af: Airframe, rho: float, ur: float, vr: float, wr: float,
               p: float, q: float, r: float, de: float, da: float) -> tuple[float, ...]:
    """(Fx, Fy, Fz, L, M, N, Va, alpha, beta): body-axis forces (N) and moments (N m)."""
    va, alpha, beta = air_data(ur, vr, wr)
    if va < af.min_airspeed:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, va, alpha, beta
    k_lat, k_lon = af.b / (2.0 * va), af.c / (2.0 * va)
    cl, cd, cy, cl_roll, cm, cn = coefficients(af, alpha, beta, k_lat * p, k_lon * q, k_lat * r, de, da)
    qs = 0.5 * rho * va * va * af.S
    sa, ca = math.sin(alpha), math.cos(alpha)
    return (
        qs * (-cd * ca + cl * sa),
        qs * cy,
        qs * (-cd * sa - cl * ca),
        qs * af.b * cl_roll,
        qs * af.c * cm,
        qs * af.b * cn,
        va, alpha, beta,
    )
