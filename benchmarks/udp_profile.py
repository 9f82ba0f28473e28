"""Where the two processes' time goes in a lockstep UDP run: the autopilot and the simulator each
under cProfile, flying the bench mission for WALL seconds (after the arm), then stopped with
SIGINT so that each writes its profile; printed per process as microseconds per exchange (the
profiler's own weight included, so compare parts, not totals with an unprofiled run), the
TOP functions by own time and a few cumulative rows named by PARTS:

    cd /path/to/checkout && PYTHONPATH=. python benchmarks/udp_profile.py [wall_s] [top]
"""
import os
import pstats
import signal
import subprocess
import sys
import tempfile
import time

from autopilot import modes as M
from gcs_tools.client import Client
from harness.plan import square
from harness.stack import free_port
from sitl.simulator import DEFAULT_HOME

PARTS = {  # (file suffix, function) -> label: the cumulative rows worth reading per process
    "autopilot": [("autopilot/process.py", "_on_hil"), ("autopilot/hil.py", "receive"),
                  ("uavlink/datagrams.py", "parse_datagram"), ("ekf/estimator.py", "estimate"),
                  ("autopilot/hil.py", "update_dcm"), ("autopilot/vehicle.py", "step"),
                  ("autopilot/hil.py", "actuator_frame"), ("uavlink/endpoints.py", "send"),
                  ("uavlink/endpoints.py", "drain"), ("services/gcs.py", "stream"), ("services/gcs.py", "take_hil"),
                  ("asyncio/selector_events.py", "_read_ready"), ("asyncio/base_events.py", "_run_once")],
    "simulator": [("sitl/process.py", "_on_data"), ("sitl/hil.py", "receive"), ("sitl/hil.py", "frames"),
                  ("sitl/simulator.py", "advance"), ("sitl/simulator.py", "truth"),
                  ("sitl/simulator.py", "sample_sensors"), ("uavlink/endpoints.py", "send"),
                  ("asyncio/selector_events.py", "_read_ready"), ("asyncio/base_events.py", "_run_once")],
}


def main() -> None:
    wall = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
    top = int(sys.argv[2]) if len(sys.argv) > 2 else 25
    py, out = sys.executable, tempfile.mkdtemp()
    gcs, hil = free_port(), free_port()
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ap = subprocess.Popen([py, "-m", "cProfile", "-o", f"{out}/autopilot.prof", "-m", "autopilot",
                           "--sim", f"udpin:127.0.0.1:{hil}", "--state-dir", out, "--gcs", f"udpin:127.0.0.1:{gcs}",
                           "--no-logs"], **quiet)
    sim = subprocess.Popen([py, "-m", "cProfile", "-o", f"{out}/simulator.prof", "-m", "sitl",
                            "--autopilot", f"udpout:127.0.0.1:{hil}", "--speedup", "max"], **quiet)
    c = Client(f"udpout:127.0.0.1:{gcs}", connect_timeout=60.0)
    c.wait("GLOBAL_POSITION_INT", 60)
    c.upload(list(square(DEFAULT_HOME, laps=200, land=False)))
    c.set_mode(M.AUTO)
    c.arm()
    first = c.latest("GLOBAL_POSITION_INT")
    end = time.monotonic() + wall
    while time.monotonic() < end:
        c.wait("HEARTBEAT", max(0.0, end - time.monotonic()), cond=lambda m: False)
    last = c.latest("GLOBAL_POSITION_INT")
    c.close()
    for p in (sim, ap):
        p.send_signal(signal.SIGINT)
    for p in (sim, ap):
        p.wait()
    print(f"flew {(last.time_boot_ms - first.time_boot_ms) / 1000.0:.1f} simulated s in {wall:.0f} wall s "
          "(under the profiler)")
    for name in ("autopilot", "simulator"):
        st = pstats.Stats(f"{out}/{name}.prof")
        exchanges = max(n for (f, _, fn), (_, n, *_r) in st.stats.items()
                        if fn == ("_on_hil" if name == "autopilot" else "frames"))
        print(f"\n== {name}: {exchanges} exchanges, us per exchange (own time, then cumulative)")
        rows = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:top]
        for (f, line, fn), (cc, nc, tt, ct, _) in rows:
            print(f"  {1e6 * tt / exchanges:7.1f} own {1e6 * ct / exchanges:7.1f} cum  {nc / exchanges:5.2f}/ex  "
                  f"{os.path.relpath(f) if f.startswith('/') else f}:{line}({fn})")
        print("  -- parts (cumulative)")
        for suffix, fn in PARTS[name]:
            for (f, line, func), (cc, nc, tt, ct, _) in st.stats.items():
                if func == fn and f.endswith(suffix):
                    print(f"  {1e6 * ct / exchanges:7.1f} cum  {nc / exchanges:5.2f}/ex  {suffix}({fn})")


if __name__ == "__main__":
    main()
