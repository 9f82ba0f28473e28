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


class Stack:
    """Start both programs; `stop()` terminates them and waits, leaving nothing behind."""

    def __init__(self, speedup: str = "1", gcs: list[str] | None = None, sim_args: list[str] | None = None,
                 state_dir: str = ".uav-state", hil_port: int = HIL_PORT, quiet: bool = False,
                 autopilot_args: list[str] | None = None, wait: bool = True) -> None:
        """`wait`: return only once the vehicle serves a position on its first udpin/tcpin link
        (see wait_ready), so whoever uses the stack next acts on a vehicle that can take it."""
        self.gcs = gcs or DEFAULT_GCS
        self.hil_port = hil_port
        py = sys.executable
        out = subprocess.DEVNULL if quiet else None
        ap_cmd = [py, "-m", "autopilot", "--sim", f"udpin:127.0.0.1:{hil_port}", "--state-dir", state_dir]
        for url in self.gcs:
            ap_cmd += ["--gcs", url]
        ap_cmd += autopilot_args or []
        ap_cmd += terrain_args(sim_args or [])
        sim_cmd = [py, "-m", "sitl", "--autopilot", f"udpout:127.0.0.1:{hil_port}", "--speedup", str(speedup)]
        sim_cmd += sim_args or []
        # Own process groups, so a Ctrl-C in the terminal reaches us once and we stop them in
        # order; and they stop themselves if we are killed outright (uavlink.lifetime).
        env = child_environment()
        self.autopilot = subprocess.Popen(ap_cmd, stdout=out, stderr=out, start_new_session=True, env=env)
        time.sleep(0.3)  # let the HIL server bind before the simulator starts streaming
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
                if m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.5) is not None:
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
        for p in (self.sim, self.autopilot):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout
        for p in (self.sim, self.autopilot):
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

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
    key = getattr(args, "signing_key", None)  # `uav-gcs --signing-key FILE up`: a signed vehicle
    stack = Stack(args.speedup, args.gcs or None, args.sim_args, args.state_dir, hil_port=args.hil_port,
                  autopilot_args=["--signing-key", key] if key else None, wait=False)
    print("uav-sitl stack up: the paper's flying wing, autopilot ArduPlane-compatible (MAVLink 2)")
    for url in stack.gcs:
        kind, host, port = url.split(":")
        hint = {"udpout": f"QGroundControl/MAVProxy listening on UDP {host}:{port} sees it (QGC's default)",
                "udpin": f"connect with udpout:{host}:{port} (e.g. mavproxy.py --master=udpout:{host}:{port})",
                "tcpin": f"connect with tcp:{host}:{port} (e.g. mavproxy.py --master=tcp:{host}:{port})"}[kind]
        print(f"  {url:<26} {hint}")
    print(f"  (HIL link on udp 127.0.0.1:{args.hil_port}; simulator pid {stack.sim.pid}, "
          f"autopilot pid {stack.autopilot.pid})")
    print("Ctrl-C stops both.", flush=True)
    stopping = False

    def on_signal(signum, frame):
        nonlocal stopping
        stopping = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        while not stopping and stack.alive():
            time.sleep(0.2)
    finally:
        stack.stop()
    if not stopping:
        print("uav-gcs: a child process exited; stopped the stack", file=sys.stderr)
        return 1
    return 0
