"""The two processes in lockstep over UDP flying the bench mission for WALL seconds: the
real-time factor, and each process's CPU per simulated second (from /proc), so that two
checkouts can be compared back to back on a shared machine:

    cd /path/to/checkout && PYTHONPATH=. python /path/to/benchmarks/udp_cpu.py 8
"""
import os, signal, subprocess, sys, tempfile, time
from harness.stack import free_port
from harness.plan import square
from sitl.simulator import DEFAULT_HOME
from gcs_tools.client import Client
from autopilot import modes as M
def cpu(pid):
    f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split(); return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
wall = float(sys.argv[1])
py = sys.executable
gcs, hil = free_port(), free_port()
st = tempfile.mkdtemp()
ap = subprocess.Popen([py, "-m", "autopilot", "--sim", f"udpin:127.0.0.1:{hil}", "--state-dir", st, "--gcs", f"udpin:127.0.0.1:{gcs}", "--no-logs"])
sim = subprocess.Popen([py, "-m", "sitl", "--autopilot", f"udpout:127.0.0.1:{hil}", "--speedup", "max"])
c = Client(f"udpout:127.0.0.1:{gcs}")
c.wait("GLOBAL_POSITION_INT", 30)
c.upload(list(square(DEFAULT_HOME, laps=50, land=False)))
c.set_mode(M.AUTO); c.arm()
first = c.latest("GLOBAL_POSITION_INT"); t0 = time.monotonic(); a0, s0 = cpu(ap.pid), cpu(sim.pid)
time.sleep(wall)
last = c.latest("GLOBAL_POSITION_INT"); w = time.monotonic() - t0; a1, s1 = cpu(ap.pid), cpu(sim.pid)
simt = (last.time_boot_ms - first.time_boot_ms) / 1000
print(f"udp x{simt / w:.1f}  ap cpu/sim-s {1000*(a1-a0)/simt:.1f} ms  sim cpu/sim-s {1000*(s1-s0)/simt:.1f} ms")
c.close()
sim.send_signal(signal.SIGINT); ap.send_signal(signal.SIGINT); sim.wait(); ap.wait()
