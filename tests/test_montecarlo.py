"""Monte Carlo campaigns: sampling, reproducibility (alone, pool, Dask), failures, sensitivity, CLI."""
import io
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from analysis import montecarlo as mc
from harness.plan import mission
from analysis.step_response import fly_step, metrics
from autopilot.params import Params
from sitl.simulator import DEFAULT_HOME, Simulator
from sitl.wind import WindModel

SHORT = {"airspeed": 2.0, "course": 3.0, "altitude": 4.0}  # s: enough for rise, peak and overshoot
CALM = mc.Environment(wind_max_mps=0.0, turbulence_max_w20_mps=0.0, battery_charge=(1.0, 1.0), noise_scale=(0.0, 0.0))


def outcomes(records):
    return [(r["run"], r["sample"], r.get("outcome"), r.get("error")) for r in records]


def test_run_k_draws_from_the_kth_child_of_the_campaign_seed(af):
    child = np.random.SeedSequence(42).spawn(6)[5]
    assert (mc.run_seed_sequence(42, 5).generate_state(4) == child.generate_state(4)).all()
    assert mc.sample(af, 42, 5) == mc.sample(af, 42, 5)
    assert mc.sample(af, 42, 5) != mc.sample(af, 42, 6) != mc.sample(af, 43, 5)


@pytest.mark.parametrize("distribution", ["normal", "uniform"])
def test_samples_follow_the_bounds(af, distribution):
    xs = [mc.sample(af, 7, k, distribution) for k in range(3000)]
    assert set(af.bounds) <= set(xs[0]) and len(af.bounds) >= 20
    for name in ("CLa", "Cma", "Cmq", "KT"):
        lo, hi = af.bounds[name]
        v = np.array([x[name] for x in xs])
        if distribution == "uniform":
            assert lo <= v.min() and v.max() <= hi
        else:  # the bounds are the 2.5 and 97.5 percentiles
            assert np.mean(v < lo) == pytest.approx(0.025, abs=0.01)
            assert np.mean(v > hi) == pytest.approx(0.025, abs=0.01)
    charge = np.array([x["battery_charge"] for x in xs])
    assert charge.min() >= mc.STEP_ENVIRONMENT.battery_charge[0] and charge.max() <= 1.0


def test_sim_parameters_are_drawn_last_within_their_ranges_as_the_simulator_takes_them(af):
    env = replace(mc.STEP_ENVIRONMENT, sim=(("SIM_GPS_LAG_MS", 100.0, 400.0), ("SIM_BARO_DRIFT", -0.05, 0.05),
                                            ("SIM_ARSPD_FAIL", 1.0, 1.0)))
    xs = [mc.sample(af, 3, k, env=env) for k in range(200)]
    for k, x in enumerate(xs[:5]):   # naming SIM_ ranges changes none of the other draws
        plain = mc.sample(af, 3, k)
        assert {n: v for n, v in x.items() if not n.startswith("SIM_")} == plain
    lag = np.array([x["SIM_GPS_LAG_MS"] for x in xs])
    assert lag.min() >= 100 and lag.max() <= 400 and (lag == np.round(lag)).all()   # an INT16: whole ms
    assert lag.max() - lag.min() > 250   # spread over the range
    drift = np.array([x["SIM_BARO_DRIFT"] for x in xs])
    assert -0.05 <= drift.min() < -0.04 and 0.04 < drift.max() <= 0.05
    assert {x["SIM_ARSPD_FAIL"] for x in xs} == {1.0}   # LO = HI: fixed
    assert mc.sampled_inputs(af, env)[-2:] == ["SIM_GPS_LAG_MS", "SIM_BARO_DRIFT"]   # ranked, the fixed one not


@pytest.mark.parametrize("setting, message", [
    ("SIM_NO_SUCH=1", "no SIM_ parameter SIM_NO_SUCH"),
    ("SIM_GPS_LAG_MS=100:5000", "SIM_GPS_LAG_MS takes 0 to 2000 ms"),
    ("SIM_BARO_DRIFT=0.1:-0.1", "LO <= HI"),
    ("SIM_WIND_SPD=fast", "expected NAME=LO:HI"),
])
def test_a_sim_range_the_simulator_would_refuse_is_refused_naming_it(setting, message):
    with pytest.raises(ValueError, match=message):
        mc.sim_range(setting)
    assert mc.sim_range("wind_spd=2:6") == ("SIM_WIND_SPD", 2.0, 6.0)   # SIM_ optional, as uav-gcs fly --sim


def test_a_sim_parameter_drawn_reaches_the_simulator_of_a_step_run():
    """A baro drifting 0.1 m/s moves the altitude loop's 1 m step by a metre over its 10 s window."""
    calm = mc.Campaign("step-response", seed=2, env=CALM)
    drifting = replace(calm, env=replace(CALM, sim=(("SIM_BARO_DRIFT", 0.1, 0.1),)))
    still, drift = mc.fly_run(calm, 0), mc.fly_run(drifting, 0)
    assert still["ok"] and drift["ok"]
    assert abs(still["outcome"]["altitude.steady_state_error_pct"]) < 5.0
    assert drift["outcome"]["altitude.steady_state_error_pct"] > 30.0
    # the airspeed loop barely notices (its altitude hold reads the same baro)
    assert drift["outcome"]["airspeed.rise_time_s"] == pytest.approx(still["outcome"]["airspeed.rise_time_s"], rel=0.05)


def test_calm_nominal_run_reproduces_the_reference_step_tests():
    """Integrators started at the exact trim, 1 s lead and short windows measure the same response
    as `uav-gcs step-response`'s 15 s settle (rise, peak and overshoot, which a short window keeps)."""
    c = mc.Campaign("step-response", env=CALM)
    got = mc.fly_run(c, None)["outcome"]
    for loop in ("airspeed", "altitude"):
        ref = metrics(fly_step(loop, Params()))
        assert got[f"{loop}.rise_time_s"] == pytest.approx(ref["rise_time_s"], abs=0.03)
        # (the airspeed step's 1.4 % overshoot has a flat top: its peak time moves by tenths)
        assert got[f"{loop}.peak_time_s"] == pytest.approx(ref["peak_time_s"], abs=0.1)
        assert got[f"{loop}.overshoot_pct"] == pytest.approx(ref["overshoot_pct"], abs=1.5)


def test_aircraft_starts_trimmed_in_the_air_mass():
    """Trim is relative to the air: in a steady wind start_in_trim gives the trim airspeed, and the
    ground velocity carries the wind."""
    wind = WindModel(__import__("random").Random(1), WindModel.steady_from(6.0, 30.0))
    sim = Simulator(wind=wind)
    sim.start_in_trim(18.0, 100.0)
    t = sim.truth()
    assert t.airspeed == pytest.approx(18.0, abs=0.02)
    still = Simulator()
    still.start_in_trim(18.0, 100.0)
    for got, calm, w in zip(t.vel_ned, still.truth().vel_ned, wind.steady_ned):
        assert got == pytest.approx(calm + w, abs=1e-9)


def test_same_seed_same_campaign_serial_pool_and_replay_alike():
    c = mc.Campaign("step-response", seed=11, windows=SHORT)
    serial = mc.run_campaign(c, 4, workers=1)
    pooled = mc.run_campaign(c, 4, workers=2)
    assert all(r["ok"] for r in serial)
    assert outcomes(serial) == outcomes(pooled)
    assert outcomes([mc.fly_run(c, 2)]) == outcomes(serial[2:3])
    other = mc.run_campaign(replace(c, seed=12), 1)
    assert other[0]["outcome"] != serial[0]["outcome"]


def dies_on_run_2(campaign, index):
    """A run that takes its worker process down with it (as an out-of-memory kill would)."""
    if index == 2:
        os._exit(7)
    return mc.fly_run(campaign, index)


def test_a_run_that_kills_its_worker_is_recorded_and_the_campaign_goes_on():
    c = mc.Campaign("step-response", seed=11, windows=SHORT)
    records = mc.run_campaign(c, 5, workers=2, fly=dies_on_run_2)
    assert [r["run"] for r in records] == [0, 1, 2, 3, 4]
    assert not records[2]["ok"] and mc.WORKER_DIED in records[2]["error"] and records[2]["seed"] == 11
    assert records[2]["sample"] == mc.fly_run(c, 2)["sample"]  # the draws of run 2, for --replay
    others = [r for r in records if r["run"] != 2]
    assert all(r["ok"] for r in others)
    # The runs that shared the pool with it were flown again, alone, to the same result.
    serial = mc.run_campaign(c, 5)
    assert outcomes(others) == outcomes(serial[:2] + serial[3:])


def test_a_run_that_cannot_trim_is_recorded_and_the_campaign_goes_on(af):
    # Cm0 far outside the seed's bounds: some aircraft need more elevon than there is to trim.
    wide = replace(af, bounds={**af.bounds, "Cm0": (-0.13, 0.0)})
    c = mc.Campaign("step-response", seed=5, distribution="uniform", airframe=wide, windows=SHORT, env=CALM)
    records = mc.run_campaign(c, 8, workers=2)
    failed = [r for r in records if not r["ok"]]
    assert len(records) == 8 and failed and len(failed) < 8
    assert all("no trim" in r["error"] and r["seed"] == 5 for r in failed)
    report = mc.step_report(c, records, None, 1.0, 1)
    assert [f["run"] for f in report["failed"]] == [r["run"] for r in failed]
    assert report["metrics"]["altitude"]["overshoot_pct"]["n"] == 8 - len(failed)
    assert "failed runs: %d" % len(failed) in mc.step_text(report)


def test_sensitivity_ranks_the_pitch_stiffness_first_for_the_altitude_overshoot(af):
    # Only Cma and the unused KM vary (Cma's bounds widened so that 8 runs tell): Cma must lead
    # the altitude overshoot's ranking, by far; the constant environment columns are skipped.
    bounds = {"Cma": (-0.40, -0.15), "KM_seed": af.bounds["KM_seed"]}
    c = mc.Campaign("step-response", seed=2, distribution="uniform", airframe=replace(af, bounds=bounds),
                    windows=SHORT, env=CALM)
    records = mc.run_campaign(c, 8, workers=2)
    rows = mc.sensitivity(records, mc.sampled_inputs(c.airframe, c.env), ["altitude.overshoot_pct", "course.settling_time_s"])
    ranking = rows["altitude.overshoot_pct"]
    # (eight runs: Spearman's rho moves in steps of 6/504; the unused KM stays far below)
    assert ranking[0]["input"] == "Cma" and abs(ranking[0]["rho"]) > 0.8 > 0.5 > abs(ranking[1]["rho"])
    assert {d["input"] for d in ranking} == {"Cma", "KM_seed"}  # wind, noise, charge: constant
    assert rows["course.settling_time_s"] == []  # never settles in 3 s: a constant output


def test_sensitivity_and_percentiles_on_constant_and_unreached_columns():
    records = [{"ok": True, "sample": {"a": float(k), "b": 1.0}, "outcome": {"y": float(k * k), "z": 3.0,
                                                                           "w": None if k > 6 else float(k)}}
               for k in range(10)]
    rows = mc.sensitivity(records, ["a", "b"], ["y", "z", "w"])
    assert [d["input"] for d in rows["y"]] == ["a"] and rows["y"][0]["rho"] == pytest.approx(1.0)
    assert rows["z"] == []
    assert rows["w"][0]["rho"] > 0.95  # unreached ranks as the largest (three tied)
    p = mc.percentiles(mc._values(records, "w"))
    assert p["p5"] == 0.0 and p["median"] == 4.0 and p["p95"] is None  # 30 % never reached


def test_progress_shows_runs_rate_and_time_left():
    clock = iter([0.0, 10.0, 20.0, 30.0, 40.0])
    out = io.StringIO()
    bar = mc.Progress(4, stream=out, now=lambda: next(clock))
    bar.update({"ok": True})
    bar.update({"ok": False})
    lines = out.getvalue().splitlines()
    assert "1/4 runs" in lines[0] and "0.1 runs/s" in lines[0] and "left 30s" in lines[0]
    assert "2/4 runs" in lines[1] and "1 failed" in lines[1]


def test_mission_campaign_reports_completion_and_errors():
    items = mission(DEFAULT_HOME, (22, 0, 0, 40.0), (16, 300, 0, 50.0), (16, 300, 300, 50.0),
                    (16, 0, 300, 50.0), (16, -150, 0, 30.0), (21, 0, 0, 0.0))
    home = (DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_m)
    c = mc.Campaign("test-mission", seed=4, env=mc.MISSION_ENVIRONMENT, items=items, home=home, max_s=300.0)
    records = mc.run_campaign(c, 3, workers=2)
    assert all(r["ok"] for r in records), [r.get("error") for r in records]
    done = [r["outcome"] for r in records]
    report = mc.mission_report(c, records, 1.0, 2)
    assert report["completion_rate_pct"] == pytest.approx(100.0 * sum(o["completed"] for o in done) / 3)
    assert report["crash_rate_pct"] == pytest.approx(100.0 * sum(o["crashed"] for o in done) / 3)
    flown = [o for o in done if o["completed"]]
    assert flown, "no run completed the mission"
    for o in flown:  # legs flown, pack drawn: figures a completed lap must have
        assert 0.0 < o["xtrack_rms_m"] < 30.0 and o["duration_s"] > 100.0
    for o, r in zip(done, records):
        assert o["battery_left_pct"] < 100.0 * r["sample"]["battery_charge"]
    assert f"completed {report['completion_rate_pct']:.1f} %" in mc.mission_text(report)
    # A SIM_ parameter reaches the simulator through the autopilot, as a ground station's PARAM_SET:
    # the same runs on a pack of 1.5 Ah instead of 2.191 Ah use a larger share of it (a new pack's
    # capacity starts it full, in place of the drawn charge).
    small = mc.run_campaign(replace(c, env=replace(c.env, sim=(("SIM_BATT_CAP_AH", 1.5, 1.5),))), 3, workers=2)
    for big, little in zip(records, small):
        assert little["ok"] and little["sample"]["SIM_BATT_CAP_AH"] == 1.5
        used_big = 100.0 * big["sample"]["battery_charge"] - big["outcome"]["battery_left_pct"]
        used_small = 100.0 - little["outcome"]["battery_left_pct"]
        assert used_small > 1.2 * used_big   # 2.191 / 1.5 = 1.46 for the same flight


def test_cli_campaign_json_and_replay_of_one_run_agree(uav_gcs):
    p = uav_gcs("montecarlo", "--runs", "2", "--seed", "9", "--workers", "2", "--json")
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    assert "2/2 runs" in p.stderr and report["runs"] == 2 and report["timing"]["wall_s"] > 0
    assert set(report["metrics"]) == {"airspeed", "course", "altitude"}
    r = uav_gcs("montecarlo", "--seed", "9", "--replay", "1", "--json")
    assert r.returncode == 0, r.stderr
    alone = json.loads(r.stdout)
    assert alone["sample"] == report["records"][1]["sample"]
    assert alone["outcome"] == report["records"][1]["outcome"]


@pytest.mark.parametrize("args, message", [
    (("--runs", "0"), "--runs 0"),
    (("--scenario", "/nonexistent/m.waypoints"), "/nonexistent/m.waypoints"),
    (("--battery", "50"), "--battery"),
    (("--workers", "0"), "--workers"),
    (("--noise-scale", "0,inf"), "--noise-scale"),
    (("--sim", "SIM_GPS_LAG_MS=0:9000"), "SIM_GPS_LAG_MS takes 0 to 2000 ms"),
    (("--sim", "SIM_NOPE=1"), "no SIM_ parameter SIM_NOPE"),
    (("--param", "NOPE=1"), "unknown parameter 'NOPE'"),
    (("--param", "SIM_WIND_SPD=3"), "drawn with --sim"),
])
def test_cli_bad_input_exits_2_naming_it(args, message, uav_gcs):
    p = uav_gcs("montecarlo", *args)
    assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr


def test_cli_malformed_mission_names_the_line(tmp_path, uav_gcs):
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t23.1\t113.3\t20\t1\n1\t0\t3\t16\t0\t0\n")
    p = uav_gcs("montecarlo", "--scenario", str(bad))
    assert p.returncode == 2 and "line 3" in p.stderr and str(bad) in p.stderr


def test_dask_cluster_on_loopback_gives_the_same_runs():
    pytest.importorskip("distributed")
    from distributed import LocalCluster
    c = mc.Campaign("step-response", seed=11, windows=SHORT)
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                      processes=True) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        on_dask = mc.run_campaign(c, 4, scheduler=cluster.scheduler_address)
        # Dask retries a run whose worker died on other workers, then gives up on it: recorded.
        with_death = mc.run_campaign(c, 4, scheduler=cluster.scheduler_address, fly=dies_on_run_2)
    serial = mc.run_campaign(c, 4, workers=1)
    assert outcomes(on_dask) == outcomes(serial)
    assert not with_death[2]["ok"] and mc.WORKER_DIED in with_death[2]["error"]
    assert outcomes(with_death[:2] + with_death[3:]) == outcomes(serial[:2] + serial[3:])


def test_a_campaign_where_every_run_fails_still_reports(uav_gcs):
    """Found in review: with no run flown (arming refused at 1-2 % charge) the text report raised
    on the missing shares instead of reporting the failures."""
    square = Path(__file__).resolve().parent.parent / "missions" / "square.waypoints"
    p = uav_gcs("montecarlo", "--runs", "2", "--battery", "1,2", "--scenario", str(square))
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode == 0 and "completed -, crashed -" in p.stdout
