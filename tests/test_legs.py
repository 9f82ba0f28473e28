"""Per-leg flight quality (gcs_tools/legs.py) on synthetic tracks with known answers, and the
expectations that bound it (gcs_tools/fly.py)."""
import math

import pytest

from gcs_tools import legs as L
from gcs_tools.fly import Report, evaluate, load_expectations

NORTH = (1000.0, 0.0)           # a 1 km leg from (0, 0) due north
FROM_EAST = (0.0, -1.0)         # flying west into it: a right turn onto the leg
FROM_WEST = (0.0, 1.0)          # flying east into it: a left turn


def along(xs, step=1.0):
    """Samples (n, e) every `step` metres along the north leg, cross-track x(s) (+ east, right)."""
    return [(i * step, xs(i * step)) for i in range(int(1000 / step) + 1)]


def test_an_exponential_approach_captures_where_it_enters_the_band_and_its_middle_rms_is_the_integral():
    lam, x0 = 50.0, 20.0
    leg = L.measure_leg(along(lambda s: x0 * math.exp(-s / lam)), (0.0, 0.0), NORTH, FROM_EAST)
    # x = 2 m at s = lam ln(x0 / 2) = 115.13 m: the first sample inside is at 116 m
    assert leg.capture_m == pytest.approx(116.0)
    # RMS over 100..900 m of x0 exp(-s/lam): sqrt(x0^2 lam / 2 (e^-4 - e^-36) / 800)
    want = math.sqrt(x0 ** 2 * lam / 2 * (math.exp(-4) - math.exp(-36)) / 800)
    assert leg.mid_rms_m == pytest.approx(want, rel=0.01)
    assert leg.mid_max_m == pytest.approx(x0 * math.exp(-100 / lam))
    assert leg.length_m == pytest.approx(1000.0) and leg.turn_deg == pytest.approx(90.0)
    assert leg.overshoot_m == 0.0  # it came in from the inside of the right turn and never crossed


def swing(s, size=7.0):
    """Starts on the line, swings `size` metres right (+x) at 60 m, back on the line at 120 m."""
    return size * math.sin(math.pi * s / 120.0) if s <= 120.0 else 0.0


@pytest.mark.parametrize("sign, incoming, overshoot", [
    (+1, FROM_WEST, 7.0),   # left turn: the outside is the right, the swing's side
    (-1, FROM_EAST, 7.0),   # right turn: the outside is the left
    (+1, FROM_EAST, 0.0),   # right turn, swing to the right: inside the turn, no overshoot
])
def test_the_overshoot_is_the_largest_excursion_to_the_outside_of_the_turn(sign, incoming, overshoot):
    leg = L.measure_leg(along(lambda s: sign * swing(s)), (0.0, 0.0), NORTH, incoming)
    assert leg.overshoot_m == pytest.approx(overshoot)
    # back within 2 m at s = 120 - 120/pi asin(2/7) = 108.94 m
    assert leg.capture_m == pytest.approx(109.0)


def test_a_leg_never_captured_says_so_and_no_turn_has_no_overshoot():
    leg = L.measure_leg(along(lambda s: 10.0 * math.sin(2 * math.pi * s / 200.0)), (0.0, 0.0), NORTH, (1.0, 0.0))
    assert leg.capture_m is None
    assert leg.mid_rms_m == pytest.approx(10.0 / math.sqrt(2), rel=0.01)
    assert leg.mid_max_m == pytest.approx(10.0, abs=0.01)
    assert leg.overshoot_m is None  # flown straight on: no turn to overshoot


def test_the_next_turn_beginning_late_in_the_leg_is_not_a_loss_of_capture():
    # on the line, then from 950 m curving right (+x) into the next leg, due east
    pts = along(lambda s: 0.0 if s < 950 else (s - 950) ** 2 / 100.0)
    assert L.measure_leg(pts, (0.0, 0.0), NORTH, FROM_EAST, outgoing=(1000.0, 500.0)).capture_m == 0.0
    # the same departure before a left turn is to the outside of it: the leg was lost
    assert L.measure_leg(pts, (0.0, 0.0), NORTH, FROM_EAST, outgoing=(1000.0, -500.0)).capture_m is None


def test_legs_as_flown_from_mission_current_after_a_takeoff_and_a_jump():
    items = {1: None, 2: (0.0, 0.0), 3: (400.0, 0.0)}   # 1: NAV_TAKEOFF, 2 and 3 waypoints; 4: a DO_JUMP
    track = [(0.0, -100.0, -10.0, 0.0, None, None)]           # before arming: no item
    track += [(t, -100.0 + t, -10.0, 0.0, None, 1) for t in range(5)]            # the climb
    track += [(t, -100.0 + t, -10.0 * (1 - t / 100), 0.0, None, 2) for t in range(5, 101)]
    track += [(t, t - 100.0, 0.0, 0.0, -1.5, 3) for t in range(101, 500)]
    track += [(500.0, 400.0, 0.0, 0.0, None, 4)]              # the DO_JUMP shows for a moment
    track += [(t, 400.0 - (t - 500), 0.0, 0.0, None, 2) for t in range(501, 900)]  # back to 2 ...
    track += [(t, 0.0, 0.0, 0.0, None, 3) for t in range(900, 910)]                # ... and to 3 again
    legs = L.legs_flown(track, items, {2, 3})
    assert [(g.from_seq, g.to_seq) for g in legs] == [(None, 2), (2, 3), (3, 2), (2, 3)]
    assert legs[0].length_m == pytest.approx(math.hypot(95.0, 9.5))  # from where the climb ended
    assert legs[1].length_m == pytest.approx(400.0) and legs[1].capture_m == 1.0  # its first sample
    assert legs[1].mid_path_rms_m == pytest.approx(1.5) and legs[0].mid_path_rms_m is None
    s = L.summarise(legs)
    assert s.legs_uncaptured == sum(g.capture_m is None for g in legs)
    assert "never" in L.table(legs) or s.legs_uncaptured == 0


def test_a_connector_between_two_passes_is_a_turn_left_out_of_the_summary():
    """Passes 60 m apart with NAV_TURN_RAD 50: the connector 3>4 is flown as the bulb turn beyond
    the pass ends, far from its own line; it is shown as a turn and not summed with the passes."""
    items = {2: (0.0, 0.0), 3: (400.0, 0.0), 4: (400.0, 60.0), 5: (0.0, 60.0)}
    # the climb-out ended heading east, 90 degrees off the way to item 2
    track = [(t - 25, -80.0, 30.0 + 4.0 * t, 50.0, 0.0, 2) for t in range(5)]
    track += [(t - 20, 4.0 * t - 80.0, 30.0 - 1.5 * t, 50.0, 0.0, 2) for t in range(20)]
    track += [(t, 4.0 * t, 0.0, 50.0, 0.0, 3) for t in range(101)]
    track += [(100 + k, 400.0 + 90.0 * math.sin(math.pi * k / 20), 30.0 * (1 - math.cos(math.pi * k / 20)),
               50.0, 0.0, 4) for k in range(1, 21)]
    track += [(120 + t, 400.0 - 4.0 * t, 60.0, 50.0, 0.0, 5) for t in range(1, 101)]
    legs = L.legs_flown(track, items, {2, 3, 4, 5}, turn_radius=50.0)
    # the climb-out's leg (from where the aircraft was) is a turn onto the first pass too
    assert [(g.to_seq, g.as_turn) for g in legs] == [(2, True), (3, False), (4, True), (5, False)]
    assert legs[2].mid_rms_m > 50.0  # the turn is nowhere near the connector's line
    assert L.summarise(legs).xtrack_mid_rms_m == pytest.approx(0.0)
    assert L.summarise(legs).overshoot_worst_m == pytest.approx(0.0)
    assert " turn " in L.table(legs)
    wide = L.legs_flown(track, items, {2, 3, 4, 5}, turn_radius=25.0)  # room for two fillets: a leg
    assert [g.as_turn for g in wide] == [True, False, False, False] and L.summarise(wide).xtrack_mid_rms_m > 10.0


def test_the_expectations_bound_the_leg_figures_and_an_uncaptured_leg_fails_capture(tmp_path):
    r = Report("m", legs=[{}, {}], capture_worst_m=120.0, legs_uncaptured=1, xtrack_mid_rms_m=3.0,
               overshoot_worst_m=9.0)
    doc = {"expect": {"capture_m_max": 150.0, "xtrack_mid_rms_m_max": 2.5, "overshoot_m_max": 10.0}}
    got = {o.key: o for o in evaluate(r, doc)}
    assert not got["capture_m_max"].passed and "1 of 2 legs never captured" in got["capture_m_max"].text
    assert not got["xtrack_mid_rms_m_max"].passed and got["overshoot_m_max"].passed
    r.legs_uncaptured = 0
    assert {o.key: o.passed for o in evaluate(r, doc)}["capture_m_max"]
    f = tmp_path / "m.expect.toml"
    f.write_text('[expect]\ncapture_m_max = "far"\n')
    with pytest.raises(ValueError, match="capture_m_max = 'far' is not a number"):
        load_expectations(f)
    f.write_text("[expect]\ncapture_max = 100\n")
    with pytest.raises(ValueError, match="'capture_max' is not an expectation"):
        load_expectations(f)
