"""Where a Monte Carlo step-response run's time goes: each part of a 50 Hz control step (1550 a
run) and of a run, timed alone on a trimmed, turbulent sampled aircraft (run 5 of the default
campaign, on a process's second simulator as every run after a worker's first), best of 5
repeats, in microseconds per call; the compiled physics inside the RK4 timed in compiled loops.
Single parts move by a third on a loaded machine: compare checkouts with ab_montecarlo.py.

    PYTHONPATH=/path/to/checkout python benchmarks/mc_profile.py [--json]
"""
import copy, json, math, sys, timeit
import numpy as np
from numba import njit
from analysis.montecarlo import campaign_for, _record
from analysis import mc_scenarios as S
from analysis.step_response import CONTROL_DT, STEPS, StepRun, control, controller_for, diverged, metrics, response
from autopilot.params import Params
from sitl.airframe import load_airframe
from sitl.simulator import Simulator
from sitl import dynamics as D
from sitl.aerodynamics import loads
from sitl.propulsion import propulsion_state
from sitl.rigid_body import rigid_body_derivative, dcm
from sitl.servos import accel as servo_accel
from sitl.ground import contact_loads
c = campaign_for("step-response")
x = _record(c, 5)["sample"]
af = S.sampled_airframe(load_airframe(), x)
def fresh():
    sim = Simulator(af, seed=x["sim_seed"], wind=S._wind(x), battery_charge=x["battery_charge"])
    return sim, sim.start_in_trim(18.0, altitude_agl=100.0)
fresh(); sim, trimmed = fresh()
ctl, mixer = controller_for(Params(), sim.throttle)
d = math.radians
ctl.start_at_trim(d(trimmed.pitch_deg), d(trimmed.roll_deg), d(trimmed.elevator_deg), d(trimmed.aileron_deg), trimmed.throttle)
sensed = S.Sensed()
tr = sim.truth(); m0 = sensed.measured(tr, sim.sample_sensors(tr))
hold = {"airspeed": m0.airspeed, "course": m0.course, "altitude": m0.altitude}
for _ in range(50): S._control_step(sim, ctl, sensed, hold, mixer)
tr = sim.truth(); sens = sim.sample_sensors(tr); m = sensed.measured(tr, sens)
u = control(ctl, m, hold["airspeed"], hold["course"], hold["altitude"], mixer)
w = sim.wind; xs = tuple(map(float, sim.x)); fields = sim._input_fields(sim._env)
run = StepRun("course", [k * 0.02 for k in range(750)], [0.1 + 0.01 * min(1.0, k / 100) for k in range(750)], 0.1, 0.11, False)

@njit
def _aero(mc, n):
    a = 0.0
    for i in range(n): a += loads(mc[0].aero, 1.2, 18.0 + i * 1e-12, 0.1, 1.0, 0.01, 0.02, 0.0, -0.02, 0.01)[0]
    return a
@njit
def _prop(mc, n):
    a = 0.0
    for i in range(n): a += propulsion_state(mc[0].propulsion, 900.0 + i * 1e-9, 0.5, 16.0, 18.0, 1.2)[0]
    return a
@njit
def _rigid(mc, x, n):
    a = 0.0
    for i in range(n):
        r = dcm(x[6], x[7], x[8], x[9])
        a += rigid_body_derivative(mc[0].inertia, x, r, 1.0 + i * 1e-9, 0.1, -8.0, 0.01, 0.02, 0.0, 900.0)[3]
    return a
@njit
def _servo(mc, n):
    a = 0.0
    for i in range(n): a += servo_accel(mc[0].servos, 0.01, 0.0, 0.02 + i * 1e-12)
    return a
@njit
def _deriv(mc, x, inp, n):
    a = 0.0
    for i in range(n): a += D.derivative(mc, x, D.Inputs(inp[0] + i * 1e-12, inp[1], inp[2], inp[3], inp[4], inp[5], inp[6], inp[7], inp[8]))[0][3]
    return a
K = 20000
for f, a in ((_aero, (sim.model, 2)), (_prop, (sim.model, 2)), (_rigid, (sim.model, xs, 2)), (_servo, (sim.model, 2)), (_deriv, (sim.model, xs, fields, 2))):
    f(*a)

def t(stmt, n):
    return min(timeit.repeat(stmt, number=n, repeat=5, globals=globals())) / n * 1e6
out = {}
out["step: sim.truth()"] = t("sim.truth()", 2000)
out["step: sim.sample_sensors()"] = t("sim.sample_sensors()", 2000)
out["step: sim.sample_sensors(truth)"] = t("sim.sample_sensors(tr)", 2000)
out["step: Sensed.measured()"] = t("sensed.measured(tr, sens)", 2000)
out["step: control(): 7 PIDs + mixer"] = t("control(ctl, m, hold['airspeed'], hold['course'], hold['altitude'], mixer)", 2000)
out["step: sim.set_controls()"] = t("sim.set_controls(*u)", 2000)
out["step: sim.advance(0.02)"] = t("sim.advance(0.02)", 1000)
out["  advance: wind.step (Dryden)"] = t("w.step(1.0, 0.02, 100.0, 18.0 + 1e-6 * (sim.steps % 7), 0.1)", 2000)
out["  advance: _environment (isa, battery V)"] = t("sim._environment()", 2000)
out["  advance: integrate() call, 4 RK4 steps"] = t("D.integrate(sim.model, xs, fields, sim.dt, 4)", 1000)
out["  advance: integrate() call, 0 steps"] = t("D.integrate(sim.model, xs, fields, sim.dt, 0)", 1000)
for lab, f, a in (("    in RK4: derivative (x4 per RK4 step)", _deriv, (sim.model, xs, fields, K)), ("    in derivative: aerodynamics", _aero, (sim.model, K)),
                  ("    in derivative: propulsion", _prop, (sim.model, K)), ("    in derivative: rigid body + dcm", _rigid, (sim.model, xs, K)),
                  ("    in derivative: one servo", _servo, (sim.model, K))):
    out[lab] = min(timeit.repeat(lambda: f(*a), number=1, repeat=5)) / K * 1e6
out["step: response() + diverged()"] = t("response('course', tr, 0.1); diverged(tr, 18.0, 100.0)", 2000)
out["run: Simulator() + start_in_trim()"] = t("fresh()", 10)
out["run: copy.deepcopy((sim, ctl, sensed))"] = t("copy.deepcopy((sim, ctl, sensed), {id(sim.af): sim.af, id(sim.model): sim.model})", 10)
out["run: metrics() of a 750-sample window"] = t("metrics(run, step_at=0.0)", 50)
if "--json" in sys.argv:
    print(json.dumps(out))
else:
    for k, v in out.items():
        print(f"{k:<46} {v:10.2f} us")
