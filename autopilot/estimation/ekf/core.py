"""The error-state EKF's mathematics: nominal state, 17x17 covariance, prediction, scalar fusion.

Nominal state: attitude quaternion q (body to NED), velocity v and position p (NED, m, about the
filter's origin), gyro bias bg (rad/s), accelerometer bias ba (m/s^2), wind w (north, east, m/s).
Error state (17): dtheta (3, rotation vector in the body frame: R_true = R (I + [dtheta]x)), dv,
dp, dbg, dba, dw. The derivation and the Jacobians are in docs/ekf.md. Pure: time is dt.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernels
from .tuning import Tuning

N = 17
TH, V, P, BG, BA, W = 0, 3, 6, 9, 12, 15   # first index of each error-state block


def dcm_quat(r: np.ndarray) -> tuple[float, float, float, float]:
    """The unit quaternion of a rotation matrix (Shepperd's method: the largest pivot)."""
    t = r[0, 0] + r[1, 1] + r[2, 2]
    if t > 0.0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = ((r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s)
    n = math.sqrt(sum(c * c for c in q))
    return tuple(c / n for c in q) if q[0] >= 0.0 else tuple(-c / n for c in q)


def triad(f_body, m_body, m_ned) -> np.ndarray:
    """Body-to-NED rotation from the accelerometer at rest (specific force: up) and the compass
    against the earth field (TRIAD, Shuster and Oh 1981: gravity exact, the field fixes yaw)."""
    d_b = -np.asarray(f_body, float)
    d_b /= np.linalg.norm(d_b)
    d_n = np.array((0.0, 0.0, 1.0))

    def frame(a, b):
        t2 = np.cross(a, b)
        t2 /= np.linalg.norm(t2)
        return np.column_stack((a, t2, np.cross(a, t2)))
    return frame(d_n, np.asarray(m_ned, float)) @ frame(d_b, np.asarray(m_body, float)).T


class Filter:
    """The nominal state, its covariance, and the two operations: predict, fuse one scalar."""

    def __init__(self, tuning: Tuning, q, v, p) -> None:
        self.tuning = tuning
        # One array for the nominal state (the compiled prediction updates it in place); the
        # blocks are views of it.
        self.x = np.zeros(18)
        self.x[0:4] = q
        self.v, self.p, self.bg, self.ba, self.w = (self.x[4:7], self.x[7:10], self.x[10:13], self.x[13:16],
                                                    self.x[16:18])
        self.v[:] = v
        self.p[:] = p
        self.r = np.empty((3, 3))   # body to NED, kept with q by the kernels
        kernels.dcm(self.x, self.r)
        t = tuning
        self.cov = np.diag([t.init_tilt ** 2] * 2 + [t.init_yaw ** 2] + [t.gps_vel_ne ** 2] * 2 + [t.gps_vel_d ** 2]
                           + [t.gps_pos_ne ** 2] * 2 + [t.baro_alt ** 2] + [t.init_gyro_bias ** 2] * 3
                           + [t.init_accel_bias ** 2] * 3 + [t.init_wind ** 2] * 2)
        self._phi = np.eye(N)
        self._unit = np.eye(N)
        self._dx = np.zeros(N)
        self._h = np.zeros(N)        # scratch rows and ratios of the compiled fusions
        self._ratios = np.zeros(3)
        self._rates = np.zeros(3)
        self._q_rate = np.array([t.gyro_noise ** 2] * 3 + [t.accel_noise ** 2] * 3 + [0.0] * 3
                                + [t.gyro_bias_noise ** 2] * 3 + [t.accel_bias_noise ** 2] * 3 + [t.wind_noise ** 2] * 2)

    @property
    def q(self) -> tuple[float, float, float, float]:
        return tuple(self.x[0:4].tolist())

    @q.setter
    def q(self, q) -> None:
        self.x[0:4] = q
        kernels.dcm(self.x, self.r)

    def predict(self, gyro, accel, dt: float) -> np.ndarray:
        """Strapdown over dt with the bias-corrected IMU sample (kernels.predict: the equations are
        in docs/ekf.md); returns the corrected body rates."""
        kernels.predict(self.x, self.cov, self._phi, gyro, accel, dt,
                        self._q_rate, self._rates, self.r)
        return self._rates

    def innovation_variance(self, h: np.ndarray, var: float) -> float:
        """h P h^T + var: what the innovation of a measurement with noise variance var should vary by."""
        return kernels.innovation_variance(self.cov, h, var)

    def test_ratio(self, h: np.ndarray, innov: float, var: float, gate: float) -> float:
        """EKF3's test ratio: the innovation squared over gate^2 times its variance (> 1: rejected)."""
        return innov * innov / (gate * gate * self.innovation_variance(h, var))

    def fuse(self, h: np.ndarray, innov: float, var: float) -> None:
        """One scalar measurement: z - h(x) = innov, dh/dx = h, noise variance var; the error
        estimate is moved into the nominal state at once (kernels.fuse_inject)."""
        kernels.fuse_inject(self.x, self.cov, h, innov, var, self._dx, self.r)

    def compass_ratios(self, field: np.ndarray, m: np.ndarray, var: float, gate: float) -> list[float]:
        """Each compass axis's test ratio (kernels.compass_ratios: h = R^T field, its rows [R^T field]x)."""
        kernels.compass_ratios(self.cov, self.r, field, m, var, gate, self._h, self._ratios)
        return self._ratios.tolist()

    def fuse_compass(self, field: np.ndarray, m: np.ndarray, var: float) -> None:
        """The three compass axes, one after another (kernels.fuse_compass)."""
        kernels.fuse_compass(self.x, self.cov, self.r, field, m, var, self._h, self._dx)

    def fuse_direct(self, i: int, innov: float, var: float) -> None:
        """A measurement of error state i itself (GPS, baro): H is a unit row, so no products."""
        self.fuse(self._unit[i], innov, var)

    def reset_block(self, i: int, n: int, sigma: float) -> None:
        """After a state reset: the block's variance is the source's, its correlations gone."""
        self.cov[i:i + n, :] = 0.0
        self.cov[:, i:i + n] = 0.0
        self.cov[range(i, i + n), range(i, i + n)] = sigma * sigma
