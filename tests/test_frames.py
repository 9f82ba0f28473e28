"""Property tests for the one place each frame conversion lives (uavmath)."""
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from uavmath.geodesy import Home, geodetic_to_ned, ned_to_geodetic
from uavmath.rotations import (body_to_ned, euler_to_quat, ned_to_body, quat_to_dcm, quat_to_euler,
                               wrap_2pi, wrap_pi)

angle = st.floats(-math.pi, math.pi)
pitch = st.floats(-1.5, 1.5)
vec = st.floats(-1e3, 1e3)


@given(angle, pitch, angle)
def test_euler_quaternion_round_trip(phi, theta, psi):
    q = euler_to_quat(phi, theta, psi)
    assert abs(sum(c * c for c in q) - 1.0) < 1e-12
    p2, t2, y2 = quat_to_euler(*q)
    assert abs(wrap_pi(p2 - phi)) < 1e-9 and abs(t2 - theta) < 1e-9 and abs(wrap_pi(y2 - psi)) < 1e-9


@given(angle, pitch, angle, vec, vec, vec)
def test_dcm_is_a_rotation_and_its_transpose_inverts_it(phi, theta, psi, x, y, z):
    r = quat_to_dcm(*euler_to_quat(phi, theta, psi))
    n = body_to_ned(r, x, y, z)
    assert abs(math.dist(n, (0, 0, 0)) - math.dist((x, y, z), (0, 0, 0))) < 1e-9
    back = ned_to_body(r, *n)
    assert math.dist(back, (x, y, z)) < 1e-9


def test_dcm_conventions_by_hand():
    # Yawed 90 deg right: the nose (body x) points east.
    r = quat_to_dcm(*euler_to_quat(0, 0, math.pi / 2))
    assert math.dist(body_to_ned(r, 1, 0, 0), (0, 1, 0)) < 1e-12
    # Pitched 90 deg up: the nose points up (-down).
    r = quat_to_dcm(*euler_to_quat(0, math.pi / 2, 0))
    assert math.dist(body_to_ned(r, 1, 0, 0), (0, 0, -1)) < 1e-12
    # Rolled 90 deg right: the right wing (body y) points down.
    r = quat_to_dcm(*euler_to_quat(math.pi / 2, 0, 0))
    assert math.dist(body_to_ned(r, 0, 1, 0), (0, 0, 1)) < 1e-12


@given(st.floats(-1e4, 1e4))
def test_wraps(a):
    assert -math.pi <= wrap_pi(a) < math.pi and abs(math.sin(wrap_pi(a)) - math.sin(a)) < 1e-9
    assert 0 <= wrap_2pi(a) < 2 * math.pi


@settings(max_examples=200)
@given(st.floats(-80, 80), st.floats(-180, 180), st.floats(-5e3, 5e3), st.floats(-5e3, 5e3), st.floats(-500, 500))
def test_geodesy_round_trip(lat, lon, n, e, d):
    home = Home(lat, lon, 100.0)
    la, lo, alt = ned_to_geodetic(home, n, e, d)
    n2, e2, d2 = geodetic_to_ned(home, la, lo, alt)
    assert abs(n2 - n) < 1e-6 and abs(e2 - e) < 1e-6 and abs(d2 - d) < 1e-9


def test_geodesy_agrees_with_great_circle_distance():
    home = Home(23.1586, 113.354, 20.0)
    la, lo, _ = ned_to_geodetic(home, 3000.0, 4000.0, 0.0)
    p1, p2 = math.radians(home.lat_deg), math.radians(la)
    dl = math.radians(lo - home.lon_deg)
    hav = math.sin((p2 - p1) / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    dist = 2 * 6371008.8 * math.asin(math.sqrt(hav))
    assert abs(dist - 5000.0) < 0.005 * 5000.0  # the sphere differs from WGS-84 by < 0.5 %
