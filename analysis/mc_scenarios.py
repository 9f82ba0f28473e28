"""What one Monte Carlo run flies: the paper's three step tests, or a mission, on a sampled aircraft.

Each run function takes the sampled airframe and the sampled environment (a dict from
`montecarlo.sample`) and returns a flat dict of outcomes plus its cost split into trim and flight
(CPU seconds of the thread that ran it). Everything goes through the simulator's public API, so a faster
physics core makes campaigns faster without a change here.

The sensed state. Flown on ground truth, the loops would never see sensor noise. A mission run
flies the autopilot on the estimator its AHRS_EKF_TYPE names, the EKF by default, as every
flight does (`--param AHRS_EKF_TYPE=10`: the truth). The step tests' loops read what the sensors
say: body rates from the gyro (noise and turn-on bias), airspeed from the pitot's differential
pressure, altitude from the barometer zeroed at the start (as autopilots zero it at boot), with
attitude and course true (the paper's loops, run without the autopilot's estimator).
"""
from __future__ import annotations

import copy
import math
import random
import time

from autopilot.estimation import BaroAltitude, estimator_for, pitot_airspeed
from autopilot.params import Params
from sitl.airframe import Airframe
from sitl.simulator import Simulator
from sitl.trim import TrimCondition, trim
from sitl.wind import WindModel
from uavmath.geodesy import Home

from .step_response import (CONTROL_DT, STEPS, Measured, StepRun, control, controller_for, diverged, metrics,
                            response)

LOOPS = ("airspeed", "course", "altitude")
METRICS = ("rise_time_s", "peak_time_s", "overshoot_pct", "settling_time_s", "steady_state_error_pct")
# Campaign step tests, shorter than `uav-gcs step-response`'s (30, 75, 35 s with a 15 s settle):
# the trim is solved exactly for each sample and the integrators start at it, so the loops need
# no settle. One second of level flight before the steps lets the noise and turbulence reach
# their steady state; the windows after the step are long enough for every metric of the paper's
# table (its course loop peaks at 9.1 s) with the steady-state error taken over their last 2 s.
LEAD_S = 1.0
WINDOW_S = {"airspeed": 5.0, "course": 15.0, "altitude": 10.0}
TRIM_AIRSPEED = 18.0
TRIM_ALTITUDE = 100.0


class Sensed:
    """The step tests' sensed state (module docstring): rates from the gyro, airspeed from the
    pitot, altitude from the baro relative to its first reading."""

    def __init__(self) -> None:
        self._baro = BaroAltitude()

    def measured(self, truth, sensors) -> Measured:
        """For the step tests' loops."""
        airspeed = pitot_airspeed(sensors.diff_pressure_pa, truth.alt_m)
        alt = self._baro.altitude(sensors.pressure_alt_m, truth.alt_m)
        phi, theta, _ = truth.euler
        vn, ve, vd = truth.vel_ned
        h = -truth.pos_ned[2] + (alt - truth.alt_m)  # above home, with the baro's error
        return Measured(airspeed, math.atan2(ve, vn), h, -vd, phi, theta, *sensors.gyro)


def sampled_airframe(af: Airframe, x: dict) -> Airframe:
    """The nominal airframe with the sampled coefficients, and its sensor errors scaled."""
    values = {k: v for k, v in x.items() if k in af.bounds}
    g, b, s = x["gyro_noise_scale"], x["baro_noise_scale"], x["pitot_noise_scale"]
    values.update(gyro_noise=af.gyro_noise * g, gyro_bias=af.gyro_bias * g,
                  baro_noise=af.baro_noise * b, baro_bias=af.baro_bias * b,
                  airspeed_noise=af.airspeed_noise * s, airspeed_bias=af.airspeed_bias * s)
    return af.with_values(**values)


def sim_names(x: dict) -> list[str]:
    """The SIM_ parameters a run's draws set."""
    return [k for k in x if k.startswith("SIM_")]


def _wind(x: dict) -> WindModel:
    return WindModel(random.Random(f"{x['sim_seed']}/wind"), WindModel.steady_from(x["wind_mps"], x["wind_from_deg"]),
                     w20_mps=x["turbulence_w20_mps"])


def step_response_run(af: Airframe, x: dict, params: Params | None = None,
                      windows: dict[str, float] | None = None, keep_series: bool = False) -> dict:
    """The paper's three step tests (+1 m/s, +10 deg, +1 m) from one trim of this aircraft.

    The trim, the air-mass start and the second of level flight are shared: each test then
    continues from a copy of that state. Returned keys are "<loop>.<metric>" (None when the
    metric was not reached within the window, e.g. not settled), "<loop>.diverged", the trim's
    throttle and alpha, and "trim_s" / "flight_s" of CPU time."""
    windows = windows or WINDOW_S
    params = params or Params()
    t0 = time.thread_time()
    sim = Simulator(af, seed=x["sim_seed"], wind=_wind(x), battery_charge=x["battery_charge"])
    for name in sim_names(x):
        sim.set_sim_param(name, x[name])
    trimmed = sim.start_in_trim(TRIM_AIRSPEED, altitude_agl=TRIM_ALTITUDE)  # ValueError: no trim
    t1 = time.thread_time()
    c, mixer = controller_for(params, sim.throttle)
    d = math.radians
    c.start_at_trim(d(trimmed.pitch_deg), d(trimmed.roll_deg), d(trimmed.elevator_deg), d(trimmed.aileron_deg),
                    trimmed.throttle)
    sensed = Sensed()
    # Engaged holding what the sensors read, as an autopilot holds the present state.
    truth = sim.truth()
    m0 = sensed.measured(truth, sim.sample_sensors(truth))
    hold = {"airspeed": m0.airspeed, "course": m0.course, "altitude": m0.altitude}
    v_true0, h_true0 = truth.airspeed, -truth.pos_ned[2]
    for _ in range(round(LEAD_S / CONTROL_DT)):
        _control_step(sim, c, sensed, hold, mixer)
    out = {"trim_throttle": trimmed.throttle, "trim_alpha_deg": trimmed.alpha_deg}
    series = {}
    for loop in LOOPS:
        # The airframe (frozen) and its packed constants (read-only) are shared, not copied.
        s, cl, sn = copy.deepcopy((sim, c, sensed), {id(sim.af): sim.af, id(sim.model): sim.model})
        cmd = dict(hold)
        cmd[loop] += STEPS[loop]
        tr = s.truth()
        chi0 = math.atan2(tr.vel_ned[1], tr.vel_ned[0])
        y0 = response(loop, tr, chi0)  # the response is measured from where the aircraft is at the step
        ts, ys, failed = [], [], False
        for k in range(round(windows[loop] / CONTROL_DT)):
            tr = _control_step(s, cl, sn, cmd, mixer)
            ts.append(k * CONTROL_DT)
            ys.append(response(loop, tr, chi0))
            if diverged(tr, v_true0, h_true0):
                failed = True
                break
        run = StepRun(loop, ts, ys, y0, y0 + STEPS[loop], failed)
        for key, v in metrics(run, step_at=0.0).items():
            out[f"{loop}.{key}"] = v
        if keep_series:
            series[loop] = run
    out["trim_s"], out["flight_s"] = t1 - t0, time.thread_time() - t1
    if keep_series:
        out["series"] = series
    return out


def _control_step(sim: Simulator, c, sensed: Sensed, cmd: dict, mixer):
    tr = sim.truth()
    m = sensed.measured(tr, sim.sample_sensors(tr))  # the truth's rotation and velocity, not computed again
    sim.set_controls(*control(c, m, cmd["airspeed"], cmd["course"], cmd["altitude"], mixer))
    sim.advance(CONTROL_DT)
    return tr


MISSION_OUTCOMES = ("completed", "crashed", "xtrack_rms_m", "xtrack_max_m", "alt_err_rms_m", "alt_err_max_m",
                    "battery_left_pct", "duration_s", "energy_wh")


def mission_run(af: Airframe, x: dict, items, home: tuple[float, float, float], params: Params | None = None,
                max_s: float = 1800.0, fence=(), rally=()) -> dict:
    """Fly the mission in lockstep on this aircraft in this environment; the autopilot keeps the
    nominal parameters (it does not know the sampled aircraft). The aircraft must trim at the
    cruise speed (ValueError otherwise), since a campaign aircraft that cannot fly level is no
    aircraft."""
    from harness.inprocess import Watch, fly, summarize
    params = params or Params()
    t0 = time.thread_time()
    cruise = trim(af, TrimCondition(params["AIRSPEED_CRUISE"], battery_charge=x["battery_charge"]))
    if not cruise.feasible:
        raise ValueError(f"no trim at {params['AIRSPEED_CRUISE']:g} m/s: " + "; ".join(cruise.problems))
    t1 = time.thread_time()
    sim = Simulator(af, home=Home(*home), seed=x["sim_seed"], wind=_wind(x), battery_charge=x["battery_charge"])
    watch = Watch()
    for name in sim_names(x):
        params.set(name, x[name])   # relayed to the simulator at the first exchange, as a GCS's PARAM_SET
    flight = fly(items, params, sim=sim, max_s=max_s, stop_when=watch, estimator=estimator_for(params),
                 fence=fence, rally=rally)
    summary = summarize(flight, items, watch)
    out = {k: summary[k] for k in MISSION_OUTCOMES}
    out.update(end_reason=summary["end_reason"], failsafe=summary["failsafes"][0]["kind"] if summary["failsafes"] else None,
               trim_throttle=cruise.throttle, trim_alpha_deg=cruise.alpha_deg,
               trim_s=t1 - t0, flight_s=time.thread_time() - t1)
    return out
