"""The autopilot process: asyncio driver around the pure cores.

HIL link: a UDP server (`--sim udpin:...`) the simulator sends its frames to; every new state runs
one autopilot step on simulator time and answers with HIL_ACTUATOR_CONTROLS. Ground stations:
any number of `--gcs` URLs; udpin and tcpin serve several clients, each with its own session.
Wall time (time.monotonic) drives only heartbeats, streams, transfer retries and link timeouts.
"""
from __future__ import annotations

import asyncio
import functools
import logging
import signal
import time
from collections import deque
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink.endpoints import TcpServer, UdpEndpoint
from uavlink.urls import Url

from .hil import HilLink
from .mission import PlanStore
from .params import Params
from .persistence import StoreError, load_params, load_plans, save_params, save_plans
from .services.gcs import GcsSession, VehicleHub
from .vehicle import Autopilot

log = logging.getLogger("uav-autopilot")
TICK_S = 0.02
UDP_CLIENT_EXPIRY_S = 30.0


class AutopilotProcess:
    def __init__(self, sim_url: Url, gcs_urls: list[Url], params_path: Path | None, plans_path: Path | None) -> None:
        self.params_path, self.plans_path = params_path, plans_path
        params, plans, problems = self._load()
        self.ap = Autopilot(params, plans)
        self.hub = VehicleHub(self.ap, time.monotonic(), on_param_set=self._save_params,
                              on_plans_changed=lambda kind: self._save_plans())
        for text in problems:
            self.hub.say(mavlink.MAV_SEVERITY_ERROR, text[:50])
            log.error(text)
        self.hil = HilLink(self.ap, int(params["SYSID_THISMAV"]))
        self.sim_url = sim_url
        self.gcs_urls = gcs_urls
        self.sessions: dict[tuple, tuple[GcsSession, object, object]] = {}  # key -> (session, endpoint, peer)
        self.endpoints: list = []
        self.last_hil_wall: float | None = None
        self.hil_frames = 0
        self.step_periods: deque[float] = deque(maxlen=5000)  # wall s between control steps

    # --- persistence ----------------------------------------------------------------------------
    def _load(self):
        problems = []
        params, plans = Params(), PlanStore()
        if self.params_path is not None:
            try:
                params, warnings = load_params(self.params_path)
                problems += warnings
            except StoreError as e:
                problems.append(f"{e}; starting on default parameters")
        if self.plans_path is not None:
            try:
                plans = load_plans(self.plans_path)
            except StoreError as e:
                problems.append(f"{e}; starting with no stored plans")
        return params, plans, problems

    def _save_params(self, name: str, value: float) -> None:
        if self.params_path is not None:
            save_params(self.params_path, self.ap.params)

    def _save_plans(self) -> None:
        if self.plans_path is not None:
            save_plans(self.plans_path, self.ap.plans)

    # --- links -----------------------------------------------------------------------------------
    def _on_hil(self, data: bytes, peer) -> None:
        if self.hil.receive(data):
            self.hil_frames += 1
            now = time.monotonic()
            if self.last_hil_wall is not None:
                self.step_periods.append(now - self.last_hil_wall)
            if not self.hub.sim_link_ok:
                self.hub.sim_link_ok = True
                self.hub.say(mavlink.MAV_SEVERITY_INFO, "Simulator link up")
            self.last_hil_wall = now
            t = self.hil._t()
            act = self.ap.step(t)
            self.hub.actuators = act
            self.hub.collect()
            self.hil_endpoint.send(self.hil.actuator_frame(act), peer)
            for session, ep, gcs_peer in list(self.sessions.values()):
                ep.send(session.stream(t), gcs_peer)

    def _session(self, key, endpoint, peer, now: float) -> GcsSession:
        entry = self.sessions.get(key)
        if entry is None:
            session = GcsSession(self.hub, now, name=str(key))
            self.sessions[key] = entry = (session, endpoint, peer)
            log.info("ground station connected: %s", key)
        return entry[0]

    def _on_gcs(self, endpoint, data: bytes, peer) -> None:
        now = time.monotonic()
        key = (str(endpoint.url), peer if endpoint.url.kind != "tcpin" else id(peer))
        session = self._session(key, endpoint, peer, now)
        endpoint.send(session.receive(data, now), peer)

    async def start(self) -> None:
        self.hil_endpoint = UdpEndpoint(self.sim_url, self._on_hil)
        await self.hil_endpoint.start()
        for url in self.gcs_urls:
            ep = UdpEndpoint(url) if url.kind in ("udpin", "udpout") else TcpServer(url)
            ep.on_data = functools.partial(self._on_gcs, ep)
            if url.kind == "tcpin":  # a TCP client gets heartbeats from the moment it connects
                ep.on_close = lambda peer, u=str(url): self.sessions.pop((u, id(peer)), None)
                ep.on_connect = lambda peer, e=ep, u=str(url): self._session((u, id(peer)), e, peer, time.monotonic())
            await ep.start()
            if url.kind == "udpout":  # a ground station listens there: talk to it from the start
                self._session((str(url), ep.default_peer), ep, ep.default_peer, time.monotonic())
            self.endpoints.append(ep)

    async def run(self, stop: asyncio.Event) -> None:
        await self.start()
        log.info("HIL link on %s; ground stations on %s", self.sim_url, ", ".join(map(str, self.gcs_urls)))
        while not stop.is_set():
            now = time.monotonic()
            self._watchdogs(now)
            for key, (session, ep, peer) in list(self.sessions.items()):
                ep.send(session.tick(now), peer)
                if (ep.url.kind == "udpin" and session.last_rx is not None
                        and now - session.last_rx > UDP_CLIENT_EXPIRY_S):
                    del self.sessions[key]
            try:
                await asyncio.wait_for(stop.wait(), TICK_S)
            except asyncio.TimeoutError:
                pass
        for ep in self.endpoints + [self.hil_endpoint]:
            ep.close()

    def _watchdogs(self, now: float) -> None:
        self.hub.check_gcs_failsafe(now)
        timeout = self.ap.params["FS_SIM_TIMEOUT"]
        if self.hub.sim_link_ok and self.last_hil_wall is not None and now - self.last_hil_wall > timeout:
            self.hub.sim_link_ok = False
            self.hub.say(mavlink.MAV_SEVERITY_CRITICAL, "Simulator link lost")


def loop_stats(periods) -> dict:
    """Control-loop period percentiles (ms) and this process's CPU time, for `uav-gcs bench`."""
    import os
    ordered = sorted(periods)
    pct = (lambda q: 1000.0 * ordered[min(len(ordered) - 1, int(q * len(ordered)))]) if ordered else (lambda q: None)
    t = os.times()
    return {"steps": len(ordered), "period_p50_ms": pct(0.5), "period_p99_ms": pct(0.99),
            "cpu_s": t.user + t.system}


def run(sim_url: Url, gcs_urls: list[Url], params_path, plans_path, stats_path=None) -> int:
    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        proc = AutopilotProcess(sim_url, gcs_urls, params_path, plans_path)
        await proc.run(stop)
        if stats_path is not None:
            import json
            Path(stats_path).write_text(json.dumps(loop_stats(proc.step_periods)))
    asyncio.run(main())
    return 0
