"""Two checkouts' in-process closed loop compared back to back on a shared machine, finely
interleaved: one worker process per checkout, each flying the bench mission for SECONDS of
simulated time when asked, asked in turn (A, B, A, B, ...) ROUNDS times, so both see the
machine's load of the same moment. Per round the ratio B/A of CPU time per simulated second;
the median ratio (and the best of each) is the answer.

    python benchmarks/ab_cpu.py /path/to/A /path/to/B [rounds] [seconds]
"""
import os
import statistics
import subprocess
import sys

WORKER = """
import sys, time
from harness.inprocess import fly
from harness.plan import square
from sitl.simulator import DEFAULT_HOME
items = square(DEFAULT_HOME, laps=10, land=False)
fly(items, seed=0, max_s=2.0, record=False)
print("ready", flush=True)
for line in sys.stdin:
    k, seconds = line.split()
    c0 = time.process_time(); r = fly(items, seed=int(k), max_s=float(seconds), record=False)
    print((time.process_time() - c0) / r.sim_s, flush=True)
"""


def worker(checkout: str):
    p = subprocess.Popen([sys.executable, "-c", WORKER], env={**os.environ, "PYTHONPATH": checkout}, cwd=checkout,
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    return p


def ask(p, k: int, seconds: float) -> float:
    p.stdin.write(f"{k} {seconds}\n")
    p.stdin.flush()
    return float(p.stdout.readline())


def main() -> None:
    a, b = sys.argv[1], sys.argv[2]
    rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 30
    seconds = float(sys.argv[4]) if len(sys.argv) > 4 else 20.0
    wa, wb = worker(a), worker(b)
    ca, cb, ratios = [], [], []
    for k in range(rounds):
        first, second = (wa, wb) if k % 2 == 0 else (wb, wa)  # who goes first alternates too
        x = ask(first, k % 3, seconds)
        y = ask(second, k % 3, seconds)
        ta, tb = (x, y) if k % 2 == 0 else (y, x)
        ca.append(ta)
        cb.append(tb)
        ratios.append(ta / tb)
    for p in (wa, wb):
        p.stdin.close()
        p.wait()
    print(f"A {a}: x per CPU s median {1 / statistics.median(ca):.1f}, best {1 / min(ca):.1f}")
    print(f"B {b}: x per CPU s median {1 / statistics.median(cb):.1f}, best {1 / min(cb):.1f}")
    q = statistics.quantiles(ratios, n=4)
    print(f"speed B/A: median {statistics.median(ratios):.3f} (quartiles {q[0]:.3f} .. {q[2]:.3f}), "
          f"best/best {min(ca) / min(cb):.3f}, {rounds} rounds of {seconds:g} s")


if __name__ == "__main__":
    main()
