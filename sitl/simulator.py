"""The simulator executive: one fixed-step RK4 physics loop with the models called in a fixed order.

Every wind step (50 Hz): atmosphere -> wind -> battery voltage, held over the wind step's physics
steps; each physics step (200 Hz): RK4 of the 19-float state (actuators, propulsion, aerodynamics,
ground and rigid body inside, see dynamics.py) -> limits -> ground and crash check. The physics
steps between wind updates run as one compiled kernel call (dynamics.integrate). The state's slots
are named in state.py. Time is a step
counter times dt, so no clock is read and the same seed gives the same flight. The exchange with an
autopilot (sample sensors, take commands) happens at any multiple of dt.
"""
from __future__ import annotations

import math
import random
from typing import NamedTuple

from uavlink.hil_types import SensorReadings
from uavmath.atmosphere import isa
from uavmath.geodesy import Home, ned_to_geodetic
from uavmath.rotations import body_to_ned, euler_to_quat, ned_to_body, quat_to_dcm, quat_to_euler, yaw_of
from uavmath.terrain import TerrainError, TerrainModel

from .airframe import Airframe, load_airframe
from .battery import terminal_voltage
from .faults import SimSettings
from .dynamics import Aux, Inputs, derivative, integrate, model_constants
from .ground import crash_reason, resting_depth
from .sensors import Sensors
from .state import (I_CHARGE, I_OMEGA, I_P, I_PD, I_PE, I_PN, I_Q, I_Q0, I_Q1, I_Q2, I_Q3, I_R, I_SURF1_RATE,
                    I_SURF2_RATE, I_U, I_V, I_W, N_STATE, POS, QUAT, RATES, VEL_BODY)
from .wind import WindModel

DEFAULT_HOME = Home(23.1586, 113.3540, 20.0)  # South China Agricultural University, Guangzhou
# The wind, air density and battery voltage are updated at this rate and held in between. The
# turbulence's bandwidth at this airframe's speeds is a few rad/s even at 3 m above ground, far
# below the 25 Hz this resolves, and the Dryden filters are discretised exactly for any step.
WIND_RATE_HZ = 50.0


class Truth(NamedTuple):
    """Ground truth at one instant, SI units (a NamedTuple: built 50 times a second, it is cheap)."""
    time_s: float
    pos_ned: tuple[float, float, float]
    lat_deg: float
    lon_deg: float
    alt_m: float                       # AMSL
    vel_ned: tuple[float, float, float]
    vel_body: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    euler: tuple[float, float, float]  # roll, pitch, yaw
    rates: tuple[float, float, float]  # body p, q, r
    specific_force: tuple[float, float, float]
    airspeed: float
    alpha: float
    beta: float
    wind_ned: tuple[float, float, float]
    elevator: float
    aileron: float
    throttle: float
    motor_rad_s: float
    thrust_n: float
    battery_voltage: float
    battery_current: float
    battery_used_ah: float
    battery_remaining: float
    on_ground: bool
    crashed: bool
    crash_reason: str | None
    air_density: float                 # kg/m^3, as held over the present wind step
    dcm: tuple[float, ...]             # body to NED rotation, row-major (what the sensors rotate by)


class Simulator:
    def __init__(self, airframe: Airframe | None = None, home: Home = DEFAULT_HOME, seed: int = 0,
                 wind: WindModel | None = None, physics_rate_hz: float = 200.0,
                 battery_charge: float = 1.0, heading_rad: float = 0.0,
                 terrain: TerrainModel | None = None) -> None:
        if not (math.isfinite(physics_rate_hz) and physics_rate_hz >= 200.0):
            raise ValueError(f"physics_rate_hz {physics_rate_hz!r} must be at least 200")
        if not (math.isfinite(battery_charge) and 0.0 < battery_charge <= 1.0):
            raise ValueError(f"battery_charge {battery_charge!r} must be within (0, 1]")
        self.af = airframe or load_airframe()
        self.model = model_constants(self.af)
        self.home = home
        # The ground: level at home's altitude without a terrain model; with one, home's altitude
        # plus the terrain's rise from home (as SIM_Aircraft::ground_height_difference).
        self.terrain = terrain
        self._terrain_home = terrain.height_amsl(home.lat_deg, home.lon_deg) if terrain is not None else 0.0
        self._ground_d = 0.0
        self.terrain_note: str | None = None  # why the ground is held where the terrain has no data
        self.seed = seed
        self.dt = 1.0 / physics_rate_hz
        self.wind_steps = max(1, round(physics_rate_hz / WIND_RATE_HZ))
        self.steps = 0
        # One rng per consumer, derived from the seed, so enabling turbulence does not change noise.
        self.sensors = Sensors(self.af, home, random.Random(f"{seed}/sensors"))
        self.wind = wind or WindModel(random.Random(f"{seed}/wind"))
        self.surf1_cmd = self.surf2_cmd = self.throttle = 0.0
        self.motor_scale = 1.0           # SIM_ENGINE_FAIL/MUL: the motor gets throttle times this
        self.crashed = False
        # Until the throw the thrower holds the wing still: resting unheld in a stiff breeze it
        # would lift a wingtip and cartwheel, which is not how a hand-launched aircraft waits.
        self.held = True
        self.crash_reason: str | None = None
        self._wind_ned = self.wind.steady_ned
        q = euler_to_quat(0.0, 0.0, heading_rad)
        x = [0.0] * N_STATE
        x[I_PD] = resting_depth(self.af)
        x[QUAT] = q
        x[I_CHARGE] = (1.0 - battery_charge) * self.af.batt_C
        self.x = x
        self._aux: Aux | None = None     # derived quantities at the present state, computed on demand
        self._kernel_x: tuple = ()       # the state as the last integration returned it
        self._start: tuple[float, float] | None = None  # (battery current, airspeed) at the start of the last step
        self._state_changed()  # also the battery, wind and air held over each wind step
        self.sim_params = SimSettings(self)

    def set_sim_param(self, name: str, value: float) -> float:
        """Set one SIM_ parameter (sitl/faults.py, ArduPilot SITL's names); returns the value held
        afterwards: the old one when `value` is refused (unknown name, out of range)."""
        return self.sim_params.set(self, name, value)

    # --- inputs -------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self.steps * self.dt

    def set_controls(self, surface1: float, surface2: float, throttle: float) -> None:
        """Normalised commands: the airframe's surfaces 1 and 2 (servos.layout; elevons: left, right)
        -1..1 of full travel (positive trailing edge down), throttle 0..1.
        Non-finite values are refused and the previous commands kept."""
        if not math.isfinite(surface1 + surface2 + throttle):  # one test per exchange; name it only then
            for name, v in (("surface1", surface1), ("surface2", surface2), ("throttle", throttle)):
                if not math.isfinite(v):
                    raise ValueError(f"control {name} = {v!r} is not finite")
        t = self.af.servo_travel
        self.surf1_cmd = max(-1.0, min(1.0, surface1)) * t
        self.surf2_cmd = max(-1.0, min(1.0, surface2)) * t
        self.throttle = max(0.0, min(1.0, throttle))

    def hand_launch(self) -> bool:
        """Throw the aircraft from rest: launch speed (over the ground) and pitch, into the wind
        when there is some (as a thrower faces it), else along its heading. Returns False (and
        does nothing) unless it is resting intact on the ground."""
        if self.crashed or not self.aux.touching or self.groundspeed() > 1.0:
            return False
        af, x = self.af, self.x
        _, _, psi = quat_to_euler(*x[QUAT])
        wn, we, _ = self.wind.steady_ned  # a thrower faces the mean wind, not the gust of the moment
        if math.hypot(wn, we) > 1.0:
            psi = math.atan2(-we, -wn)
        q = euler_to_quat(0.0, af.launch_pitch, psi)
        # The thrower's arm moves relative to the ground he stands on: the throw is a ground
        # velocity along the nose, and a headwind adds to the airspeed it gives (a throw into an
        # 8 m/s wind leaves the hand at 20 m/s through the air, not 4 m/s over the grass).
        x[I_PD] = self._ground_d - af.launch_height
        x[VEL_BODY] = (af.launch_speed, 0.0, 0.0)
        x[QUAT] = q
        x[RATES] = 0.0, 0.0, 0.0
        self.held = False
        self._state_changed()
        return True

    def swap_battery(self, charge: float = 1.0) -> bool:
        """The ground crew fits a pack with this charge (0..1] and holds the aircraft for its next
        throw. Returns False (and does nothing) unless it is resting intact on the ground."""
        if not (math.isfinite(charge) and 0.0 < charge <= 1.0):
            raise ValueError(f"battery charge {charge!r} must be within (0, 1]")
        if self.crashed or not self.aux.touching or self.groundspeed() > 1.0:
            return False
        self.x[I_CHARGE] = (1.0 - charge) * self.af.batt_C
        self.held = True
        self._state_changed()
        return True

    def start_in_trim(self, airspeed: float, altitude_agl: float = 100.0, heading_rad: float = 0.0,
                      climb: float = 0.0, turn_radius: float = math.inf):
        """Place the aircraft in steady trimmed flight (controls set to the trim) and return the trim.
        Trim is flight relative to the air: in a steady wind the aircraft starts moving with the air
        mass, so its airspeed is the trim's from the first step."""
        from .trim import TrimCondition, trim, trim_state
        cond = TrimCondition(airspeed, climb, turn_radius, self.home.alt_m + altitude_agl,
                             max(1e-6, 1.0 - self.x[I_CHARGE] / self.af.batt_C))
        result = trim(self.af, cond)
        if not result.feasible:
            raise ValueError(f"no trim at {airspeed} m/s: " + "; ".join(result.problems))
        z = result.unknowns
        x, inp = trim_state(self.af, cond, z)
        x[I_PD] = -altitude_agl
        if heading_rad:
            phi, theta, _ = quat_to_euler(*x[QUAT])
            x[QUAT] = euler_to_quat(phi, theta, heading_rad)
        wu, wv, ww = ned_to_body(quat_to_dcm(*x[QUAT]), *self.wind.steady_ned)
        x[I_U] += wu
        x[I_V] += wv
        x[I_W] += ww
        t = self.af.servo_travel
        self.set_controls(inp.surf1_cmd / t, inp.surf2_cmd / t, inp.throttle)
        self.held = False
        self.x = x
        self._state_changed()
        return result

    # --- stepping -----------------------------------------------------------------------------
    def _state_changed(self) -> None:
        """After the state is set from outside the integration: derived quantities and the held
        environment (battery voltage, air density) follow the new state at once."""
        self._aux = None
        a = self._evaluate()
        self._start = (a.battery_current, a.airspeed)
        self._env = self._environment()

    def _environment(self) -> tuple[float, float, float, float, float, float]:
        """(battery terminal voltage, wind N, E, D, air density, the ground's down) at the present
        state."""
        x = self.x
        _, _, rho = isa(self.home.alt_m - x[I_PD])
        start = self._start
        v_batt = terminal_voltage(self.af, x[I_CHARGE], start[0] if start else 0.0)
        wn, we, wd = self._wind_ned
        if self.terrain is not None:
            self._ground_d = self._ground_down()
        return v_batt, float(wn), float(we), float(wd), rho, self._ground_d

    def _ground_down(self) -> float:
        """The ground's NED down under the aircraft: minus the terrain's rise from home's."""
        x = self.x
        lat, lon, _ = ned_to_geodetic(self.home, x[I_PN], x[I_PE], 0.0)
        try:
            return float(self._terrain_home - self.terrain.height_amsl(lat, lon))
        except TerrainError as e:
            if self.terrain_note is None:  # off the tiles: the ground stays as it was last known
                self.terrain_note = f"t={self.time_s:.2f} s: {e}; the ground is held at its last height"
            return self._ground_d

    def _inputs(self, env=None) -> Inputs:
        return Inputs._make(self._input_fields(env or self._environment()))

    def _input_fields(self, env) -> tuple:
        """Inputs' fields as a plain tuple (what the compiled integrator takes)."""
        # An empty pack delivers nothing: the throttle has no effect.
        thr = self.throttle if env[0] > 0.0 else 0.0
        if self.motor_scale != 1.0:
            thr *= self.motor_scale
        return (self.surf1_cmd, self.surf2_cmd, thr, *env)  # floats: set_controls makes them so

    def _evaluate(self) -> Aux:
        return derivative(self.model, self._state_tuple(), self._inputs())[1]

    @property
    def aux(self) -> Aux:
        if self._aux is None:
            self._aux = self._evaluate()
        return self._aux

    def step(self) -> None:
        """One physics step of dt."""
        self.advance_steps(1)

    def advance(self, duration_s: float) -> None:
        """Step the physics for duration_s (rounded to whole physics steps)."""
        self.advance_steps(max(0, round(duration_s / self.dt)))

    def advance_steps(self, n: int) -> None:
        while n > 0:
            phase = self.steps % self.wind_steps
            if phase == 0:
                self._update_wind()
            n -= self._integrate(min(n, self.wind_steps - phase))

    def _update_wind(self) -> None:
        x = self.x
        # Held, the aircraft points nowhere in particular; the air still moves (sensors see it).
        psi = 0.0 if self.held else yaw_of(x[I_Q0], x[I_Q1], x[I_Q2], x[I_Q3])
        # (the turbulence's height is above the ground: x - 0.0 is x on level ground at home)
        self._wind_ned = self.wind.step(self.steps * self.dt, self.wind_steps * self.dt, -(x[I_PD] - self._ground_d),
                                        self._start[1], psi)
        self._aux = None
        self._env = self._environment()

    def _integrate(self, n: int) -> int:
        """Up to n physics steps with the held inputs; returns how many were taken."""
        if self.crashed or self.held:
            self.steps += n
            return n
        x, self._start, aux, done, touching = integrate(
            self.model, self._state_tuple(), self._input_fields(self._env), self.dt, n)
        self._aux = Aux._make(aux)
        self.x = list(x)
        self._kernel_x = x
        self.steps += done
        if touching:
            self._check_crash()
        return done

    def _state_tuple(self) -> tuple:
        """The state as the kernels take it: floats in a tuple. Usually the very numbers the last
        integration returned (anyone may have set a slot since: then each is made a float)."""
        x = tuple(self.x)
        return x if x == self._kernel_x else tuple(map(float, x))  # == is one C loop; map(float) costs 4x that

    def _check_crash(self) -> None:
        x = self.x
        q = x[QUAT]
        _, _, sink = body_to_ned(quat_to_dcm(*q), *x[VEL_BODY])
        roll, pitch, _ = quat_to_euler(*q)
        reason = crash_reason(self.af, sink, roll, pitch)
        if reason is not None:
            self.crashed = True
            self.crash_reason = f"t={self.time_s:.2f} s: {reason}"
            for i in (I_U, I_V, I_W, I_P, I_Q, I_R, I_OMEGA, I_SURF1_RATE, I_SURF2_RATE):
                x[i] = 0.0
            self._state_changed()

    # --- outputs ------------------------------------------------------------------------------
    def groundspeed(self) -> float:
        x = self.x
        return math.sqrt(x[I_U] ** 2 + x[I_V] ** 2 + x[I_W] ** 2)

    def truth(self) -> Truth:
        x, aux = self.x, self.aux
        q = tuple(x[QUAT])
        r = quat_to_dcm(*q)
        pos, vel_body = tuple(x[POS]), tuple(x[VEL_BODY])
        lat, lon, alt = ned_to_geodetic(self.home, *pos)
        v_batt = terminal_voltage(self.af, x[I_CHARGE], aux.battery_current)
        return Truth(
            self.time_s, pos, lat, lon, alt, body_to_ned(r, *vel_body), vel_body, q, quat_to_euler(*q),
            tuple(x[RATES]), aux.specific_force, aux.airspeed, aux.alpha, aux.beta, self._wind_ned,
            aux.elevator, aux.aileron, self.throttle, x[I_OMEGA], aux.thrust, v_batt, aux.battery_current,
            x[I_CHARGE], max(0.0, 1.0 - x[I_CHARGE] / self.af.batt_C), aux.touching, self.crashed,
            self.crash_reason, self._env[4], r)

    def sample_sensors(self, truth: Truth | None = None) -> SensorReadings:
        """The sensors at the present state; `truth`, when the caller already has it for this
        state, saves computing the kinematics twice."""
        x, aux = self.x, self.aux
        if truth is None:
            r = quat_to_dcm(*x[QUAT])
            vel_ned = body_to_ned(r, *x[VEL_BODY])
        else:
            r, vel_ned = truth.dcm, truth.vel_ned
        return self.sensors.sample(self.time_s, tuple(x[POS]), vel_ned, r, tuple(x[RATES]),
                                   aux.specific_force, aux.u_rel)
