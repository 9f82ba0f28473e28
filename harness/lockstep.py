"""In-process lockstep: the simulator core and the autopilot core exchanging real MAVLink bytes.

The same frames the two processes send over UDP, encoded and decoded by pymavlink, passed by
function call: a mission flies as fast as the machine allows, with no sockets and no clock.
"""
from __future__ import annotations

from dataclasses import dataclass

from autopilot.estimation import Estimator
from autopilot.hil import HilLink
from autopilot.vehicle import Autopilot
from sitl.hil import SimLink
from sitl.simulator import Simulator


@dataclass
class Sample:
    """One exchange step, for metrics and plots."""
    t: float
    pos: tuple[float, float, float]
    airspeed: float
    alt_target: float
    airspeed_target: float
    xtrack: float
    mode: int
    armed: bool
    current: int
    battery_remaining: float
    on_ground: bool
    battery_voltage: float = 0.0
    battery_current: float = 0.0


class Lockstep:
    def __init__(self, sim: Simulator, autopilot: Autopilot, exchange_hz: float = 50.0,
                 estimator: Estimator | None = None, log_dir=None) -> None:
        """`estimator`: what the autopilot makes of the frames (autopilot.estimation; by default
        the one AHRS_EKF_TYPE names, the EKF). `log_dir`: write the onboard logs (DataFlash .BIN, one per armed
        flight) there, as the autopilot process does in its state directory; by default none."""
        self.sim = sim
        self.ap = autopilot
        self.sim_link = SimLink()
        self.ap_link = HilLink(autopilot, estimator=estimator)
        steps = round(1.0 / (exchange_hz * sim.dt))
        if steps < 1:
            raise ValueError(f"exchange rate {exchange_hz} Hz is faster than the physics")
        self.exchange_dt = steps * sim.dt
        self.log: list[Sample] = []
        self.record = True
        self.flight_log = None
        if log_dir is not None:
            from autopilot.flight_log import FlightLogger
            from autopilot.log_store import LogStore
            self.flight_log = FlightLogger(autopilot, LogStore(log_dir))

    def step(self) -> None:
        sim, ap = self.sim, self.ap
        truth = sim.truth()
        frames = self.sim_link.frames(truth, sim.sample_sensors(truth))
        if self.ap_link.receive(frames):
            act = ap.step(truth.time_s)
            if self.flight_log is not None:
                self.flight_log.step(truth.time_s, act, self.ap_link.last_sensor, self.ap_link.last_state)
            for cmd in self.sim_link.receive(self.ap_link.actuator_frame(act)):
                cmd.apply(sim)
        if self.record:
            tel = ap.telemetry
            self.log.append(Sample(truth.time_s, truth.pos_ned, truth.airspeed, tel.target_altitude,
                                   tel.target_airspeed, tel.xtrack_error, ap.mode, ap.armed, ap.mission_current,
                                   truth.battery_remaining, truth.on_ground, truth.battery_voltage,
                                   truth.battery_current))
        sim.advance(self.exchange_dt)

    def run(self, seconds: float, until=None) -> None:
        n = round(seconds / self.exchange_dt)
        for _ in range(n):
            self.step()
            if until is not None and until(self):
                return
