"""Aerodynamic forces and moments: the paper's coefficient list, in body axes.

    CL = CL0 + CLa a + CLq c q/(2V) + CLde de            (blended to a flat plate past stall,
                                                          whose loads scale with cos^2 b)
    CD = CD0 + CDa1 a + CDa2 a^2 + CDde f(de) + CDb1 g(b) + CDb2 b^2
    CY = CYb b + CYp b p/(2V) + CYr b r/(2V) + CYda da
    Cl = Clb b + Clp b p/(2V) + Clr b r/(2V) + Clda da
    Cm = Cm0 + Cma a + Cmq c q/(2V) + Cmde de            (blended to a flat plate past stall)
    Cn = Cnb b + Cnp b p/(2V) + Cnr b r/(2V) + Cnda da
Lift and drag act in the stability frame (perpendicular and parallel to the airspeed projected in
the symmetry plane), the side force along body y, as in Beard & McLain ch. 4.

`aero_constants(af)` gathers one airframe's coefficients once; `loads` and `coefficients_at` are the
compiled kernels (see jit.py) the dynamics call four times per RK4 step. `aero_loads`,
`coefficients` and `stall_blend` are the same model as one-off functions of an airframe.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from .airframe import Airframe, numbers_in
from .jit import jit

# Forms of the control-surface drag term f(de) (see the airframe file).
DE_SQUARE, DE_ABS, DE_LINEAR = 0, 1, 2
_FORMS = {"square": DE_SQUARE, "abs": DE_ABS, "linear": DE_LINEAR}

# The airframe's numbers the model reads: the coefficients (CL0 ... Cnp, as the airframe declares
# them), the stall model and the reference geometry.
_FROM_AIRFRAME = numbers_in("aero") + numbers_in("aero_model") + ("S", "b", "c")
AeroConstants = NamedTuple("AeroConstants", [(n, float) for n in _FROM_AIRFRAME] + [
    ("cdde_form", int),   # DE_SQUARE, DE_ABS or DE_LINEAR
    ("cdb1_abs", bool),   # the CDb1 term in |beta| (else beta)
])


def aero_constants(af: Airframe) -> AeroConstants:
    return AeroConstants(*(float(getattr(af, n)) for n in _FROM_AIRFRAME), _FORMS[af.CDde_form],
                         af.CDb1_form == "abs")


@jit
def air_data(ur: float, vr: float, wr: float) -> tuple[float, float, float]:
    """(airspeed, alpha, beta) from the air-relative velocity in body axes."""
    va = math.sqrt(ur * ur + vr * vr + wr * wr)
    if va < 1e-9:
        return 0.0, 0.0, 0.0
    s = vr / va
    return va, math.atan2(wr, ur), math.asin(s if -1.0 < s < 1.0 else (-1.0 if s <= -1.0 else 1.0))


@jit
def blend(k: AeroConstants, alpha: float) -> float:
    """Beard & McLain eq. 4.10: 0 in attached flow, 1 when fully stalled."""
    m, a0 = k.stall_blend_M, k.alpha_stall
    # Clamp the exponents: the blend saturates long before exp() overflows.
    e1 = -m * (alpha - a0)
    e2 = m * (alpha + a0)
    e1 = math.exp(60.0 if e1 > 60.0 else e1)
    e2 = math.exp(60.0 if e2 > 60.0 else e2)
    return (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))


@jit
def coefficients_at(k: AeroConstants, alpha: float, beta: float, p_hat: float, q_hat: float,
                    r_hat: float, de: float, da: float, sa: float, ca: float):
    """(CL, CD, CY, Cl, Cm, Cn); p_hat = b p/(2V), q_hat = c q/(2V), r_hat = b r/(2V);
    sa, ca = sin(alpha), cos(alpha)."""
    sigma = blend(k, alpha)
    attached = 1.0 - sigma
    # The flat plate sees the flow in the symmetry plane: past stall its loads scale with that
    # part's dynamic pressure, cos^2(beta) of the whole (in a wind from abeam, nearly none).
    cb = math.cos(beta)
    flat = sigma * cb * cb
    cl_flat = 2.0 * math.copysign(sa * sa * ca, alpha)
    cl = attached * (k.CL0 + k.CLa * alpha) + flat * cl_flat + k.CLq * q_hat + k.CLde * de
    f_de = abs(de) if k.cdde_form == DE_ABS else (de if k.cdde_form == DE_LINEAR else de * de)
    g_b = abs(beta) if k.cdb1_abs else beta
    cd_attached = k.CD0 + k.CDa1 * alpha + k.CDa2 * alpha * alpha
    cd = (attached * cd_attached + flat * 2.0 * sa * sa
          + k.CDde * f_de + k.CDb1 * g_b + k.CDb2 * beta * beta)
    cy = k.CYb * beta + k.CYp * p_hat + k.CYr * r_hat + k.CYda * da
    cl_roll = k.Clb * beta + k.Clp * p_hat + k.Clr * r_hat + k.Clda * da
    # The flat plate's normal force (its lift and drag resolved on body z) acts flat_plate_cp
    # chords behind the reference point; the linear Cma term holds only in attached flow.
    cn_flat = cl_flat * ca + 2.0 * sa * sa * sa
    cm = (attached * (k.Cm0 + k.Cma * alpha) - flat * k.flat_plate_cp * cn_flat
          + k.Cmq * q_hat + k.Cmde * de)
    cn = k.Cnb * beta + k.Cnp * p_hat + k.Cnr * r_hat + k.Cnda * da
    return cl, cd, cy, cl_roll, cm, cn


@jit
def loads(k: AeroConstants, rho: float, ur: float, vr: float, wr: float, p: float, q: float,
          r: float, de: float, da: float):
    """(Fx, Fy, Fz, L, M, N, Va, alpha, beta): body-axis forces (N) and moments (N m), from
    the air-relative velocity (ur, vr, wr) and the body rates, both in body axes."""
    va, alpha, beta = air_data(ur, vr, wr)
    if va < k.min_airspeed:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, va, alpha, beta
    span, chord = k.b, k.c
    k_lat, k_lon = span / (2.0 * va), chord / (2.0 * va)
    sa, ca = math.sin(alpha), math.cos(alpha)
    cl, cd, cy, cl_roll, cm, cn = coefficients_at(k, alpha, beta, k_lat * p, k_lon * q, k_lat * r,
                                                  de, da, sa, ca)
    qs = 0.5 * rho * va * va * k.S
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
    return blend(aero_constants(af), alpha)


def coefficients(af: Airframe, alpha: float, beta: float, p_hat: float, q_hat: float, r_hat: float,
                 de: float, da: float) -> tuple[float, float, float, float, float, float]:
    """(CL, CD, CY, Cl, Cm, Cn); p_hat = b p/(2V), q_hat = c q/(2V), r_hat = b r/(2V)."""
    return coefficients_at(aero_constants(af), alpha, beta, p_hat, q_hat, r_hat, de, da,
                           math.sin(alpha), math.cos(alpha))


def aero_loads(af: Airframe, rho: float, ur: float, vr: float, wr: float,
               p: float, q: float, r: float, de: float, da: float) -> tuple[float, ...]:
    """(Fx, Fy, Fz, L, M, N, Va, alpha, beta): body-axis forces (N) and moments (N m)."""
    return loads(aero_constants(af), rho, ur, vr, wr, p, q, r, de, da)
