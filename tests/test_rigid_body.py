"""The rigid body against physical laws: free fall, torque-free rotation."""
import math

from sitl.rigid_body import inertia_of, rigid_body_derivative
from uavmath.constants import STANDARD_GRAVITY as G
from uavmath.rotations import body_to_ned, euler_to_quat, quat_normalize, quat_to_dcm


def integrate(inertia, x, force_fn, dt, n):
    def f(x):
        r = quat_to_dcm(*x[6:10])
        return rigid_body_derivative(inertia, tuple(x), r, *force_fn(x, r))
    for _ in range(n):
        k1 = f(x)
        k2 = f([a + 0.5 * dt * b for a, b in zip(x, k1)])
        k3 = f([a + 0.5 * dt * b for a, b in zip(x, k2)])
        k4 = f([a + dt * b for a, b in zip(x, k3)])
        x = [a + dt / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
        x[6:10] = quat_normalize(*x[6:10])
    return x


def test_free_fall_from_a_tumbling_attitude(af):
    inertia = inertia_of(af)
    m = af.mass
    x = [0.0] * 13
    x[6:10] = euler_to_quat(0.4, -0.3, 1.0)
    x[10:13] = [0.3, -0.2, 0.5]
    def gravity(x, r):  # weight in body axes
        return m * G * r[6], m * G * r[7], m * G * r[8], 0.0, 0.0, 0.0
    t = 3.0
    x = integrate(inertia, x, gravity, 0.005, 600)
    r = quat_to_dcm(*x[6:10])
    v_ned = body_to_ned(r, *x[3:6])
    assert abs(x[2] - 0.5 * G * t * t) < 1e-6 and abs(x[0]) < 1e-6 and abs(x[1]) < 1e-6
    assert abs(v_ned[2] - G * t) < 1e-6


def test_torque_free_rotation_conserves_energy_and_angular_momentum(af):
    inertia = inertia_of(af, rotor_inertia=0.0)
    j = inertia.j
    x = [0.0] * 13
    x[6:10] = euler_to_quat(0.1, 0.2, 0.3)
    x[10:13] = [2.0, -1.0, 3.0]  # not about a principal axis: the body tumbles
    def energy_and_momentum(x):
        w = x[10:13]
        h = [sum(j[3 * i + k] * w[k] for k in range(3)) for i in range(3)]
        e = 0.5 * sum(wi * hi for wi, hi in zip(w, h))
        return e, body_to_ned(quat_to_dcm(*x[6:10]), *h)
    e0, h0 = energy_and_momentum(x)
    x = integrate(inertia, x, lambda x, r: (0.0,) * 6, 0.002, 5000)
    e1, h1 = energy_and_momentum(x)
    assert abs(e1 - e0) < 1e-6 * e0
    assert math.dist(h0, h1) < 1e-6 * math.dist(h0, (0, 0, 0))
    assert max(abs(a - b) for a, b in zip(x[10:13], [2.0, -1.0, 3.0])) > 0.1  # it really tumbled


def test_inverse_inertia(af):
    inertia = inertia_of(af)
    j, ji = inertia.j, inertia.j_inv
    for i in range(3):
        for k in range(3):
            v = sum(j[3 * i + n] * ji[3 * n + k] for n in range(3))
            assert abs(v - (1.0 if i == k else 0.0)) < 1e-12
