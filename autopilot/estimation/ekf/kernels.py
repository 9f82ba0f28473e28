"""The covariance arithmetic as plain loops, compiled with numba when it is installed.

A 17x17 product through numpy costs a BLAS call whose overhead (and, on a loaded machine, its
threads) dwarfs the 10 000 multiplications; compiled loops do the prediction in microseconds. As in
sitl/jit.py: without numba, or with UAV_EKF_JIT=0, the same functions run as Python (slowly, the
same numbers). Compiled code is cached beside the source, so only a machine's first run compiles.
"""
from __future__ import annotations

import numpy as np

from uavmath.jit import compiler

ENABLED, _jit = compiler("UAV_EKF_JIT")


@_jit
def predict_cov(cov, phi, q_step):
    """cov <- phi cov phi^T + diag(q_step), symmetric (phi: 17x17, mostly identity)."""
    n = cov.shape[0]
    tmp = _matmul(phi, cov)
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(n):
                s += tmp[i, k] * phi[j, k]
            cov[i, j] = s
            cov[j, i] = s
        cov[i, i] += q_step[i]


@_jit
def _matmul(a, b):
    n, m, p = a.shape[0], a.shape[1], b.shape[1]
    out = np.zeros((n, p))
    for i in range(n):
        for k in range(m):
            aik = a[i, k]
            if aik != 0.0:
                for j in range(p):
                    out[i, j] += aik * b[k, j]
    return out


@_jit
def fuse_scalar(cov, h, innov, var, dx):
    """One scalar Kalman update: dx <- K innov, cov <- cov - K (cov h)^T; returns the innovation
    variance. h may be sparse (a measurement of a few states)."""
    n = cov.shape[0]
    ph = h.copy()
    for i in range(n):
        s = 0.0
        for j in range(n):
            if h[j] != 0.0:
                s += cov[i, j] * h[j]
        ph[i] = s
    s = var
    for i in range(n):
        s += h[i] * ph[i]
    for i in range(n):
        k = ph[i] / s
        dx[i] = k * innov
        for j in range(n):
            cov[i, j] -= k * ph[j]
    return s


@_jit
def innovation_variance(cov, h, var):
    n = cov.shape[0]
    s = var
    for i in range(n):
        if h[i] != 0.0:
            for j in range(n):
                s += h[i] * cov[i, j] * h[j]
    return s


@_jit
def dcm(x, r):
    """r <- the rotation (body to NED) of the quaternion x[0:4]."""
    q0, q1, q2, q3 = x[0], x[1], x[2], x[3]
    r[0, 0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    r[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    r[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    r[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    r[1, 1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    r[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    r[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    r[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    r[2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3


@_jit
def rotate(x, ax, ay, az):
    """x[0:4] <- x[0:4] (x) exp(a), a a rotation vector in the body frame (rad), exact; unit."""
    angle = np.sqrt(ax * ax + ay * ay + az * az)
    if angle < 1e-9:
        d0, d1, d2, d3 = 1.0, 0.5 * ax, 0.5 * ay, 0.5 * az
    else:
        s = np.sin(0.5 * angle) / angle
        d0, d1, d2, d3 = np.cos(0.5 * angle), s * ax, s * ay, s * az
    q0, q1, q2, q3 = x[0], x[1], x[2], x[3]
    n0 = q0 * d0 - q1 * d1 - q2 * d2 - q3 * d3
    n1 = q0 * d1 + q1 * d0 + q2 * d3 - q3 * d2
    n2 = q0 * d2 - q1 * d3 + q2 * d0 + q3 * d1
    n3 = q0 * d3 + q1 * d2 - q2 * d1 + q3 * d0
    nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
    x[0], x[1], x[2], x[3] = n0 / nn, n1 / nn, n2 / nn, n3 / nn


@_jit
def fuse_inject(x, cov, h, innov, var, dx, r):
    """fuse_scalar, then the error estimate moved into the nominal state x (the error state is
    zero again): the attitude rotated by dx[0:3] (body frame, exact), the rest added; r follows."""
    fuse_scalar(cov, h, innov, var, dx)
    rotate(x, dx[0], dx[1], dx[2])
    for i in range(3, 17):   # error state i is nominal x[i + 1] (the quaternion has four)
        x[i + 1] += dx[i]
    dcm(x, r)


@_jit
def _compass_row(r, field, m, i, h):
    """h <- row i of the compass's dh/dtheta = [R^T B]x (zero elsewhere), B the earth field;
    returns the innovation m[i] - (R^T B)[i]."""
    b0 = r[0, 0] * field[0] + r[1, 0] * field[1] + r[2, 0] * field[2]
    b1 = r[0, 1] * field[0] + r[1, 1] * field[1] + r[2, 1] * field[2]
    b2 = r[0, 2] * field[0] + r[1, 2] * field[1] + r[2, 2] * field[2]
    h[:] = 0.0
    if i == 0:
        h[1], h[2] = -b2, b1
        return m[0] - b0
    if i == 1:
        h[0], h[2] = b2, -b0
        return m[1] - b1
    h[0], h[1] = -b1, b0
    return m[2] - b2


@_jit
def compass_ratios(cov, r, field, m, var, gate, h, ratios):
    """ratios <- each compass axis's test ratio (EKF3's: innovation squared over gate^2 times its
    variance). h is a 17-float scratch."""
    for i in range(3):
        innov = _compass_row(r, field, m, i, h)
        ratios[i] = innov * innov / (gate * gate * innovation_variance(cov, h, var))


@_jit
def fuse_compass(x, cov, r, field, m, var, h, dx):
    """The three compass axes fused one after another, each against the prediction the last
    fusion left (fuse_inject). h is a 17-float scratch."""
    for i in range(3):
        innov = _compass_row(r, field, m, i, h)
        fuse_inject(x, cov, h, innov, var, dx, r)


@_jit
def air_row(x, r, axis, h):
    """The air-relative velocity in the body frame, a = R^T (v - w) (w the wind, none vertical),
    returned as (a0, a1, a2); h <- the row of a[axis] (0: along the nose, what the pitot reads;
    1: sideways, the synthetic sideslip's): d/dtheta from a' = a - theta x a, d/dv R's column,
    d/dw minus its horizontal part."""
    rel0, rel1, rel2 = x[4] - x[16], x[5] - x[17], x[6] - 0.0
    a0 = r[0, 0] * rel0 + r[1, 0] * rel1 + r[2, 0] * rel2
    a1 = r[0, 1] * rel0 + r[1, 1] * rel1 + r[2, 1] * rel2
    a2 = r[0, 2] * rel0 + r[1, 2] * rel1 + r[2, 2] * rel2
    h[:] = 0.0
    if axis == 0:
        h[1], h[2] = -a2, a1
    else:
        h[0], h[2] = a2, -a0
    for i in range(3):
        h[3 + i] = r[i, axis]
    h[15], h[16] = -r[0, axis], -r[1, axis]
    return a0, a1, a2


@_jit
def predict(x, cov, phi, gyro, accel, dt, q_rate, rates, r_out):
    """Strapdown and covariance over dt: x = q(4) v(3) p(3) bg(3) ba(3) w(2), in place. phi is a
    17x17 scratch that starts as the identity; rates receives the bias-corrected body rates, r_out
    the rotation (body to NED) of the new attitude."""
    wx, wy, wz = gyro[0] - x[10], gyro[1] - x[11], gyro[2] - x[12]
    fx, fy, fz = accel[0] - x[13], accel[1] - x[14], accel[2] - x[15]
    rates[0], rates[1], rates[2] = wx, wy, wz
    r = np.empty((3, 3))
    dcm(x, r)
    a = np.empty(3)
    for i in range(3):
        a[i] = r[i, 0] * fx + r[i, 1] * fy + r[i, 2] * fz
    a[2] += 9.80665
    for i in range(3):
        x[7 + i] += (x[4 + i] + 0.5 * dt * a[i]) * dt
        x[4 + i] += a[i] * dt
    # q <- q (x) exp(w dt), exact for a constant rate over the step.
    ax, ay, az = wx * dt, wy * dt, wz * dt
    rotate(x, ax, ay, az)
    # Phi = I + A dt (docs/ekf.md): theta-theta I - [w dt]x, theta-bg -I dt, v-theta -R [f]x dt,
    # v-ba -R dt, p-v I dt.
    phi[0, 1], phi[0, 2], phi[1, 0] = az, -ay, -az
    phi[1, 2], phi[2, 0], phi[2, 1] = ax, ay, -ax
    for i in range(3):
        phi[i, 9 + i] = -dt
        phi[6 + i, 3 + i] = dt
        # (R [f]x) row i: (r_i1 fz - r_i2 fy, r_i2 fx - r_i0 fz, r_i0 fy - r_i1 fx)
        phi[3 + i, 0] = -dt * (r[i, 1] * fz - r[i, 2] * fy)
        phi[3 + i, 1] = -dt * (r[i, 2] * fx - r[i, 0] * fz)
        phi[3 + i, 2] = -dt * (r[i, 0] * fy - r[i, 1] * fx)
        for j in range(3):
            phi[3 + i, 12 + j] = -dt * r[i, j]
    q_step = q_rate * (dt * dt)
    predict_cov(cov, phi, q_step)
    dcm(x, r_out)


def warm_up() -> None:
    """Run each kernel once on a dummy state, so the compiled code is loaded (from numba's cache,
    or compiled) before a real-time simulator's frames wait on it (about half a second)."""
    x = np.zeros(18)
    x[0] = 1.0
    cov, phi, r = np.eye(17), np.eye(17), np.empty((3, 3))
    h = np.zeros(17)
    h[6] = 1.0
    predict(x, cov, phi, (0.0, 0.0, 0.0), (0.0, 0.0, -9.8), 0.02, np.zeros(17), np.zeros(3), r)
    innovation_variance(cov, h, 1.0)
    fuse_inject(x, cov, h, 0.0, 1.0, np.zeros(17), r)
    b = np.array((2e-5, 0.0, 4e-5))
    compass_ratios(cov, r, b, b, 1e-10, 3.0, h, np.zeros(3))
    fuse_compass(x, cov, r, b, b, 1e-10, h, np.zeros(17))
    air_row(x, r, 0, h)
