"""Path following and path management, flown by a simple kinematic aircraft.

The aircraft: airspeed 18 m/s, heading rate g tan(phi) / Va (coordinated turn), bank
limited to 45 deg with a 0.2 s first-order roll lag, and a proportional course loop
phi_c = roll_ff + Vg / (g tau) * (chi_c - chi), tau = 1 s (first-order course tracking
for small errors). Wind adds to the air velocity, so course != heading in wind.
"""
import math

import pytest

from autopilot.guidance.dubins import dubins_candidates, dubins_path
from autopilot.guidance.follower import (
    PathFollower,
    cross_track_error,
    follow_line,
    follow_orbit,
    line_cross_track_error,
    min_turn_radius,
    orbit_cross_track_error,
    orbit_roll_feedforward,
)
from autopilot.guidance.manager import DubinsManager, FilletManager, RadiusSwitchManager
from autopilot.guidance.paths import GuidanceCommand, Line, Orbit
from uavmath.rotations import wrap_pi

G = 9.80665
VA = 18.0
MAX_BANK = math.radians(45.0)
TAU_COURSE = 1.0
TAU_ROLL = 0.2
DT = 0.05
ALT = 100.0

FOLLOWER = PathFollower(chi_inf_rad=math.radians(60.0), k_path=0.02, k_orbit=2.0)

TURN_RADIUS = 40.0
SQUARE = [(0.0, 0.0, -ALT), (300.0, 0.0, -ALT), (300.0, 300.0, -ALT), (0.0, 300.0, -ALT), (0.0, 0.0, -ALT)]
SQUARE_POSES = [(n, e, d, chi) for (n, e, d), chi in
                zip(SQUARE, (0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi, 0.0))]


class Aircraft:
    def __init__(self, north, east, heading, wind=(0.0, 0.0)):
        self.n, self.e, self.heading, self.roll = north, east, heading, 0.0
        self.wind = wind

    @property
    def position(self):
        return (self.n, self.e, -ALT)

    def ground_velocity(self):
        return (VA * math.cos(self.heading) + self.wind[0], VA * math.sin(self.heading) + self.wind[1])

    @property
    def course(self):
        vn, ve = self.ground_velocity()
        return math.atan2(ve, vn)

    @property
    def groundspeed(self):
        return math.hypot(*self.ground_velocity())

    def step(self, cmd: GuidanceCommand, use_ff=True):
        vg = self.groundspeed
        err = wrap_pi(cmd.course_rad - self.course)
        ff = cmd.roll_ff_rad if use_ff else 0.0
        roll_c = max(-MAX_BANK, min(MAX_BANK, ff + vg / (G * TAU_COURSE) * err))
        self.roll += (roll_c - self.roll) * (1.0 - math.exp(-DT / TAU_ROLL))
        vn, ve = self.ground_velocity()
        self.heading += G * math.tan(self.roll) / VA * DT
        self.n += vn * DT
        self.e += ve * DT


class FixedPath:
    """Stand-in manager for a single path."""

    finished = False

    def __init__(self, path):
        self.path = path

    def update(self, position_ned):
        return self.path


def fly(manager, aircraft, t_max, use_ff=True, stop_when_finished=True):
    """Samples (t, north, east, cross-track to the active path, path) after each step."""
    samples, t = [], 0.0
    while t < t_max:
        path = manager.update(aircraft.position)
        cmd = FOLLOWER.update(path, aircraft.position, aircraft.course, aircraft.groundspeed,
                              (aircraft.wind[0], aircraft.wind[1], 0.0), VA)
        aircraft.step(cmd, use_ff)
        t += DT
        samples.append((t, aircraft.n, aircraft.e, cross_track_error(path, aircraft.position), path))
        if stop_when_finished and manager.finished:
            break
    return samples


def after(samples, t0):
    return [s for s in samples if s[0] >= t0]


# ---------------------------------------------------------------- follower, unit level

NORTH_LINE = Line((0.0, 0.0, -ALT), (1.0, 0.0, 0.0))


def test_line_course_command_points_back_to_the_line():
    on = follow_line(NORTH_LINE, (50.0, 0.0, -ALT), math.radians(60.0), 0.02)
    right = follow_line(NORTH_LINE, (50.0, 100.0, -ALT), math.radians(60.0), 0.02)
    far_left = follow_line(NORTH_LINE, (50.0, -1e5, -ALT), math.radians(60.0), 0.02)
    assert on.course_rad == pytest.approx(0.0)
    assert -math.radians(60.0) < right.course_rad < 0.0  # east of the line: steer west
    assert far_left.course_rad == pytest.approx(math.radians(60.0), abs=1e-3)  # approach at chi_inf
    assert on.roll_ff_rad == 0.0


def test_line_course_command_is_unwrapped_near_current_course():
    south = Line((0.0, 0.0, -ALT), (-1.0, 0.0, 0.0))
    cmd = follow_line(south, (-10.0, 5.0, -ALT), math.radians(60.0), 0.02, course_rad=math.radians(-179.0))
    assert abs(cmd.course_rad - math.radians(-179.0)) < math.pi
    assert wrap_pi(cmd.course_rad - math.pi) == pytest.approx(
        wrap_pi(follow_line(south, (-10.0, 5.0, -ALT), math.radians(60.0), 0.02).course_rad - math.pi))


def test_line_altitude_follows_the_slope_both_sides_of_origin():
    climb = Line((0.0, 0.0, -100.0), (100.0, 0.0, -10.0))  # 10 % climb northwards
    assert follow_line(climb, (50.0, 20.0, -80.0), 1.0, 0.02).altitude_m == pytest.approx(105.0)
    assert follow_line(climb, (-50.0, 0.0, -80.0), 1.0, 0.02).altitude_m == pytest.approx(95.0)


def test_cross_track_signs():
    assert line_cross_track_error(NORTH_LINE, (10.0, 3.0, 0.0)) == pytest.approx(3.0)  # right of track
    cw = Orbit((0.0, 0.0, -ALT), 100.0, 1)
    ccw = Orbit((0.0, 0.0, -ALT), 100.0, -1)
    assert orbit_cross_track_error(cw, (90.0, 0.0, 0.0)) == pytest.approx(10.0)  # inside = right for CW
    assert orbit_cross_track_error(ccw, (110.0, 0.0, 0.0)) == pytest.approx(10.0)  # outside = right for CCW


def test_orbit_command_is_tangent_on_the_circle_and_inward_outside():
    cw = Orbit((0.0, 0.0, -ALT), 100.0, 1)
    on = follow_orbit(cw, (100.0, 0.0, -ALT), 2.0, VA, math.radians(90.0))
    out = follow_orbit(cw, (200.0, 0.0, -ALT), 2.0, VA, math.radians(90.0))
    assert on.course_rad == pytest.approx(math.radians(90.0))  # north of centre, clockwise: east
    assert math.radians(90.0) < out.course_rad < math.radians(180.0)  # turned in towards the centre
    assert on.altitude_m == pytest.approx(ALT)


def test_orbit_roll_feedforward_in_still_air_and_wind():
    orbit = Orbit((0.0, 0.0, -ALT), 60.0, -1)
    still = orbit_roll_feedforward(orbit, VA, 0.3)
    assert still == pytest.approx(-math.atan(VA ** 2 / (G * 60.0)))
    # 5 m/s wind from the west, flying north: crab sin(chi - psi) = w_perp / Va.
    vg = math.sqrt(VA ** 2 - 25.0)
    expected = -math.atan(vg ** 2 / (G * 60.0 * (vg / VA)))
    assert orbit_roll_feedforward(orbit, vg, 0.0, (0.0, 5.0, 0.0), VA) == pytest.approx(expected)
    # Without airspeed the crab comes from ground velocity minus wind: same answer.
    assert orbit_roll_feedforward(orbit, vg, 0.0, (0.0, 5.0, 0.0)) == pytest.approx(expected)


def test_min_turn_radius_is_set_by_downwind_groundspeed():
    assert min_turn_radius(VA, 5.0, MAX_BANK) == pytest.approx(23.0 ** 2 / G)


def test_paths_validate_their_inputs():
    with pytest.raises(ValueError, match="horizontal"):
        Line((0, 0, 0), (0, 0, 1))
    with pytest.raises(ValueError, match="radius"):
        Orbit((0, 0, 0), 0.0, 1)
    with pytest.raises(ValueError, match="direction"):
        Orbit((0, 0, 0), 10.0, 0)
    assert Line((0, 0, 0), (3, 4, 0)).direction == pytest.approx((0.6, 0.8, 0.0))
    with pytest.raises(ValueError, match="chi_inf"):
        follow_line(NORTH_LINE, (0, 0, 0), 2.0, 0.02)
    with pytest.raises(ValueError, match="position"):
        follow_line(NORTH_LINE, (math.nan, 0, 0), 1.0, 0.02)


# ---------------------------------------------------------------- follower, closed loop

@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 180.0])
def test_line_follower_converges_from_100_m_offset(heading_deg):
    ac = Aircraft(0.0, 100.0, math.radians(heading_deg))
    samples = fly(FixedPath(NORTH_LINE), ac, 60.0)
    assert max(abs(s[3]) for s in after(samples, 30.0)) < 1.0
    if heading_deg == 0.0:  # approaching from the side: no crossing beyond 1 m
        assert min(s[3] for s in samples) > -1.0


@pytest.mark.parametrize("wind", [(0.0, 5.0), (0.0, -5.0), (-5.0, 0.0), (3.5, 3.5)])
def test_line_follower_converges_in_5_mps_wind(wind):
    ac = Aircraft(0.0, 100.0, 0.0, wind=wind)
    samples = fly(FixedPath(NORTH_LINE), ac, 70.0)
    assert max(abs(s[3]) for s in after(samples, 40.0)) < 1.0
    if wind[0] == 0.0:  # pure crosswind: the aircraft crabs, course on the line, heading off it
        assert abs(math.degrees(wrap_pi(ac.heading - ac.course))) == pytest.approx(
            math.degrees(math.asin(5.0 / VA)), abs=0.5)


@pytest.mark.parametrize("start", [(0.0, 0.0), (300.0, 0.0), (-150.0, 250.0)])
@pytest.mark.parametrize("wind", [(0.0, 0.0), (0.0, 5.0)])
def test_orbit_follower_converges_to_radius(start, wind):
    orbit = Orbit((0.0, 0.0, -ALT), 100.0, 1)
    samples = fly(FixedPath(orbit), Aircraft(*start, 0.0, wind=wind), 120.0)
    assert max(abs(s[3]) for s in after(samples, 60.0)) < 2.0


def test_orbit_roll_feedforward_removes_the_radial_offset():
    orbit = Orbit((0.0, 0.0, -ALT), 60.0, -1)
    with_ff = fly(FixedPath(orbit), Aircraft(100.0, 0.0, 0.0, wind=(0.0, 5.0)), 120.0)
    without = fly(FixedPath(orbit), Aircraft(100.0, 0.0, 0.0, wind=(0.0, 5.0)), 120.0, use_ff=False)
    err_ff = max(abs(s[3]) for s in after(with_ff, 60.0))
    err_no = max(abs(s[3]) for s in after(without, 60.0))
    assert err_ff < 2.0
    assert err_no > 3.0 * err_ff


# ---------------------------------------------------------------- square mission

def _outside_square(n, e):
    """Distance outside the 300 m square (0 inside), worst edge."""
    return max(0.0, -n, n - 300.0, -e, e - 300.0)


def square_metrics(manager):
    samples = fly(manager, Aircraft(0.0, 0.0, 0.0), 200.0)
    assert manager.finished
    overshoot = max(_outside_square(s[1], s[2]) for s in samples)
    rms = math.sqrt(sum(s[3] ** 2 for s in samples) / len(samples))
    return overshoot, rms


def test_square_fillets_beat_radius_switching():
    # 20 m switch radius: a usual acceptance radius, half the 40 m turn radius.
    fillet_over, fillet_rms = square_metrics(FilletManager(SQUARE, TURN_RADIUS))
    radius_over, radius_rms = square_metrics(RadiusSwitchManager(SQUARE, 20.0))
    print(f"\nsquare: fillet overshoot {fillet_over:.2f} m, rms cross-track {fillet_rms:.2f} m; "
          f"radius-switch(20 m) overshoot {radius_over:.2f} m, rms cross-track {radius_rms:.2f} m")
    assert fillet_over < 0.5 * radius_over
    assert fillet_rms < 0.5 * radius_rms


def test_square_radius_switch_at_turn_radius_still_tracks_worse():
    # Switching one turn radius early is the geometric fillet for a 90-degree corner, so the
    # overshoot is comparable; the commanded path still jumps 40 m at every switch.
    fillet_over, fillet_rms = square_metrics(FilletManager(SQUARE, TURN_RADIUS))
    radius_over, radius_rms = square_metrics(RadiusSwitchManager(SQUARE, TURN_RADIUS))
    print(f"\nsquare: radius-switch(40 m) overshoot {radius_over:.2f} m, rms cross-track {radius_rms:.2f} m")
    assert fillet_over < 2.0 and radius_over < 5.0
    assert fillet_rms < 0.25 * radius_rms


SQUARE_MANAGERS = {
    "radius-20": lambda: RadiusSwitchManager(SQUARE, 20.0),
    "radius-40": lambda: RadiusSwitchManager(SQUARE, TURN_RADIUS),
    "fillet": lambda: FilletManager(SQUARE, TURN_RADIUS),
    "dubins": lambda: DubinsManager(SQUARE_POSES, TURN_RADIUS),
}


@pytest.mark.parametrize("name", SQUARE_MANAGERS)
def test_square_every_waypoint_reached_exactly_once(name):
    manager = SQUARE_MANAGERS[name]()
    ac, events, t = Aircraft(0.0, 0.0, 0.0), [], 0.0
    while t < 200.0 and not manager.finished:
        path = manager.update(ac.position)
        events += manager.drain_events()
        ac.step(FOLLOWER.update(path, ac.position, ac.course, ac.groundspeed))
        t += DT
    for _ in range(100):  # keep flying after the end: nothing more is reported
        ac.step(FOLLOWER.update(manager.update(ac.position), ac.position, ac.course, ac.groundspeed))
    events += manager.drain_events()
    assert manager.finished
    assert events == [1, 2, 3, 4]
    assert manager.reached == (1, 2, 3, 4)
    assert manager.active_index == 4


def test_dubins_square_tracks_its_path():
    samples = fly(DubinsManager(SQUARE_POSES, TURN_RADIUS), Aircraft(0.0, 0.0, 0.0), 200.0)
    assert max(abs(s[3]) for s in samples) < 3.0


def test_fillets_with_left_and_right_turns_of_various_angles():
    wps = [(0, 0, -ALT), (300, 0, -ALT), (300, 300, -ALT), (500, 100, -ALT), (200, -200, -ALT), (200, -500, -ALT)]
    manager = FilletManager(wps, 50.0)
    samples = fly(manager, Aircraft(0.0, 0.0, 0.0), 300.0)
    assert manager.reached == (1, 2, 3, 4, 5)
    assert max(abs(s[3]) for s in samples) < 3.0
    orbits = {s[4] for s in samples if isinstance(s[4], Orbit)}
    assert sorted(o.direction for o in orbits) == [-1, -1, 1, 1]


# ---------------------------------------------------------------- degenerate missions

@pytest.mark.parametrize("cls, arg", [(RadiusSwitchManager, 20.0), (FilletManager, 40.0)])
def test_managers_reject_short_and_duplicate_waypoint_lists(cls, arg):
    with pytest.raises(ValueError, match="at least 2"):
        cls([(0, 0, 0)], arg)
    with pytest.raises(ValueError, match="waypoints 1 and 2"):
        cls([(0, 0, 0), (300, 0, 0), (300, 0, -10), (300, 300, 0)], arg)


def test_fillet_rejects_180_degree_reversal():
    with pytest.raises(ValueError, match="waypoint 1: .*180"):
        FilletManager([(0, 0, 0), (300, 0, 0), (100, 0, 0)], 40.0)


def test_fillet_rejects_fillets_that_do_not_fit_the_leg():
    # 60 m leg, two 90-degree fillets needing 40 m each.
    with pytest.raises(ValueError, match="leg 1->2"):
        FilletManager([(0, 0, 0), (300, 0, 0), (300, 60, 0), (0, 60, 0)], 40.0)


def test_fillet_collinear_waypoint_is_flown_straight_through():
    manager = FilletManager([(0, 0, -ALT), (200, 0, -ALT), (400, 0, -ALT)], 40.0)
    samples = fly(manager, Aircraft(0.0, 0.0, 0.0), 60.0)
    assert manager.reached == (1, 2)
    assert not any(isinstance(s[4], Orbit) for s in samples)


def test_radius_switch_falls_back_to_half_plane_when_circle_is_missed():
    wps = [(0, 0, 0), (100, 0, 0), (100, 300, 0)]
    plain = RadiusSwitchManager(wps, 10.0, switch_when_passed=False)
    safe = RadiusSwitchManager(wps, 10.0)
    for m in (plain, safe):
        m.update((90.0, -40.0, 0.0))
        m.update((110.0, -40.0, 0.0))  # passed waypoint 1, 41 m away from it
    assert plain.reached == () and plain.active_index == 1
    assert safe.reached == (1,) and safe.active_index == 2


def test_dubins_collinear_poses_do_not_loop():
    poses = [(0, 0, -ALT, 0.0), (200, 0, -ALT, 0.0), (400, 0, -ALT, 0.0)]
    manager = DubinsManager(poses, TURN_RADIUS)
    samples = fly(manager, Aircraft(0.0, 0.0, 0.0), 60.0)
    assert manager.reached == (1, 2)
    assert samples[-1][0] < 400.0 / VA + 1.0  # no extra circle flown
    assert max(abs(s[3]) for s in samples) < 0.5


def test_dubins_manager_turns_between_passes_closer_than_a_turn_diameter_beyond_their_ends():
    """A lawnmower U-turn, passes 60 m apart at R = 40 m: the path turns away, loops beyond the
    pass end and arrives on the next pass aligned (B&M's CSC needs 3 R between the poses)."""
    manager = DubinsManager([(0, 0, -ALT, 0.0), (300, 0, -ALT, 0.0), (300, 60, -ALT, math.pi)], TURN_RADIUS)
    assert manager.paths[1].kind == "LRL"
    samples = fly(manager, Aircraft(0.0, 0.0, 0.0), 200.0, stop_when_finished=False)
    assert manager.reached == (1, 2)
    assert max(s[1] for s in samples) < 300.0 + 2.0 * TURN_RADIUS + 2.0 * math.sqrt(3.0) * TURN_RADIUS
    between = [s for s in samples if 5.0 < s[2] < 55.0]  # crossing from one pass to the other
    assert between and min(s[1] for s in between) > 300.0 - 3.0  # beyond the pass ends, not across the survey
    on_pass = [s for s in samples if s[1] < 280.0 and s[0] > 30.0]  # back on the next pass, going south
    assert on_pass and max(abs(s[2] - 60.0) for s in on_pass) < 3.0
    with pytest.raises(ValueError, match="at least 2"):
        DubinsManager([(0, 0, 0, 0)], 40.0)


# ---------------------------------------------------------------- Dubins geometry

R = 40.0


def test_dubins_u_turn_is_rsr_of_length_pi_plus_2_radii():
    # North at (0,0) to south at (0, 4R): quarter turn right, 2R east, quarter turn right.
    p = dubins_path((0, 0, 0), 0.0, (0, 4 * R, 0), math.pi, R)
    assert p.kind == "RSR"
    assert p.length == pytest.approx((math.pi + 2.0) * R)
    assert p.start_center[:2] == pytest.approx((0.0, R))
    assert p.end_center[:2] == pytest.approx((0.0, 3 * R))
    assert p.z1[:2] == pytest.approx((R, R))
    assert p.z2[:2] == pytest.approx((R, 3 * R))
    assert p.q1[:2] == pytest.approx((0.0, 1.0))
    assert (p.start_direction, p.end_direction) == (1, 1)


def test_dubins_mirror_u_turn_is_lsl():
    p = dubins_path((0, 0, 0), 0.0, (0, -4 * R, 0), math.pi, R)
    assert p.kind == "LSL" and p.length == pytest.approx((math.pi + 2.0) * R)


def test_dubins_s_bend_is_rsl_with_inner_tangent():
    # North to north, shifted 2R east over 4R: right arc asin(1/2), straight sqrt(12) R, left arc.
    p = dubins_path((0, 0, 0), 0.0, (4 * R, 2 * R, 0), 0.0, R)
    assert p.kind == "RSL"
    assert p.length == pytest.approx((2.0 * math.sqrt(3.0) + math.pi / 3.0) * R)
    assert p.start_arc_rad == pytest.approx(math.pi / 6.0)
    assert p.end_arc_rad == pytest.approx(math.pi / 6.0)


def test_dubins_straight_ahead_has_no_arcs():
    p = dubins_path((0, 0, 0), 0.5 * math.pi, (0, 10 * R, 0), 0.5 * math.pi, R)
    assert p.length == pytest.approx(10 * R)
    assert p.start_arc_rad == 0.0 and p.end_arc_rad == 0.0


def test_dubins_tangent_points_lie_on_circles_and_path_is_shortest():
    cands = dubins_candidates((10, -20, 0), 1.0, (250, 130, 0), -2.0, R)
    best = dubins_path((10, -20, 0), 1.0, (250, 130, 0), -2.0, R)
    assert best.length == min(c.length for c in cands.values())
    for c in cands.values():
        for z, centre, lam in ((c.z1, c.start_center, c.start_direction), (c.z2, c.end_center, c.end_direction)):
            assert math.hypot(z[0] - centre[0], z[1] - centre[1]) == pytest.approx(R)
            # q1 is the direction of travel at z on a circle of direction lam.
            rn, re = z[0] - centre[0], z[1] - centre[1]
            assert (lam * -re / R, lam * rn / R) == pytest.approx(c.q1[:2])
        seg = math.hypot(c.z2[0] - c.z1[0], c.z2[1] - c.z1[1])
        assert seg == pytest.approx(c.straight_length)
        assert c.length == pytest.approx(R * (c.start_arc_rad + c.end_arc_rad) + c.straight_length)


@pytest.mark.parametrize("spacing", [0.5 * R, R, 1.5 * R, 1.95 * R])
def test_dubins_u_turn_closer_than_a_diameter_is_the_bulb_beyond_the_pass_end(spacing):
    # North to south, the next pass `spacing` east: left beta, right pi + 2 beta, left beta,
    # beta = acos((spacing + 2R) / 4R) (the three circles' centres form an isosceles triangle).
    p = dubins_path((0, 0, 0), 0.0, (0, spacing, 0), math.pi, R)
    beta = math.acos((spacing + 2 * R) / (4 * R))
    assert p.kind == "LRL"
    assert p.length == pytest.approx(R * (math.pi + 4 * beta))
    assert (p.start_arc_rad, p.middle_arc_rad, p.end_arc_rad) == pytest.approx((beta, math.pi + 2 * beta, beta))
    assert p.middle_center[0] > 0.0  # the loop is beyond the pass end, not back over the survey
    segs = p.segments()
    assert [s.path.direction for s in segs] == [-1, 1, -1]
    assert segs[-1].end == (0.0, spacing, 0.0) and segs[-1].end_dir == pytest.approx((-1.0, 0.0))
    for a, b in zip(segs, segs[1:]):  # each hand-over is on both circles, tangent
        for seg in (a, b):
            c = seg.path.center
            assert math.hypot(a.end[0] - c[0], a.end[1] - c[1]) == pytest.approx(R)


def test_dubins_joins_any_two_poses_and_the_same_pose_has_nothing_to_turn():
    p = dubins_path((0, 0, 0), 0.0, (0, 0, 0), 0.0, R)
    assert p.length == 0.0 and len(p.segments()) == 1 and p.segments()[0].sweep == 0.0
    # back to the same point on the opposite course: the keyhole, 60 + 300 + 60 degrees
    p = dubins_path((0, 0, 0), 0.0, (0, 0, 0), math.pi, R)
    assert p.kind in ("RLR", "LRL")
    assert p.length == pytest.approx(R * (7.0 / 3.0) * math.pi)


def test_takeoff_waits_for_a_throw_not_for_one_noisy_altitude_sample():
    """Found by a Monte Carlo run (a noisy baro): one sample above the ground threshold used to
    latch 'airborne', and the motor ran up in the thrower's hand. Now the aircraft must move over
    the ground, or stay off it for THROWN_AFTER_S (a throw into a headwind)."""
    from autopilot.navigator import THROWN_AFTER_S, NavState, TakeoffTask
    from autopilot.params import Params

    def state(t, alt, vn=0.0):
        return NavState(t, (0.0, 0.0, -alt), (vn, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    task = TakeoffTask(Params(), 50.0, 0.0, math.radians(15.0))
    dt = 0.02
    for k in range(50):  # resting, with a 1.2 m baro spike every fifth sample
        out = task.update(state(k * dt, 1.2 if k % 5 == 0 else 0.1))
        assert out.launch and out.throttle == 0.0
    t = 50 * dt
    steps = round(THROWN_AFTER_S / dt)
    for k in range(steps):  # held up into a headwind, barely moving over the ground
        out = task.update(state(t + k * dt, 1.5, vn=1.0))
        assert out.throttle == 0.0
    out = task.update(state(t + steps * dt, 1.6, vn=1.0))
    assert out.throttle > 0.0 and not out.launch
    thrown = TakeoffTask(Params(), 50.0, 0.0, math.radians(15.0))
    assert thrown.update(state(0.0, 0.3, vn=9.0)).throttle > 0.0  # a throw with ground speed: at once


def _orbit_states(center, radius, t0=0.0, dt=0.5, speed=18.0, direction=1, start_angle=0.0, n=400):
    """Samples of flight round a circle at `speed` (clockwise seen from above for direction 1)."""
    w = direction * speed / radius
    for k in range(n):
        a = start_angle + w * k * dt
        pos = (center[0] + radius * math.cos(a), center[1] + radius * math.sin(a), -50.0)
        vel = (-speed * math.sin(a) * direction, speed * math.cos(a) * direction, 0.0)
        yield NavState_(t0 + k * dt, pos, vel, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, speed)


def NavState_(*a):
    from autopilot.navigator import NavState
    return NavState(*a)


def test_a_loiter_ends_pointing_at_the_next_waypoint_as_arduplane_leaves_it():
    """verify_loiter_heading: the turns done, the orbit goes on until the course is within
    10 deg of the bearing to the next waypoint; at once if there is none or it lies inside."""
    from autopilot.navigator import EXIT_HEADING_RAD, LoiterTask
    nxt = (1000.0, 300.0, -50.0)
    task = LoiterTask((0.0, 0.0, -50.0), 60.0, 1, "turns", 1.0, exit_toward=nxt)
    swept_done = None
    for st in _orbit_states((0.0, 0.0), 60.0):
        out = task.update(st)
        if swept_done is None and task._swept >= 2 * math.pi:
            swept_done = st.t
        if out.done:
            break
    assert out.done and st.t > swept_done  # not where the turns happened to end
    bearing = math.atan2(nxt[1] - st.pos[1], nxt[0] - st.pos[0])
    assert abs(wrap_pi(bearing - st.course)) <= EXIT_HEADING_RAD
    # nothing after it, or the next waypoint inside the circle: left as soon as the turns are done
    for toward in (None, (20.0, 10.0, -50.0)):
        alone = LoiterTask((0.0, 0.0, -50.0), 60.0, 1, "turns", 1.0, exit_toward=toward)
        first_done = next(s for s in _orbit_states((0.0, 0.0), 60.0) if alone.update(s).done)
        assert alone._swept == pytest.approx(2 * math.pi, abs=0.2), first_done


def test_a_loiter_that_misses_its_exit_window_widens_it_each_circle():
    """The course read every 30 deg of the orbit, never within 10 deg of the bearing (always 15 deg
    or more off): after one more circle the acceptance is 20 deg and the loiter ends, so a course
    that keeps missing the window (gusts, a wind that makes the orbit lopsided) never holds the
    aircraft for ever."""
    from autopilot.navigator import LoiterTask
    step = math.radians(30.0)
    task = LoiterTask((0.0, 0.0, -50.0), 60.0, 1, "turns", 1.0, exit_toward=(1e6, 0.0, -50.0))
    done_at = None
    for st in _orbit_states((0.0, 0.0), 60.0, dt=step / (18.0 / 60.0), start_angle=math.radians(-75.0), n=100):
        if task.update(st).done:
            done_at = task._swept - task._goal_swept
            break
    # not within the first circle after the turns were done, within the second
    assert done_at is not None and 2 * math.pi <= done_at < 4 * math.pi
