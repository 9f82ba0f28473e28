"""Two checkouts' Monte Carlo step-response runs compared back to back on a shared machine: one
worker process per checkout, each flying run K of `uav-gcs montecarlo`'s default campaign when
asked, asked in turn (A, B, A, B, ...) for ROUNDS runs, so both see the machine's load of the
same moment. Per round the ratio A/B of CPU time per run (trim and flight apart, as the run
reports them); the median ratio is the answer.

    python benchmarks/ab_montecarlo.py /path/to/A /path/to/B [rounds]
"""
import os
import statistics
import subprocess
import sys

WORKER = """
import sys, time
from analysis.montecarlo import campaign_for, fly_run
c = campaign_for("step-response")
fly_run(c, 0)   # loads (or compiles) the kernels before anything is timed
print("ready", flush=True)
for line in sys.stdin:
    k = int(line)
    c0 = time.process_time(); r = fly_run(c, k); total = time.process_time() - c0
    print(total, r["trim_s"], r["flight_s"], flush=True)
"""


def worker(checkout: str):
    p = subprocess.Popen([sys.executable, "-c", WORKER], env={**os.environ, "PYTHONPATH": checkout}, cwd=checkout,
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    return p


def ask(p, k: int) -> list[float]:
    p.stdin.write(f"{k}\n")
    p.stdin.flush()
    return [float(v) for v in p.stdout.readline().split()]


def main() -> None:
    a, b = sys.argv[1], sys.argv[2]
    rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 30
    wa, wb = worker(a), worker(b)
    ta, tb = [], []
    for k in range(1, rounds + 1):
        if k % 2:
            ta.append(ask(wa, k))
            tb.append(ask(wb, k))
        else:
            tb.append(ask(wb, k))
            ta.append(ask(wa, k))
    for p in (wa, wb):
        p.stdin.close()
        p.wait()
    for i, part in enumerate(("run (process CPU)", "trim", "flight")):
        ma, mb = (statistics.median(t[i] for t in ts) * 1e3 for ts in (ta, tb))
        ratio = statistics.median(x[i] / y[i] for x, y in zip(ta, tb))
        print(f"{part:<18} A {ma:7.1f} ms  B {mb:7.1f} ms  A/B median {ratio:.2f}")
    print(f"{rounds} runs each (runs 1..{rounds}), interleaved")


if __name__ == "__main__":
    main()
