"""The autopilot process: asyncio driver around the pure cores.

HIL link: a UDP server (`--sim udpin:...`) the simulator sends its frames to; every new state runs
one autopilot step on simulator time and answers with HIL_ACTUATOR_CONTROLS. Ground stations:
any number of `--gcs` URLs; udpin and tcpin serve several clients, each with its own session.
Wall time (time.monotonic) drives only heartbeats, streams, transfer retries and link timeouts.

Edges that hostile traffic reaches: the HIL port listens to one simulator (the first peer whose
frames parse; another is heard only once that one has been silent past FS_SIM_TIMEOUT); every
ground-station datagram goes through its session, whose count is capped per endpoint
(MAX_UDP_SESSIONS, idle ones expire); file paths come from the command line only.

Each datagram meets one catch-all: a ground station's in its session's receive (which drops and
counts what it cannot act on), the simulator's in `_on_hil_datagram`. Both land in
`internal_errors`, logged with their traceback the first few times.
"""
from __future__ import annotations

import asyncio
import functools
import logging
import os
import signal
import time
from collections import Counter, deque
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uavlink.endpoints import TcpServer, UdpEndpoint
from uavlink.lifetime import watch_parent
from uavlink.urls import Url

from .control.stability import warm_up as warm_up_control
from .estimation.ekf.kernels import warm_up
from .flight_log import FlightLogger
from .hil import HilLink
from .log_store import LogStore
from .mission import PlanStore
from .params import Params
from .persistence import (StoreError, load_params, load_plans, load_signing_key, load_signing_state, save_params,
                          save_plans, save_signing_key, save_signing_state)
from .services.gcs import GcsSession, VehicleHub
from .services.signing import Signing
from .vehicle import Autopilot

log = logging.getLogger("uav-autopilot")
TICK_S = 0.02
UDP_CLIENT_EXPIRY_S = 30.0   # a UDP ground station silent this long (or never heard) is forgotten
MAX_UDP_SESSIONS = 32        # per udpin endpoint; beyond it the longest-silent one is dropped
DEADLINE_FACTOR = 2.0        # a control period over this many times the median is a missed deadline
SIGNING_SAVE_S = 10.0        # the replay table is saved this often (when it changed) and at shutdown
LOGGED_INTERNAL_ERRORS = 10  # tracebacks beyond these are only counted: a flood must not fill the log


class AutopilotProcess:
    def __init__(self, sim_url: Url, gcs_urls: list[Url], params_path: Path | None, plans_path: Path | None,
                 key_path: Path | None = None, key_fixed: bool = False,
                 signing_state_path: Path | None = None, log_dir: Path | None = None, terrain=None) -> None:
        """`key_path`: the signing key file; `key_fixed`: it was given as --signing-key (it must be
        good, and MAVLink cannot change it); otherwise it is where SETUP_SIGNING keeps a key.
        `signing_state_path`: where the signing timestamp and replay table outlive a restart.
        `log_dir`: where each armed flight's onboard log (DataFlash .BIN) is written and served
        from (None: no onboard logs). `terrain`: the terrain data (uavmath.terrain), None for none."""
        self.params_path, self.plans_path, self.key_path = params_path, plans_path, key_path
        params, plans, problems = self._load()
        key, key_problem = self._load_key(key_fixed)
        self.ap = Autopilot(params, plans, terrain)
        now = time.monotonic()
        self.signing = Signing(key, time.time(), now, fixed=key_fixed or key_problem is not None)
        self.signing_state_path = signing_state_path
        self._signing_saved = self._restore_signing()
        self._next_signing_save = now + SIGNING_SAVE_S
        self.hub = VehicleHub(self.ap, now, on_param_set=self._save_params,
                              on_plans_changed=lambda kind: self._save_plans(), signing=self.signing,
                              on_signing_key=self._save_key, on_input_dropped=self._gcs_input_dropped,
                              logs=LogStore(log_dir) if log_dir is not None else None)
        self.flight_log = FlightLogger(self.ap, self.hub.logs) if log_dir is not None else None
        for short, text in problems + ([key_problem] if key_problem else []):
            self.hub.problem_at_boot(mavlink.MAV_SEVERITY_ERROR, short)
            log.error(text)
        self.hil = HilLink(self.ap, int(params["SYSID_THISMAV"]))
        self.sim_url = sim_url
        self.gcs_urls = gcs_urls
        self.sessions: dict[tuple, tuple[GcsSession, object, object]] = {}  # key -> (session, endpoint, peer)
        self.endpoints: list = []
        # Each --gcs endpoint's place in the list: its sessions' SRn_ stream rates (an endpoint
        # this process did not open, a test's, counts as link 0).
        self.link_numbers: dict[int, int] = {}
        self.last_hil_wall: float | None = None
        self.hil_frames = 0
        self.hil_peer = None          # the simulator's address, once its frames parse
        self.hil_foreign = 0          # datagrams on the HIL port from anyone else, dropped
        self.hil_caught_up = 0        # frames estimated from but not flown: queued behind a newer one
        self.sessions_dropped = 0
        self.internal_errors = 0
        self.gcs_datagrams = self.gcs_frames = self.gcs_bad_frames = 0  # (TCP: reads, not datagrams)
        self.gcs_dropped: Counter[str] = Counter()  # messages whose handling raised, by type
        self.step_periods: deque[float] = deque(maxlen=5000)  # wall s between control steps
        self.steps = 0
        self.missed_deadlines = 0     # see DEADLINE_FACTOR, against the median of the last periods
        self._median_period: float | None = None

    # --- persistence ----------------------------------------------------------------------------
    def _load(self):
        """Parameters and plans; a file that cannot be used is refused whole and the vehicle
        starts on defaults. Problems as (STATUSTEXT of at most 50 characters, full log line)."""
        problems = []
        params, plans = Params(), PlanStore()
        if self.params_path is not None:
            try:
                params, warnings = load_params(self.params_path)
                problems += [(f"{self.params_path.name}: duplicate name"[:50], w) for w in warnings]
            except StoreError as e:
                problems.append((f"{self.params_path.name} refused: default params"[:50],
                                 f"{e}; starting on default parameters"))
        if self.plans_path is not None:
            try:
                plans = load_plans(self.plans_path)
            except StoreError as e:
                problems.append((f"{self.plans_path.name} refused: no plans"[:50],
                                 f"{e}; starting with no stored plans"))
        return params, plans, problems

    def _load_key(self, fixed: bool):
        """The signing key. One given with --signing-key that cannot be read is fatal (raised);
        a stored one that cannot be read leaves signing on with a key nobody has, so nothing can
        write until the file is fixed: failing open would let anyone in."""
        if self.key_path is None:
            return None, None
        try:
            key = load_signing_key(self.key_path)
        except StoreError:
            if fixed:
                raise
            problem = (f"{self.key_path.name} refused: writes locked"[:50],
                       f"{self.key_path}: signing key unusable; every write refused until it is fixed")
            return os.urandom(32), problem
        if fixed and key is None:
            raise StoreError(f"{self.key_path}: no such signing key file")
        if key is not None and os.stat(self.key_path).st_mode & 0o077:
            log.warning("%s: the signing key is readable by others (chmod 600)", self.key_path)
        return key, None

    def _restore_signing(self) -> dict | None:
        """The saved replay table, taken up when it was saved under the key in use."""
        path = self.signing_state_path
        if path is None or not self.signing.enabled:
            return None
        try:
            snap = load_signing_state(path)
        except StoreError as e:
            log.warning("%s; replays from before the restart are judged by the clock alone", e)
            return None
        if snap is None:
            return None
        why = self.signing.restore(snap, str(path))
        if why is not None:
            log.warning("%s", why)
            return None
        return snap

    def _save_signing(self) -> None:
        if self.signing_state_path is None or not self.signing.enabled:
            return
        snap = self.signing.snapshot()
        if snap != self._signing_saved:
            try:
                save_signing_state(self.signing_state_path, snap)
                self._signing_saved = snap
            except OSError as e:
                log.warning("%s: cannot save the signing state: %s", self.signing_state_path, e)

    def _save_key(self, key: bytes | None) -> None:
        if self.key_path is None:
            raise OSError("no place to keep a signing key")
        save_signing_key(self.key_path, key)
        log.warning("signing %s by SETUP_SIGNING (%s)", "key set" if key else "turned off", self.key_path)

    def _save_params(self, name: str, value: float) -> None:
        if self.params_path is not None:
            save_params(self.params_path, self.ap.params)

    def _save_plans(self) -> None:
        if self.plans_path is not None:
            save_plans(self.plans_path, self.ap.plans)

    # --- links -----------------------------------------------------------------------------------
    def _on_hil(self, data: bytes, peer) -> None:
        if self.hil_peer is not None and peer != self.hil_peer:
            self.hil_foreign += 1  # one simulator: the rest of the world cannot fly the aircraft
            return
        # A real-time simulator streams on while this process is busy (its start-up, a loaded
        # machine): the frames queued behind this one are estimated from (every IMU sample, every
        # fix, what the simulator says) but flown, answered and streamed only at the newest, so
        # the autopilot never flies seconds behind the aircraft. In lockstep nothing queues.
        newer = self.hil_endpoint.drain()
        if newer:
            frames = [data] + [d for d, p in newer if p == peer]
            self.hil_foreign += len(newer) + 1 - len(frames)
            for frame in frames[:-1]:
                if self.hil.receive(frame):
                    self.hil_caught_up += 1
            data = frames[-1]
        if self.hil.receive(data, defer_dcm=True):
            self.hil_peer = peer
            self.hil_frames += 1
            now = time.monotonic()
            if self.last_hil_wall is not None:
                self._period(now - self.last_hil_wall)
            if not self.hub.sim_link_ok:
                self.hub.sim_link_ok = True
                gap = "" if self.last_hil_wall is None else f" after {now - self.last_hil_wall:.1f} s"
                self.hub.say(mavlink.MAV_SEVERITY_INFO, f"Simulator link up{gap}")
            if self.hil.restarted:
                self.hub.say(mavlink.MAV_SEVERITY_WARNING, "Simulator restarted: its time starts again")
                log.warning("the simulator restarted (its time went back): the autopilot's clock runs on")
            self.last_hil_wall = now
            t = self.hil._t()
            act = self.ap.step(t)
            # The answer first: in lockstep the simulator steps its physics while this process
            # logs and streams to the ground stations, each on its own core.
            self.hil_endpoint.send(self.hil.actuator_frame(act), peer)
            self.hil.update_dcm()   # AHRS2's estimator: the flight does not wait for it
            if self.flight_log is not None:  # buffered: a file write only every CHUNK_BYTES
                self.flight_log.step(t, act, self.hil.last_sensor, self.hil.last_state)
            self.hub.actuators = act
            self.hub.take_hil(self.hil.last_state, self.hil.last_sensor)  # SIMSTATE; RAW_IMU, SCALED_PRESSURE, VIBRATION
            self.hub.collect()
            for session, ep, gcs_peer in list(self.sessions.values()):
                ep.send(session.stream(t), gcs_peer)
        elif self.hil.repeated and peer == self.hil_peer:
            self.hil_endpoint.send(self.hil.last_answer, peer)

    def _on_hil_datagram(self, data: bytes, peer) -> None:
        """The HIL link's edge: a bug in the step it drives (flight logic, telemetry packed for the
        ground stations) drops this datagram; the next one steps again."""
        try:
            self._on_hil(data, peer)
        except Exception as e:
            self._internal_error("handling a HIL datagram", e)

    def _gcs_input_dropped(self, kind: str, error: Exception) -> None:
        self.gcs_dropped[kind] += 1
        self._internal_error(f"handling a {kind} from a ground station", error)

    def _internal_error(self, where: str, error: Exception) -> None:
        self.internal_errors += 1
        if self.internal_errors <= LOGGED_INTERNAL_ERRORS:
            log.error("internal error %s (dropped)", where, exc_info=error)

    def _period(self, period: float) -> None:
        self.steps += 1
        self.step_periods.append(period)
        if self.steps % 500 == 0 or self._median_period is None:
            ordered = sorted(self.step_periods)
            self._median_period = ordered[len(ordered) // 2]
        if period > DEADLINE_FACTOR * self._median_period:
            self.missed_deadlines += 1

    def _session(self, key, endpoint, peer, now: float) -> GcsSession:
        entry = self.sessions.get(key)
        if entry is None:
            if endpoint.url.kind == "udpin":
                self._make_room(str(endpoint.url))
            session = GcsSession(self.hub, now, name=str(key), datagram=endpoint.url.kind != "tcpin",
                                 link=self.link_numbers.get(id(endpoint), 0))
            self.sessions[key] = entry = (session, endpoint, peer)
            log.info("ground station connected: %s", key)
        return entry[0]

    def _make_room(self, url: str) -> None:
        mine = [(s.last_rx if s.last_rx is not None else s.created, k)
                for k, (s, ep, _) in self.sessions.items() if k[0] == url]
        if len(mine) >= MAX_UDP_SESSIONS:
            del self.sessions[min(mine)[1]]
            self.sessions_dropped += 1

    def _on_gcs(self, endpoint, data: bytes, peer) -> None:
        now = time.monotonic()
        key = (str(endpoint.url), peer if endpoint.url.kind != "tcpin" else id(peer))
        session = self._session(key, endpoint, peer, now)
        refused, bad, ok = session.refused, session.bad_frames, session.received
        endpoint.send(session.receive(data, now), peer)
        self.gcs_datagrams += 1
        self.gcs_bad_frames += session.bad_frames - bad
        self.gcs_frames += session.received - ok
        if refused == 0 and session.refused:
            log.warning("%s: unsigned or wrongly signed frames refused (signing is on)", key)

    async def start(self) -> None:
        warm_up()   # the EKF's compiled kernels loaded now, not at the first frame a streaming simulator sends
        warm_up_control()   # and the stability controller's
        self.hil_endpoint = UdpEndpoint(self.sim_url, self._on_hil_datagram)
        await self.hil_endpoint.start()
        for link, url in enumerate(self.gcs_urls):
            ep = UdpEndpoint(url) if url.kind in ("udpin", "udpout") else TcpServer(url)
            self.link_numbers[id(ep)] = link  # before any datagram can arrive on it
            ep.on_data = functools.partial(self._on_gcs, ep)
            if url.kind == "tcpin":  # a TCP client gets heartbeats from the moment it connects
                ep.on_close = lambda peer, u=str(url): self.sessions.pop((u, id(peer)), None)
                ep.on_connect = lambda peer, e=ep, u=str(url): self._session((u, id(peer)), e, peer, time.monotonic())
            await ep.start()
            self.endpoints.append(ep)
            if url.kind == "udpout":  # a ground station listens there: talk to it from the start
                self._session((str(url), ep.default_peer), ep, ep.default_peer, time.monotonic())

    async def run(self, stop: asyncio.Event) -> None:
        await self.start()
        log.info("HIL link on %s; ground stations on %s", self.sim_url, ", ".join(map(str, self.gcs_urls)))
        while not stop.is_set():
            now = time.monotonic()
            self._watchdogs(now)
            for key, (session, ep, peer) in list(self.sessions.items()):
                ep.send(session.tick(now), peer)
                last = session.last_rx if session.last_rx is not None else session.created
                if ep.url.kind == "udpin" and now - last > UDP_CLIENT_EXPIRY_S:
                    del self.sessions[key]
            try:
                await asyncio.wait_for(stop.wait(), TICK_S)
            except asyncio.TimeoutError:
                pass
        for ep in self.endpoints + [self.hil_endpoint]:
            ep.close()
        if self.flight_log is not None:
            self.flight_log.close()  # stopped while armed: the log as far as it went
        flush = getattr(self.ap.terrain, "flush", None)
        if flush is not None:
            flush(most=len(self.ap.terrain.blocks))   # terrain not yet on disk: kept for the next run
        self._save_signing()

    def _watchdogs(self, now: float) -> None:
        self.hub.check_gcs_failsafe(now)
        self.signing.advance(now)
        if now >= self._next_signing_save:
            self._next_signing_save = now + SIGNING_SAVE_S
            self._save_signing()
        timeout = self.ap.params["FS_SIM_TIMEOUT"]
        if self.hub.sim_link_ok and self.last_hil_wall is not None and now - self.last_hil_wall > timeout:
            self.hub.sim_link_ok = False
            self.hil_peer = None  # a simulator restarted on another port may take over
            self.hil.new_timeline()  # ... with its time starting again
            self.hub.say(mavlink.MAV_SEVERITY_CRITICAL, "Simulator link lost")
            log.warning("no HIL frames for %.1f s: simulator link lost", timeout)

    def stats(self) -> dict:
        """For --stats: loop timing, missed deadlines, dropped input, signing counters.
        hil_frames_caught_up: frames estimated from, not flown (queued behind a newer one);
        gcs_bad_frames: frames that did not parse; gcs_dropped_messages: decoded messages whose
        handling raised, by type (each also in internal_errors)."""
        out = loop_stats(self.step_periods)
        sessions = [s for s, _, _ in self.sessions.values()]
        out.update(steps=self.steps, missed_deadlines=self.missed_deadlines,
                   deadline_factor=DEADLINE_FACTOR, hil_bad_frames=self.hil.bad_frames,
                   hil_repeats=self.hil.repeats, hil_restarts=self.hil.restarts,
                   hil_foreign_datagrams=self.hil_foreign, hil_frames_caught_up=self.hil_caught_up, sessions=len(sessions),
                   sessions_dropped=self.sessions_dropped, internal_errors=self.internal_errors,
                   gcs_datagrams=self.gcs_datagrams, gcs_frames=self.gcs_frames,
                   gcs_bad_frames=self.gcs_bad_frames, gcs_dropped_messages=dict(self.gcs_dropped),
                   gcs_handler_errors_open_sessions=sum(s.handler_errors for s in sessions),
                   signing=self.signing.summary())
        return out


def loop_stats(periods) -> dict:
    """Control-loop period percentiles (ms, of the last periods kept) and this process's CPU time."""
    ordered = sorted(periods)
    pct = (lambda q: 1000.0 * ordered[min(len(ordered) - 1, int(q * len(ordered)))]) if ordered else (lambda q: None)
    t = os.times()
    return {"steps": len(ordered), "period_p50_ms": pct(0.5), "period_p99_ms": pct(0.99),
            "period_max_ms": pct(1.0), "cpu_s": t.user + t.system}


def run(sim_url: Url, gcs_urls: list[Url], params_path, plans_path, stats_path=None,
        key_path=None, key_fixed: bool = False, signing_state_path=None, log_dir=None, terrain=None) -> int:
    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        watcher = watch_parent(stop)  # noqa: F841 - kept: a task nobody holds may be collected
        proc = AutopilotProcess(sim_url, gcs_urls, params_path, plans_path, key_path, key_fixed,
                                signing_state_path, log_dir, terrain)
        await proc.run(stop)
        if stats_path is not None:
            import json
            Path(stats_path).write_text(json.dumps(proc.stats()))
    asyncio.run(main())
    return 0
