"""The simulator process: the flight model streaming HIL frames to the autopilot over UDP.

Real time (`--speedup N`): every exchange step the frames go out, the physics advances by one step
with the latest commands received, and the loop sleeps to the wall clock times N. Lockstep
(`--speedup max`): the simulator owns time and advances only when the autopilot has answered the
current frame (HIL_ACTUATOR_CONTROLS echoing its time_usec), resending the frame if the answer is
late, so the run goes exactly as fast as the two processes can exchange.
"""
from __future__ import annotations

import asyncio
import logging
import signal
import time

from uavlink.endpoints import UdpEndpoint
from uavlink.lifetime import watch_parent
from uavlink.urls import Url

from .hil import SimLink
from .simulator import Simulator

log = logging.getLogger("uav-sitl")
EXCHANGE_HZ = 50.0
COMMAND_TIMEOUT_S = 1.0   # real time: no commands for this long -> receiver failsafe (idle, neutral)
RESEND_S = 0.25           # lockstep: resend the frame if the autopilot has not answered
MAX_LAG_S = 0.25          # real time: further behind the wall clock than this (the process was
                          # stopped or starved), take up real time from now rather than race to catch up


class SimProcess:
    def __init__(self, sim: Simulator, autopilot: Url, speedup: float | None) -> None:
        self.sim = sim
        self.link = SimLink()
        self.endpoint = UdpEndpoint(autopilot, self._on_data)
        self.speedup = speedup  # None: lockstep
        self.steps_per_exchange = max(1, round(1.0 / (EXCHANGE_HZ * sim.dt)))
        self.exchange_dt = self.steps_per_exchange * sim.dt
        self._answered = asyncio.Event()
        self._frame_usec = -1
        self._last_cmd_wall: float | None = None
        self._failsafe = False

    def _on_data(self, data: bytes, peer) -> None:
        for cmd in self.link.receive(data):
            self._last_cmd_wall = time.monotonic()
            if self._failsafe:
                self._failsafe = False
                log.warning("autopilot commands resumed")
            if self.speedup is None:
                if cmd.time_usec == self._frame_usec:
                    cmd.apply(self.sim)
                    self._answered.set()
            else:
                cmd.apply(self.sim)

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
        log.info("streaming HIL to %s, %s", self.endpoint.url,
                 "lockstep" if self.speedup is None else f"{self.speedup:g}x real time")
        t_wall0 = time.monotonic()
        t_sim0 = self.sim.time_s
        while not stop.is_set():
            if duration_s is not None and self.sim.time_s >= duration_s:
                break
            frames = self._frames()
            if self.speedup is None:
                self._answered.clear()
                while not stop.is_set():
                    self.endpoint.send(frames)
                    try:
                        await asyncio.wait_for(self._answered.wait(), RESEND_S)
                        break
                    except asyncio.TimeoutError:
                        continue
                self.sim.advance(self.exchange_dt)
            else:
                self.endpoint.send(frames)
                self._receiver_failsafe(time.monotonic())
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
        self.endpoint.close()


def run(sim: Simulator, autopilot: Url, speedup: float | None, duration_s: float | None = None) -> int:
    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        watcher = watch_parent(stop)  # noqa: F841 - kept: a task nobody holds may be collected
        await SimProcess(sim, autopilot, speedup).run(stop, duration_s)
    asyncio.run(main())
    return 0
