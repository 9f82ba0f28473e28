"""Coverage-guided fuzzing of the ground-station message handling with atheris (libFuzzer).

    pip install atheris
    python tests/fuzz/atheris_gcs.py -max_total_time=600 [-jobs=2] [corpus_dir]

Not collected by pytest (tests/conftest.py ignores this folder); tests/test_fuzz_core.py runs the
same core with a seeded generator in CI. Each input is split into datagrams fed to one
GcsSession over a vehicle in flight (lockstep, stepped between datagrams): what breaks an
invariant, or reaches a handler's last-resort catch-all, is reported as a crash with the input
saved by libFuzzer (crash-*), to be replayed with `python tests/fuzz/atheris_gcs.py crash-...`.
Inputs are biased towards valid frames: the first byte picks a message of the dialect and the
rest fills its fields (atheris.FuzzedDataProvider), packed by pymavlink.
"""
import math
import sys

import atheris

with atheris.instrument_imports():
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from autopilot.mission import MISSION
    from autopilot.params import BY_NAME
    from autopilot.services.gcs import GcsSession, VehicleHub
    from autopilot.vehicle import Autopilot
    from harness.lockstep import Lockstep
    from harness.plan import square
    from sitl.simulator import DEFAULT_HOME, Simulator

CLASSES = [mav.mavlink_map[k] for k in sorted(mav.mavlink_map)]
_FIELD = {"float": "f", "double": "d"}


def vehicle():
    sim = Simulator(seed=1)
    ap = Autopilot()
    ls = Lockstep(sim, ap)
    ls.record = False
    ls.run(1.0)
    ap.plans.replace(MISSION, square(DEFAULT_HOME, laps=50, land=False))
    ap.set_mode(10)
    ap.arm()
    ls.run(15.0)
    return ls


LS = vehicle()
PACKER = mav.MAVLink(None, srcSystem=255, srcComponent=190)


def value(fdp, ftype, length):
    def one():
        if ftype in ("float", "double"):
            return fdp.ConsumeFloat() if ftype == "double" else fdp.ConsumeRegularFloat() \
                if fdp.ConsumeBool() else fdp.PickValueInList([math.nan, math.inf, -math.inf, 0.0])
        bits = int(ftype.split("int")[1].split("_")[0]) if "int" in ftype else 8
        signed = not ftype.startswith("uint") and ftype != "char"
        v = fdp.ConsumeIntInRange(-(1 << (bits - 1)) if signed else 0, (1 << (bits - 1)) - 1 if signed else (1 << bits) - 1)
        return v
    if ftype == "char":
        return fdp.ConsumeBytes(max(1, length))
    return [one() for _ in range(length)] if length else one()


def frame(fdp):
    cls = CLASSES[fdp.ConsumeIntInRange(0, len(CLASSES) - 1)]
    lengths = [cls.array_lengths[cls.orders[i]] for i in range(len(cls.fieldnames))]
    args = [value(fdp, t, n) for t, n in zip(cls.fieldtypes, lengths)]
    try:
        data = cls(*args).pack(PACKER, force_mavlink1=fdp.ConsumeBool() and cls.id < 256)
    except Exception:
        return b""
    cut = fdp.ConsumeIntInRange(0, 3)
    return data[:-cut] if cut == 3 else data  # now and then a truncated one


def TestOneInput(data: bytes) -> None:
    fdp = atheris.FuzzedDataProvider(data)
    hub = VehicleHub(LS.ap, 0.0)
    session = GcsSession(hub, 0.0)
    now = 0.0
    while fdp.remaining_bytes():
        now += 0.01
        dgram = frame(fdp) if fdp.ConsumeBool() else fdp.ConsumeBytes(fdp.ConsumeIntInRange(1, 300))
        session.receive(dgram, now)
        session.tick(now)
        LS.step()
        hub.collect()
        session.stream(LS.sim.time_s)
    if session.handler_errors:
        raise RuntimeError("a message reached the session's catch-all: " + repr(list(hub.statustexts)[-3:]))
    for name, v in LS.ap.params.items():
        d = BY_NAME[name]
        if not (math.isfinite(v) and d.min <= v <= d.max):
            raise RuntimeError(f"parameter {name} = {v}")
    act = LS.ap.step(LS.sim.time_s)
    if not all(math.isfinite(x) for x in (act.servo1, act.servo2, act.throttle)):
        raise RuntimeError(f"non-finite actuators {act}")


def main():
    atheris.Setup(sys.argv, TestOneInput)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
