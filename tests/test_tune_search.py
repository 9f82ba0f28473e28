"""`uav-gcs tune --search`: the tolerances it scores against, and a tiny search end to end (the
file it writes holds the gains it reports, the margins it claims are theirs, it improves on where it
started); bad options are refused before anything flies."""
import json

import pytest

from analysis.step_response import PAPER_TABLE
from analysis.tune import loop_margins
from analysis.tune_search import (DIVERGED_ERROR, GAIN_NAMES, GM_MIN_DB, PM_MIN_DEG, SPEEDS, margin_shortfall,
                                  step_errors)
from autopilot.control.from_params import gains_from
from autopilot.persistence import load_params
from gcs_tools.__main__ import main


def test_the_paper_table_scores_zero_and_each_tolerance_bites():
    paper = step_errors("course", PAPER_TABLE["course"])
    assert paper["rise_time_s"] == paper["settling_time_s"] == paper["overshoot_pct"] == 0.0
    assert max(paper.values()) < 1.0   # (its 0.15 % steady-state error is within "under 1 %")
    m = dict(PAPER_TABLE["airspeed"])
    inside = dict(m, rise_time_s=m["rise_time_s"] * 1.34, overshoot_pct=9.9, steady_state_error_pct=0.99)
    assert max(step_errors("airspeed", inside).values()) <= 1.0
    for k, v in (("rise_time_s", m["rise_time_s"] * 1.36), ("peak_time_s", m["peak_time_s"] * 0.64),
                 ("overshoot_pct", 10.1), ("steady_state_error_pct", 1.01), ("settling_time_s", None)):
        assert step_errors("airspeed", dict(m, **{k: v}))[k] > 1.0, k
    assert set(step_errors("altitude", {"diverged": True}).values()) == {DIVERGED_ERROR}


def test_margin_shortfall_is_zero_only_when_every_margin_holds():
    ok = {"phase_margin_deg": PM_MIN_DEG, "gain_margin_db": GM_MIN_DB}
    assert margin_shortfall({18.0: {"roll": ok, "pitch": dict(ok, gain_margin_db=None)}}) == 0.0
    assert margin_shortfall({18.0: {"roll": ok}, 24.0: {"pitch": dict(ok, phase_margin_deg=40.0)}}) == \
        pytest.approx(5.0 / PM_MIN_DEG)


def test_a_tiny_search_writes_what_it_reports_and_improves_on_the_defaults(tmp_path, capsys, af):
    out = tmp_path / "found.param"
    assert main(["tune", "--search", "--budget", "16", "--seed", "3", "--out", str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    start, found = r["start"], r["found"]
    assert found["cost"] < start["cost"]   # even sixteen evaluations improve on the defaults
    assert found["margin_shortfall"] <= start["margin_shortfall"]
    params, warnings = load_params(out)
    assert not warnings and {n: params[n] for n in GAIN_NAMES} == found["gains"]
    # the margins it reports are the file's gains' margins, and "feasible" means every one holds
    gains = gains_from(params)
    for v in SPEEDS:
        for loop, m in loop_margins(af, gains, v).items():
            assert m == pytest.approx(found["margins"][str(v)][loop]), (v, loop)
            if found["feasible"]:
                assert m["phase_margin_deg"] >= PM_MIN_DEG and m["gain_margin_db"] >= GM_MIN_DB, (v, loop)


@pytest.mark.parametrize("argv, words", [
    (["tune", "--search", "--budget", "0"], "--budget '0'"),
    (["tune", "--search", "--budget", "soon"], "--budget 'soon'"),
    (["tune", "--search", "--budget=-5s"], "--budget '-5s'"),
    (["tune", "--budget", "10"], "--budget is an option of --search"),
    (["tune", "--search", "--out", "/nonexistent-dir/x.param"], "--out"),
])
def test_bad_search_options_are_refused_before_anything_flies(argv, words, capsys):
    assert main(argv) == 2
    assert words in capsys.readouterr().err
