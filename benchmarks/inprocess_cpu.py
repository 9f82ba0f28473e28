"""The in-process closed loop's simulated seconds per CPU second (the bench mission, 60 s of
flight, medians of N repeats; default 3). CPU time, not wall time, so that two checkouts can be
compared back to back on a shared machine:

    PYTHONPATH=/path/to/checkout python benchmarks/inprocess_cpu.py 3
"""
import sys, time, statistics
import harness.inprocess as hi
from harness.inprocess import fly
from harness.plan import square
from sitl.simulator import DEFAULT_HOME
items = square(DEFAULT_HOME, laps=10, land=False)
fly(items, seed=0, max_s=2.0, record=False)
f = []
for k in range(int(sys.argv[1]) if len(sys.argv) > 1 else 3):
    c0 = time.process_time(); r = fly(items, seed=k, max_s=60, record=False); f.append(r.sim_s / (time.process_time() - c0))
print(hi.__file__.rsplit("/", 2)[0], "median x per CPU s", round(statistics.median(f), 1), [round(x, 1) for x in f])
