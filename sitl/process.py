"""The simulator process: the flight model streaming HIL frames to the autopilot over UDP.

Real time (`--speedup N`): every exchange step the frames go out, the physics advances by one step
with the latest commands received, and the loop sleeps to the wall clock times N. Lockstep
(`--speedup max`): the simulator owns time and advances only when the autopilot has answered the
current frame (HIL_ACTUATOR_CONTROLS echoing its time_usec), resending the frame if the answer is
late, so the run goes exactly as fast as the two processes can exchange: the answer's arrival
advances the physics and sends the next frame, in the one callback.

In a fleet with one clock (`--clock URL`, uavlink/clock.py) each step waits besides for the
clock's leave to advance to the next frame's time: in lockstep after the answer, in real time in
place of the simulator's own sleep (the clock paces the fleet).
"""
from __future__ import annotations

import asyncio
import logging
import signal
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink import clock as fleet_clock
from uavlink.endpoints import UdpEndpoint
from uavlink.lifetime import watch_parent
from uavlink.urls import Url

from .hil import SimLink, SimParamSet
from .simulator import Simulator

log = logging.getLogger("uav-sitl")
EXCHANGE_HZ = 50.0
COMMAND_TIMEOUT_S = 1.0   # real time: no commands for this long -> receiver failsafe (idle, neutral)
RESEND_S = 0.25           # lockstep: resend the frame if the autopilot has not answered
FIRST_RESEND_S = 0.05     # ... until its first answer: an autopilot still starting takes up the
                          # exchange at most this long after it binds the port (each start-up waits)
MAX_LAG_S = 0.25          # real time: further behind the wall clock than this (the process was
                          # stopped or starved), take up real time from now rather than race to catch up


class SimProcess:
    def __init__(self, sim: Simulator, autopilot: Url, speedup: float | None, clock: Url | None = None) -> None:
        self.sim = sim
        self.link = SimLink()
        self.endpoint = UdpEndpoint(autopilot, self._on_data)
        self.speedup = speedup  # None: lockstep
        # the fleet's clock: what it has granted (us), what this simulator waits for (None: nothing)
        self.clock = None if clock is None else UdpEndpoint(clock, self._on_clock)
        self._clock_mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=mavlink.MAV_COMP_ID_USER1)
        self._clock_rx = mavlink.MAVLink(None)
        self._granted = -1
        self._waiting_for: int | None = None
        self._granted_event = asyncio.Event()
        self.steps_per_exchange = max(1, round(1.0 / (EXCHANGE_HZ * sim.dt)))
        self.exchange_dt = self.steps_per_exchange * sim.dt
        self._stop: asyncio.Event | None = None
        self._duration_s: float | None = None
        self._out = b""    # lockstep: the frame waiting for its answer
        self._sent = 0     # lockstep: frames sent (resends not counted)
        self._frame_usec = -1
        self._answered = False  # lockstep: an answer has come (the autopilot is up)
        self._last_cmd_wall: float | None = None
        self._failsafe = False

    def _on_data(self, data: bytes, peer) -> None:
        for cmd in self.link.receive(data):
            if isinstance(cmd, SimParamSet):  # a SIM_ parameter: it acts from the next step
                cmd.apply(self.sim)
                continue
            self._last_cmd_wall = time.monotonic()
            if self._failsafe:
                self._failsafe = False
                log.warning("autopilot commands resumed")
            if self.speedup is None:
                if cmd.time_usec == self._frame_usec and self._waiting_for is None:  # the answer: step on
                    self._answered = True
                    cmd.apply(self.sim)
                    if self._may_advance():
                        self._step_and_send()
            else:
                cmd.apply(self.sim)

    def _next_usec(self) -> int:
        return int(round((self.sim.time_s + self.exchange_dt) * 1e6))

    def _may_advance(self) -> bool:
        """True without a clock, or when it has granted the next frame's time; else ask it."""
        if self.clock is None:
            return True
        want = self._next_usec()
        if want <= self._granted:
            return True
        self._waiting_for = want
        self._granted_event.clear()
        self.clock.send(fleet_clock.request(self._clock_mav, want))
        return False

    def _on_clock(self, data: bytes, peer) -> None:
        for granted, _ in fleet_clock.decode(self._clock_rx, data):
            self._granted = max(self._granted, granted)
        if self._waiting_for is not None and self._waiting_for <= self._granted:
            self._waiting_for = None
            self._granted_event.set()
            if self.speedup is None:
                self._step_and_send()

    def _step_and_send(self) -> None:
        self.sim.advance(self.exchange_dt)
        self._send_next()

    def _frames(self) -> bytes:
        truth = self.sim.truth()
        self._frame_usec = int(round(truth.time_s * 1e6))
        return self.link.frames(truth, self.sim.sample_sensors(truth))

    def _receiver_failsafe(self, now: float) -> None:
        if self._last_cmd_wall is not None and now - self._last_cmd_wall > COMMAND_TIMEOUT_S and not self._failsafe:
            self._failsafe = True
            self.sim.set_controls(0.0, 0.0, 0.0)
            log.warning("no autopilot commands for %.1f s: motor off, surfaces neutral", COMMAND_TIMEOUT_S)

    async def run(self, stop: asyncio.Event, duration_s: float | None = None) -> None:
        await self.endpoint.start()
        if self.clock is not None:
            await self.clock.start()
        log.info("streaming HIL to %s, %s", self.endpoint.url,
                 "lockstep" if self.speedup is None else f"{self.speedup:g}x real time")
        self._stop, self._duration_s = stop, duration_s
        if self.speedup is None:
            await self._lockstep(stop)
        else:
            await self._real_time(stop, duration_s)
        self.endpoint.close()
        if self.clock is not None:
            self.clock.send(fleet_clock.leave(self._clock_mav))   # the others need not wait for this one
            self.clock.close()

    def _finished(self) -> bool:
        return self._stop.is_set() or (self._duration_s is not None and self.sim.time_s >= self._duration_s)

    def _send_next(self) -> None:
        """Lockstep: the next frame goes out from the callback that received the last answer, so
        an exchange costs two datagrams and no event-loop round trip of its own."""
        if self._finished():
            self._stop.set()
            return
        self._out = self._frames()
        self._sent += 1
        self.endpoint.send(self._out)

    async def _lockstep(self, stop: asyncio.Event) -> None:
        self._sent = 0
        self._send_next()
        while not stop.is_set():  # resend a frame whose answer is late (lost, or nobody listens yet)
            sent = self._sent
            try:
                await asyncio.wait_for(stop.wait(), RESEND_S if self._answered else FIRST_RESEND_S)
            except asyncio.TimeoutError:
                if self._waiting_for is not None:   # the clock's grant is late: ask again
                    self.clock.send(fleet_clock.request(self._clock_mav, self._waiting_for))
                elif self._sent == sent and not self._finished():
                    self.endpoint.send(self._out)

    async def _real_time(self, stop: asyncio.Event, duration_s: float | None) -> None:
        t_wall0 = time.monotonic()
        t_sim0 = self.sim.time_s
        while not stop.is_set():
            if duration_s is not None and self.sim.time_s >= duration_s:
                break
            self.endpoint.send(self._frames())
            self._receiver_failsafe(time.monotonic())
            if self.clock is not None:   # the clock paces the fleet: wait for its leave
                while not self._may_advance() and not stop.is_set():
                    try:
                        await asyncio.wait_for(self._granted_event.wait(), fleet_clock.RESEND_S)
                    except asyncio.TimeoutError:
                        self._waiting_for = None   # asked again next time round
                self.sim.advance(self.exchange_dt)
                continue
            self.sim.advance(self.exchange_dt)
            due = t_wall0 + (self.sim.time_s - t_sim0) / self.speedup
            delay = due - time.monotonic()
            if delay < -MAX_LAG_S:
                log.warning("%.1f s behind real time: resuming from now", -delay)
                t_wall0, t_sim0 = time.monotonic(), self.sim.time_s
                await asyncio.sleep(0)
            elif delay > 0:
                try:
                    await asyncio.wait_for(stop.wait(), delay)
                except asyncio.TimeoutError:
                    pass
            else:
                await asyncio.sleep(0)  # let datagrams in even when behind schedule


def run(sim: Simulator, autopilot: Url, speedup: float | None, duration_s: float | None = None,
        clock: Url | None = None) -> int:
    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        watcher = watch_parent(stop)  # noqa: F841 - kept: a task nobody holds may be collected
        await SimProcess(sim, autopilot, speedup, clock).run(stop, duration_s)
    asyncio.run(main())
    return 0
