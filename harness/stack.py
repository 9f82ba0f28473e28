"""`uav-gcs up`: the simulator and the autopilot as child processes, stopped together."""
from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

from autopilot.__main__ import DEFAULT_GCS
from uavlink.lifetime import child_environment

HIL_PORT = 14560
READY_TIMEOUT_S = 60.0  # a stack starting on a loaded two-core machine can take many seconds
READY_POLL_S = 0.1      # how often a starting stack is asked for its first position


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port the OS says is free on loopback (for tests and for stacks started by the tools)."""
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def terrain_args(sim_args: list[str]) -> list[str]:
    """The simulator's --terrain DIR, for the autopilot too: one terrain under both programs."""
    for i, a in enumerate(sim_args):
        if a == "--terrain" and i + 1 < len(sim_args):
            return ["--terrain", sim_args[i + 1]]
        if a.startswith("--terrain="):
            return ["--terrain", a.split("=", 1)[1]]
    return []


def stop_processes(procs, timeout: float = 5.0) -> None:
    """SIGTERM to each still running, all at once (they stop in parallel), once: a second one
    would find a process past its handler, shutting down, and kill it there. Whatever has not
    exited within `timeout` is killed. Waited for, so nothing is left behind."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def running(pid: int) -> bool:
    """Whether the process is alive and not a zombie (an orphan's zombie may wait for a reaper
    that never comes): Linux /proc."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


class Stack:
    """Start both programs; `stop()` terminates them and waits, leaving nothing behind."""

    def __init__(self, speedup: str = "1", gcs: list[str] | None = None, sim_args: list[str] | None = None,
                 state_dir: str = ".uav-state", hil_port: int = HIL_PORT, quiet: bool = False,
                 autopilot_args: list[str] | None = None, wait: bool = True, sysid: int | None = None) -> None:
        """`wait`: return only once the vehicle serves a position on its first udpin/tcpin link
        (see wait_ready), so whoever uses the stack next acts on a vehicle that can take it.
        `sysid`: the vehicle's SYSID_THISMAV (`uav-autopilot --sysid`); None keeps the state's."""
        self.gcs = gcs or DEFAULT_GCS
        self.hil_port = hil_port
        py = sys.executable
        out = subprocess.DEVNULL if quiet else None
        ap_cmd = [py, "-m", "autopilot", "--sim", f"udpin:127.0.0.1:{hil_port}", "--state-dir", state_dir]
        for url in self.gcs:
            ap_cmd += ["--gcs", url]
        ap_cmd += autopilot_args or []
        ap_cmd += [] if sysid is None else ["--sysid", str(sysid)]
        ap_cmd += terrain_args(sim_args or [])
        sim_cmd = [py, "-m", "sitl", "--autopilot", f"udpout:127.0.0.1:{hil_port}", "--speedup", str(speedup)]
        sim_cmd += sim_args or []
        # Own process groups, so a Ctrl-C in the terminal reaches us once and we stop them in
        # order; and they stop themselves if we are killed outright (uavlink.lifetime).
        env = child_environment()
        # No wait for the HIL server to bind: the simulator resends an unanswered frame every 0.25 s.
        self.autopilot = subprocess.Popen(ap_cmd, stdout=out, stderr=out, start_new_session=True, env=env)
        self._start_sim = lambda: subprocess.Popen(sim_cmd, stdout=out, stderr=out, start_new_session=True,
                                                   env=env)
        self.sim = self._start_sim()
        if wait:
            try:
                self.wait_ready()
            except BaseException:
                self.stop()
                raise

    def served_url(self) -> str | None:
        """A client's URL for the first link the autopilot serves (udpin, tcpin), if any."""
        for url in self.gcs:
            kind, host, port = url.split(":")
            host = "127.0.0.1" if host == "0.0.0.0" else host
            if kind in ("udpin", "tcpin"):
                return f"{'udpout' if kind == 'udpin' else 'tcp'}:{host}:{port}"
        return None

    def wait_ready(self, timeout: float = READY_TIMEOUT_S) -> None:
        """Wait until the vehicle sends GLOBAL_POSITION_INT on its served link: both programs are
        up and exchanging, and the autopilot has its state and home. RuntimeError if a process
        exits or the time runs out (a stack with no served link is not checked)."""
        url = self.served_url()
        if url is None:
            return
        from pymavlink import mavutil
        deadline = time.monotonic() + timeout
        m = None
        try:
            while time.monotonic() < deadline:
                if not self.alive():
                    raise RuntimeError("a stack process exited while starting "
                                       f"(autopilot {self.autopilot.poll()}, simulator {self.sim.poll()})")
                if m is None:
                    try:  # a TCP server may not listen yet
                        m = mavutil.mavlink_connection(url, source_system=254, autoreconnect=False)
                    except OSError:
                        time.sleep(0.2)
                        continue
                m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                # (asked again each READY_POLL_S: a heartbeat sent before the autopilot bound its port is lost)
                if m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=READY_POLL_S) is not None:
                    return
            raise RuntimeError(f"the stack served no position on {url} within {timeout:.0f} s")
        finally:
            if m is not None:
                m.close()

    def restart_sim(self, timeout: float = 5.0) -> None:
        """Replace the simulator with a new process (its time starts again); the autopilot runs on."""
        self.sim.terminate()
        try:
            self.sim.wait(timeout)
        except subprocess.TimeoutExpired:
            self.sim.kill()
            self.sim.wait()
        self.sim = self._start_sim()

    def alive(self) -> bool:
        return self.autopilot.poll() is None and self.sim.poll() is None

    def stop(self, timeout: float = 5.0) -> None:
        stop_processes([self.sim, self.autopilot], timeout)

    def __enter__(self) -> "Stack":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def udp_and_tcp(speedup: str, state_dir: str, **kwargs) -> tuple[Stack, int, int]:
    """A Stack serving two ground-station links on free loopback ports, a UDP one (as MAVProxy's
    14550) and a TCP one (as SITL's 5760): (stack, udp_port, tcp_port). kwargs go to Stack."""
    udp, tcp = free_port(), free_port(socket.SOCK_STREAM)
    kwargs.setdefault("hil_port", free_port())
    kwargs.setdefault("quiet", True)
    stack = Stack(speedup, [f"udpin:127.0.0.1:{udp}", f"tcpin:127.0.0.1:{tcp}"], [], state_dir, **kwargs)
    return stack, udp, tcp


def up(args) -> int:
    """`uav-gcs up`: one vehicle, or with --count N a fleet (harness/fleet.py); Ctrl-C or SIGTERM
    stops every process, and they stop themselves if `up` is killed outright (uavlink.lifetime)."""
    from .fleet import Fleet, parse_swarm, plan
    key = getattr(args, "signing_key", None)  # `uav-gcs --signing-key FILE up`: a signed vehicle
    count = getattr(args, "count", 1)
    try:
        swarm = None
        if getattr(args, "swarm", None):
            with open(args.swarm, encoding="utf-8") as f:
                swarm = parse_swarm(f.read(), args.swarm)
        vehicles = plan(count, args.gcs or DEFAULT_GCS, args.hil_port, args.state_dir, args.sim_args,
                        getattr(args, "sysid_start", None), getattr(args, "home_offset", None),
                        swarm)
    except (ValueError, OSError) as e:
        print(f"uav-gcs up: error: {e}", file=sys.stderr)
        return 2
    fleet = Fleet(vehicles, args.speedup, autopilot_args=["--signing-key", key] if key else None, wait=False)
    if count == 1:
        _banner(fleet.stacks[0], args.hil_port)
    else:
        _fleet_banner(fleet)
    stopping = False

    def on_signal(signum, frame):
        nonlocal stopping
        stopping = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        while not stopping and fleet.alive():
            time.sleep(0.2)
    finally:
        fleet.stop()
    if not stopping:
        print("uav-gcs: a child process exited; stopped the stack", file=sys.stderr)
        return 1
    return 0


def _hint(url: str) -> str:
    kind, host, port = url.split(":")
    return {"udpout": f"QGroundControl/MAVProxy listening on UDP {host}:{port} sees it (QGC's default)",
            "udpin": f"connect with udpout:{host}:{port} (e.g. mavproxy.py --master=udpout:{host}:{port})",
            "tcpin": f"connect with tcp:{host}:{port} (e.g. mavproxy.py --master=tcp:{host}:{port})"}[kind]


def _banner(stack: Stack, hil_port: int) -> None:
    print("uav-sitl stack up: the paper's flying wing, autopilot ArduPlane-compatible (MAVLink 2)")
    for url in stack.gcs:
        print(f"  {url:<26} {_hint(url)}")
    print(f"  (HIL link on udp 127.0.0.1:{hil_port}; simulator pid {stack.sim.pid}, "
          f"autopilot pid {stack.autopilot.pid})")
    print("Ctrl-C stops both.", flush=True)


def _fleet_banner(fleet) -> None:
    vs = fleet.vehicles
    print(f"uav-sitl fleet up: {len(vs)} flying wings, system ids {vs[0].sysid}..{vs[-1].sysid}, "
          "autopilots ArduPlane-compatible (MAVLink 2)")
    shared = [u for u in vs[0].gcs if u.startswith("udpout:")]
    for url in shared:
        print(f"  {url:<26} every vehicle: {_hint(url)}")
    for v, stack in zip(vs, fleet.stacks):
        own = ", ".join(u for u in v.gcs if not u.startswith("udpout:")) or "no listening link"
        print(f"  vehicle {v.index} sysid {v.sysid}: {own}; home {v.home}; HIL udp 127.0.0.1:{v.hil_port}; "
              f"state {v.state_dir}; pids {stack.sim.pid} (sim), {stack.autopilot.pid} (autopilot)")
    print("Ctrl-C stops them all.", flush=True)
