"""Geofence breach and distance in home's NED frame, and where RTL goes among rally points."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.fence import Fence, nearest_rally, rally_points
from autopilot.mission import FENCE, RALLY, MissionItem
from uavmath.geodesy import Home, ned_to_geodetic

HOME = Home(-35.363262, 149.165237, 584.0)
GLOBAL = mavlink.MAV_FRAME_GLOBAL
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
POLY_IN = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
POLY_EX = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_IN = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
CIRCLE_EX = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION


def at(n, e):
    lat, lon, _ = ned_to_geodetic(HOME, n, e, 0.0)
    return {"lat_deg": lat, "lon_deg": lon}


def polygon(corners, command=POLY_IN, group=0):
    return [dict(command=command, param1=len(corners), param2=group, **at(n, e)) for n, e in corners]


def items(*specs):
    flat = [s for spec in specs for s in (spec if isinstance(spec, list) else [spec])]
    return [MissionItem(k, frame=s.pop("frame", GLOBAL), mission_type=FENCE, **s) for k, s in enumerate(flat)]


SQUARE = [(-100, -100), (100, -100), (100, 100), (-100, 100)]  # 200 m square centred on home


def square_fence(**limits):
    return Fence.from_items(items(polygon(SQUARE)), HOME, **limits)


def test_square_inclusion_polygon_inside_and_outside():
    fence = square_fence()
    assert fence.breach((0, 0, -50)) is None
    assert fence.breach((95, -95, -50)) is None
    for p in ((110, 0, -50), (0, -110, -50), (110, 110, -50)):
        assert fence.breach(p) == "outside inclusion polygon 0 (seq 0-3)"


def test_the_polygon_lands_where_the_items_put_it():
    [zone] = square_fence().zones
    for (n, e), (vn, ve) in zip(SQUARE, zone.vertices):
        assert math.isclose(n, vn, abs_tol=1e-6) and math.isclose(e, ve, abs_tol=1e-6)


def test_exclusion_circle():
    fence = Fence.from_items(items(polygon(SQUARE), dict(command=CIRCLE_EX, param1=20.0, **at(40, 40))), HOME)
    assert fence.breach((40, 45, -50)) == "inside exclusion circle 0 (seq 4)"
    assert fence.breach((40, 70, -50)) is None
    # outside the square and away from the circle: only the square is breached
    reason = fence.breach((40, 140, -50))
    assert reason == "outside inclusion polygon 0 (seq 0-3)" and "circle" not in reason


def test_points_on_a_boundary_are_inside_and_at_distance_zero_for_every_kind_of_zone():
    fence = Fence.from_items(items(polygon(SQUARE), dict(command=CIRCLE_EX, param1=20.0, **at(40, 40)),
                                   polygon([(-60, -60), (-20, -60), (-20, -20)], POLY_EX)), HOME)
    square, circle, triangle = fence.zones
    v = square.vertices
    on_square = [v[0], v[2], ((v[0][0] + v[1][0]) / 2, (v[0][1] + v[1][1]) / 2),
                 ((v[2][0] + v[3][0]) / 2, (v[2][1] + v[3][1]) / 2)]
    cn, ce = circle.center
    on_circle = [(cn + 20.0, ce), (cn, ce - 20.0), (cn + 20 * math.cos(1), ce + 20 * math.sin(1))]
    t = triangle.vertices
    on_triangle = [t[1], ((t[0][0] + t[2][0]) / 2, (t[0][1] + t[2][1]) / 2)]
    # The fence's vertices come back from lat/lon with sub-nanometre rounding; a point put on the
    # edge by hand coordinates, a hair on either side, is still on the boundary.
    by_hand = [(100.0 + 1e-9, 0.0), (-100.0 - 1e-9, 37.0), (12.0, 100.0 + 1e-9), (-100.0, -100.0)]
    for n, e in on_square + by_hand + on_circle + on_triangle:
        assert fence.breach((n, e, -30)) is None, (n, e)
        assert fence.distance_to_boundary((n, e, -30)) == 0.0
    # a millimetre across any of those boundaries is a breach
    assert fence.breach((v[1][0] + 1e-3, 0.0, -30)) is not None
    assert fence.breach((cn + 20.0 - 1e-3, ce, -30)) is not None
    assert fence.breach((-40.0, -40.0 - 1e-3, -30)) is not None  # just inside the triangle's hypotenuse


def test_a_ray_through_a_vertex_is_counted_once():
    diamond = [(-100, 0), (0, 100), (100, 0), (0, -100)]
    fence = Fence.from_items(items(polygon(diamond)), HOME)
    [zone] = fence.zones
    n_right = zone.vertices[1][0]  # the ray from (n_right, e) towards +e passes the east vertex exactly
    assert fence.breach((n_right, 50.0, 0)) is None
    assert fence.breach((n_right, -50.0, 0)) is None
    assert fence.breach((n_right, 150.0, 0)) is not None
    assert fence.breach((n_right, -150.0, 0)) is not None


def test_distance_to_boundary_against_hand_calculation():
    fence = Fence.from_items(items(polygon(SQUARE), dict(command=CIRCLE_EX, param1=20.0, **at(40, 40))), HOME)
    cases = [
        ((-50, -70, 0), 30.0),                    # nearest: the west edge at e = -100
        ((-80, -70, 0), 20.0),                    # nearest: the south edge at n = -100
        ((110, 0, 0), -10.0),                     # 10 m north of the north edge
        ((130, 140, 0), -math.hypot(30, 40)),     # off the north-east corner: distance to the corner
        ((40, 65, 0), 5.0),                       # 25 m from the circle's centre, 35 m from the east edge
        ((40, 50, 0), -10.0),                     # 10 m inside the exclusion circle
    ]
    for p, expected in cases:
        assert fence.distance_to_boundary(p) == pytest.approx(expected, abs=1e-5), p
        assert (fence.breach(p) is None) == (expected >= 0), p


def test_altitude_limits_are_checked_above_home():
    fence = square_fence(alt_max_m=120.0, alt_min_m=10.0)
    assert fence.breach((0, 0, -100)) is None
    assert fence.distance_to_boundary((0, 0, -100)) == pytest.approx(20)
    assert "altitude 125.0 m above home is over the 120 m maximum" in fence.breach((0, 0, -125))
    assert fence.distance_to_boundary((0, 0, -125)) == pytest.approx(-5)
    assert "under the 10 m minimum" in fence.breach((0, 0, -4))
    assert "outside inclusion polygon 0" in fence.breach((150, 0, -130))
    assert "altitude" in fence.breach((150, 0, -130))
    with pytest.raises(ValueError, match="alt_min_m"):
        square_fence(alt_max_m=50.0, alt_min_m=60.0)
    # no fence at all: nothing to breach, infinitely far from a boundary
    assert Fence().breach((1e5, 0, -1e4)) is None and Fence().distance_to_boundary((0, 0, 0)) == math.inf


def test_inclusion_groups_allow_being_inside_any_one_group():
    west_corners = [(-50, -300), (50, -300), (50, -200), (-50, -200)]
    fence = Fence.from_items(items(polygon(SQUARE, group=0), polygon(west_corners, group=1)), HOME)
    assert fence.breach((0, 0, 0)) is None
    assert fence.breach((0, -250, 0)) is None
    reason = fence.breach((0, -150, 0))
    assert "every inclusion group" in reason and "polygon 0" in reason and "polygon 1" in reason
    # The same zones in one group (ArduPilot: inside all of them): no point is inside both.
    both = Fence.from_items(items(polygon(SQUARE), polygon(west_corners)), HOME)
    assert both.breach((0, 0, 0)) == "outside inclusion polygon 1 (seq 4-7)"


def test_inclusion_circle_and_return_point_with_relative_altitude():
    fence = Fence.from_items(items(dict(command=CIRCLE_IN, param1=500.0, **at(0, 0)),
                                   dict(command=mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, frame=REL,
                                        alt_m=70.0, **at(-20, 30))), HOME)
    assert fence.breach((0, 499, 0)) is None
    assert fence.breach((0, 501, 0)) == "outside inclusion circle 0 (seq 0)"
    assert fence.distance_to_boundary((300, 0, 0)) == pytest.approx(200, abs=1e-5)
    assert fence.return_point == pytest.approx((-20, 30, -70), abs=1e-6)


def test_from_items_refuses_an_invalid_fence_plan():
    with pytest.raises(ValueError, match="seq 0.*vertex count"):
        Fence.from_items(items(polygon(SQUARE)[:3]), HOME)  # declares 4, has 3
    with pytest.raises(ValueError, match="pos_ned.d"):
        square_fence().breach((0, 0, math.nan))


@settings(max_examples=200, deadline=None)
@given(st.floats(-300, 300), st.floats(-300, 300))
def test_breach_and_distance_always_agree(n, e):
    fence = Fence.from_items(items(polygon(SQUARE), dict(command=CIRCLE_EX, param1=20.0, **at(40, 40)),
                                   polygon([(-60, -60), (-20, -60), (-20, -20)], POLY_EX)), HOME)
    assert (fence.breach((n, e, 0)) is None) == (fence.distance_to_boundary((n, e, 0)) >= 0)


# --- rally -------------------------------------------------------------------------------

def rally_items():
    rally = mavlink.MAV_CMD_NAV_RALLY_POINT
    return [MissionItem(0, rally, REL, alt_m=80.0, mission_type=RALLY, **at(1000, 0)),
            MissionItem(1, rally, GLOBAL, alt_m=HOME.alt_m + 60.0, mission_type=RALLY, **at(0, -800))]


def test_rally_points_in_ned_with_either_altitude_frame():
    a, b = rally_points(rally_items(), HOME)
    assert a == pytest.approx((1000, 0, -80), abs=1e-5)
    assert b == pytest.approx((0, -800, -60), abs=1e-5)
    with pytest.raises(ValueError, match="UNSUPPORTED"):
        rally_points([MissionItem(0, mavlink.MAV_CMD_NAV_WAYPOINT, REL, mission_type=RALLY)], HOME)


def test_nearest_rally_point_or_home():
    points = rally_points(rally_items(), HOME)
    assert nearest_rally((900, 100, -100), points) == points[0]
    assert nearest_rally((-100, -700, -100), points) == points[1]
    assert nearest_rally((100, -100, -100), points) == (0.0, 0.0, 0.0)  # home is nearest
    assert nearest_rally((500, 0, -100), [(1000.0, 0.0, -80.0)]) == (0.0, 0.0, 0.0)  # a tie goes to home
    assert nearest_rally((0, 0, 0), [], home_ned=(5, 5, 0)) == (5.0, 5.0, 0.0)
    # horizontal distance, as ArduPilot measures it: height does not matter
    assert nearest_rally((600, 0, -5000), points) == points[0]
