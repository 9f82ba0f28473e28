"""The default gains are the successive-loop-closure design but for the airspeed loop's and the
course integral, which are `uav-gcs tune --search --seed 0`'s; margins across the envelope; twelve
of the paper's fifteen step metrics within tolerance; the paper's gains, read in SI, are unstable on
this model (the findings the README reports)."""
import dataclasses

import pytest

from autopilot.control.stability import PAPER_GAINS, speed_scaler
from autopilot.params import Params
from autopilot.control.from_params import gains_from, limits_from
from analysis.step_response import fly_step, metrics
from analysis.tune import design, inner_loop_margins, loop_margins, rounded
from analysis.tune_search import step_errors


def test_default_gains_are_the_design_and_the_searched_airspeed_loop_and_course_integral(af):
    designed = rounded(design(af)[0])
    defaults = gains_from(Params())
    course = dataclasses.replace(defaults.course, ki=designed.course.ki)
    assert dataclasses.replace(defaults, airspeed=designed.airspeed, course=course) == designed
    # tune --search --seed 0
    assert (defaults.airspeed.kp, defaults.airspeed.ki, defaults.course.ki) == (0.4911, 0.1123, 0.01332)


def test_default_gains_reproduce_the_paper_s_step_table_but_three_metrics():
    """Within 35 % on the times, 10 points on overshoot, under 1 % steady-state error, except the
    course peak (its small integral: no fillet windup) and the altitude peak and settling (the
    pitch loop at its margins; README, the controllers)."""
    outside = {(loop, k) for loop in ("airspeed", "course", "altitude")
               for k, e in step_errors(loop, metrics(fly_step(loop, Params()))).items() if e > 1.0}
    assert outside == {("course", "peak_time_s"), ("altitude", "peak_time_s"), ("altitude", "settling_time_s")}


@pytest.mark.parametrize("airspeed", [14.0, 18.0, 24.0])
def test_default_loops_keep_the_issue_s_margins_across_the_envelope(af, airspeed):
    """All seven loops, with the servo and the loop delay, as flown (the rate loops' speed scaler)."""
    for loop, m in loop_margins(af, gains_from(Params()), airspeed).items():
        assert m["phase_margin_deg"] >= 45.0, loop
        assert m["gain_margin_db"] >= 6.0, loop


def test_without_the_speed_scaler_the_pitch_rate_loop_loses_its_gain_margin_at_24_m_s(af):
    """Why SCALING_SPEED is there: the same gains unscaled (SCALING_SPEED 0) keep 6 dB only up to 18 m/s."""
    p = Params()
    p.set("SCALING_SPEED", 0)
    plain = limits_from(p)
    assert speed_scaler(24.0, plain) == 1.0 and speed_scaler(24.0, limits_from(Params())) == pytest.approx(0.75)
    m = loop_margins(af, gains_from(Params()), 24.0, loops=("pitch_rate",), limits=plain)
    assert m["pitch_rate"]["gain_margin_db"] < 6.0


def test_the_speed_scaler_is_bounded_as_arduplane_bounds_it():
    L = limits_from(Params())   # SCALING_SPEED 18, AIRSPEED_MIN 13.5, AIRSPEED_MAX 26
    assert speed_scaler(18.0, L) == 1.0 and speed_scaler(12.0, L) == pytest.approx(1.5)
    assert speed_scaler(3.0, L) == 2.0                              # max(2, 18 / (0.7 x 13.5))
    assert speed_scaler(100.0, L) == pytest.approx(18.0 / 52.0)     # min(0.5, 18 / (2 x 26))


def test_paper_rate_loops_are_unstable_with_the_servo_and_sample_delay(af):
    m = inner_loop_margins(af, PAPER_GAINS, 18.0)
    assert m["roll_rate"]["gain_margin_db"] < 0 and m["pitch_rate"]["gain_margin_db"] < 0


@pytest.mark.parametrize("loop, max_overshoot, max_settle", [
    ("airspeed", 25.0, 10.0), ("course", 25.0, 45.0), ("altitude", 35.0, 15.0)])
def test_tuned_step_responses_are_well_damped(loop, max_overshoot, max_settle):
    m = metrics(fly_step(loop, Params()))
    assert not m["diverged"]
    assert m["overshoot_pct"] < max_overshoot and m["settling_time_s"] < max_settle
    assert m["steady_state_error_pct"] < 2.0


def test_paper_gains_diverge_on_this_model():
    p = Params()
    p.set("CTRL_GAIN_SET", 0)
    assert metrics(fly_step("altitude", p))["diverged"]
