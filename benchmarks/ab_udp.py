"""Two checkouts' stacks (autopilot + simulator over UDP in lockstep, the bench mission) compared
on a shared machine, finely interleaved: both are started, then only one runs at a time (the
other's two processes stopped with SIGSTOP) for WINDOW wall seconds, in turn, ROUNDS times each;
per window the simulated seconds flown (the vehicle's GLOBAL_POSITION_INT time) per wall second,
and each process's CPU per simulated second. The median of the per-round ratios B/A is the answer.

    python benchmarks/ab_udp.py /path/to/A /path/to/B [rounds] [window_s]
"""
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

from autopilot import modes as M
from gcs_tools.client import Client
from harness.plan import square
from harness.stack import free_port
from sitl.simulator import DEFAULT_HOME


def cpu(pid: int) -> float:
    f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


class Stack:
    def __init__(self, checkout: str) -> None:
        py, env = sys.executable, {**os.environ, "PYTHONPATH": checkout}
        gcs, hil = free_port(), free_port()
        state = tempfile.mkdtemp()
        quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=checkout, env=env)
        self.ap = subprocess.Popen([py, "-m", "autopilot", "--sim", f"udpin:127.0.0.1:{hil}", "--state-dir", state,
                                    "--gcs", f"udpin:127.0.0.1:{gcs}", "--no-logs"], **quiet)
        self.sim = subprocess.Popen([py, "-m", "sitl", "--autopilot", f"udpout:127.0.0.1:{hil}", "--speedup", "max"],
                                    **quiet)
        self.c = Client(f"udpout:127.0.0.1:{gcs}", connect_timeout=60.0)
        self.c.wait("GLOBAL_POSITION_INT", 60)
        self.c.upload(list(square(DEFAULT_HOME, laps=200, land=False)))
        self.c.set_mode(M.AUTO)
        self.c.arm()

    def signal(self, sig) -> None:
        for p in (self.ap, self.sim):
            os.kill(p.pid, sig)

    def window(self, seconds: float):
        """(simulated s per wall s, autopilot and simulator CPU ms per simulated s) over one window."""
        self.signal(signal.SIGCONT)
        self.c.heartbeat()   # (a ground station silent while the others ran is forgotten)
        self.c.wait("GLOBAL_POSITION_INT", 10)
        time.sleep(0.3)   # settle: the resend timer, the client's first fresh position
        first, a0, s0, t0 = self.c.latest("GLOBAL_POSITION_INT"), cpu(self.ap.pid), cpu(self.sim.pid), time.monotonic()
        end = time.monotonic() + seconds
        while time.monotonic() < end:   # (our heartbeat going)
            self.c.wait("HEARTBEAT", max(0.0, end - time.monotonic()), cond=lambda m: False)
        last, a1, s1, t1 = self.c.latest("GLOBAL_POSITION_INT"), cpu(self.ap.pid), cpu(self.sim.pid), time.monotonic()
        self.signal(signal.SIGSTOP)
        sim_s = (last.time_boot_ms - first.time_boot_ms) / 1000.0
        return sim_s / (t1 - t0), 1000 * (a1 - a0) / sim_s, 1000 * (s1 - s0) / sim_s

    def stop(self) -> None:
        self.signal(signal.SIGCONT)
        self.c.close()
        for p in (self.sim, self.ap):
            p.send_signal(signal.SIGINT)
            p.wait()


def main() -> None:
    a, b = sys.argv[1], sys.argv[2]
    rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 10
    window = float(sys.argv[4]) if len(sys.argv) > 4 else 2.0
    sa = Stack(a)
    sa.signal(signal.SIGSTOP)
    sb = Stack(b)
    sb.signal(signal.SIGSTOP)
    ra, rb, ratios = [], [], []
    try:
        for k in range(rounds):
            first, second = (sa, sb) if k % 2 == 0 else (sb, sa)
            x, y = first.window(window), second.window(window)
            wa, wb = (x, y) if k % 2 == 0 else (y, x)
            ra.append(wa)
            rb.append(wb)
            ratios.append(wb[0] / wa[0])
    finally:
        sa.stop()
        sb.stop()
    for name, r in (("A " + a, ra), ("B " + b, rb)):
        print(f"{name}: x{statistics.median(w[0] for w in r):.1f} (best {max(w[0] for w in r):.1f}), "
              f"autopilot {statistics.median(w[1] for w in r):.1f} ms, simulator {statistics.median(w[2] for w in r):.1f} ms"
              " CPU per simulated s")
    print(f"speed B/A: median {statistics.median(ratios):.3f} {[round(x, 2) for x in ratios]}")


if __name__ == "__main__":
    main()
