"""The default gains are the successive-loop-closure design but for the airspeed loop's and the
course integral, which are `uav-gcs tune --search --seed 0`'s; margins across the envelope; twelve
of the paper's fifteen step metrics within tolerance; the paper's gains, read in SI, are unstable on
this model (the findings the README reports)."""
import dataclasses

import pytest

from autopilot.control.stability import PAPER_GAINS
from autopilot.params import Params
from autopilot.control.from_params import gains_from
from analysis.step_response import fly_step, metrics
from analysis.tune import design, inner_loop_margins, rounded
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
def test_tuned_loops_have_margins_across_the_envelope(af, airspeed):
    for loop, m in inner_loop_margins(af, gains_from(Params()), airspeed).items():
        assert m["phase_margin_deg"] > 40.0, loop
        assert m["gain_margin_db"] > 3.0, loop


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
