"""pytest plugin (registered as `uav_sitl` through the `pytest11` entry point when the project is
installed): mission files as regression tests, and fixtures for users' own tests.

- Every mission file (`.waypoints`, `.plan`, `.txt` in QGC WPL form) with a `NAME.expect.toml`
  beside it is collected: the file is one test node, each expectation of its `[expect]` table one
  item. The mission is flown once per file, by the two programs in lockstep over UDP
  (`uav-gcs fly FILE --speedup max`), and each item reports its measured figure. With
  `--uav-count N` each file is flown by N vehicles at once on one clock (`uav-gcs fly FILE
  --count N`), and an item passes when every vehicle meets it.
- `uav_stack`: a running simulator and autopilot, serving one TCP ground-station link.
- `uav_fleet`: N of them on one clock, as `uav-gcs up --count N` starts them.
- `uav_lockstep`: a factory of in-process lockstep flights (no sockets, no clock).

This module sits above gcs_tools (it flies through `uav-gcs fly`'s report); the rest of the harness
sits below it.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest

MISSION_SUFFIXES = (".waypoints", ".plan", ".txt")  # the files `uav-gcs fly` reads (by content)


def pytest_addoption(parser) -> None:
    group = parser.getgroup("uav_sitl", "uav-sitl mission regression")
    group.addoption("--uav-speedup", default="max",
                    help="speedup of the stacks that fly mission files and of uav_stack: N or 'max' (lockstep)")
    group.addoption("--uav-count", type=int, default=1, metavar="N",
                    help="fly each mission file with N vehicles at once on one clock (as uav-gcs fly --count N); "
                         "an expectation holds when it holds for every vehicle")


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "uav_stack(speedup=..., sim_args=[...], autopilot_args=[...]): "
                                       "how the uav_stack fixture starts the simulator and the autopilot")
    config.addinivalue_line("markers", "uav_fleet(count=..., speedup=..., sim_args=[...]): "
                                       "how the uav_fleet fixture starts its vehicles")
    if not config.pluginmanager.hasplugin("xdist"):   # its mark on mission files (below), known without it too
        config.addinivalue_line("markers", "xdist_group(name): pytest-xdist's --dist loadgroup runs a group on one worker")


def pytest_collect_file(file_path: Path, parent):
    if file_path.suffix in MISSION_SUFFIXES:
        from gcs_tools.fly import expectations_for
        if expectations_for(file_path) is not None:
            return MissionFile.from_parent(parent, path=file_path)
    return None


class MissionFile(pytest.File):
    """A mission file and its expectations: flown once, judged item by item."""

    def collect(self):
        from gcs_tools.fly import expectations_for, load_expectations
        try:
            self.doc = load_expectations(expectations_for(self.path))
        except ValueError as e:
            raise self.CollectError(str(e)) from None
        keys = list(self.doc.get("expect", {}))
        if "crashed" not in keys:
            keys.append("crashed")  # implied: an aircraft not expected to crash must not
        # One group per file: under pytest-xdist's --dist loadgroup every item of the file runs on
        # one worker, so the file is flown once there (without xdist the mark does nothing).
        group = pytest.mark.xdist_group(str(self.path))
        for key in keys:
            item = Expectation.from_parent(self, name=key)
            item.add_marker(group)
            yield item

    def flown(self):
        """The flight of this file, flown once (by the first item that asks): per vehicle its
        system id, report and judged expectations, or the error that kept it from being flown."""
        if not hasattr(self, "_flight"):
            try:
                self._flight = (self._fly(), None)
            except Exception as e:  # the flight could not be flown: every item says why
                self._flight = ([], f"{type(e).__name__}: {e}")
        return self._flight

    def _fly(self) -> list[tuple]:
        from gcs_tools.fly import evaluate, fly_expecting
        speedup, count = self.config.getoption("uav_speedup"), self.config.getoption("uav_count")
        if count == 1:
            reports = [(1, fly_expecting(self.path, self.doc, speedup))]
        else:
            from gcs_tools.fleet_fly import assign, expecting, fly_fleet
            assignments = [expecting(a, self.doc) for a in assign([self.path], count)]
            reports = [(a.sysid, r) for a, r in zip(assignments, fly_fleet(assignments, speedup))]
        return [(sysid, r, {o.key: o for o in evaluate(r, self.doc)}) for sysid, r in reports]


LEG_KEYS = ("capture_m_max", "xtrack_mid_rms_m_max", "overshoot_m_max")  # gcs_tools/legs.py's figures


class ExpectationFailed(AssertionError):
    pass


class Expectation(pytest.Item):
    def runtest(self) -> None:
        flights, error = self.parent.flown()
        if error is not None:
            raise ExpectationFailed(f"{self.parent.path.name}: not flown: {error}")
        outcomes = [(sysid, report, o[self.name]) for sysid, report, o in flights]
        fleet = len(outcomes) > 1
        text = "; ".join(f"sysid {sysid}: {o.text}" if fleet else o.text for sysid, _, o in outcomes)
        self.user_properties.append(("measured", text))  # in --junitxml reports
        self.add_report_section("call", "measured", text)  # shown by -rP
        failed = [(sysid, report, o) for sysid, report, o in outcomes if not o.passed]
        sysid, report, o = (failed or outcomes)[0]   # the legs and the ending of the first that failed
        if self.name in LEG_KEYS and report.legs:  # which legs made the figure
            from gcs_tools.legs import Leg, table
            self.add_report_section("call", "legs", table([Leg(**d) for d in report.legs]))
        if failed:
            who = f"sysid {sysid}: " if fleet else ""
            raise ExpectationFailed(f"{self.parent.path.name}: {who}{o.text} (end: {report.end_reason}; "
                                    f"last STATUSTEXTs {report.statustext[-4:]})"
                                    + (f"; {len(failed)} of {len(outcomes)} vehicles failed" if fleet else ""))

    def repr_failure(self, excinfo):
        if isinstance(excinfo.value, ExpectationFailed):
            return str(excinfo.value)
        return super().repr_failure(excinfo)

    def reportinfo(self):
        return self.path, None, f"{self.path.name}::{self.name}"


@dataclass
class RunningStack:
    """A stack started for one test: `url` is what a pymavlink/MAVProxy client connects to."""
    url: str
    stack: object

    def client(self, **kwargs):
        """A gcs_tools Client on this stack's link (waits for nothing; see Client.wait)."""
        from gcs_tools.client import Client
        return Client(self.url, **kwargs)


@pytest.fixture
def uav_stack(request):
    """The simulator and the autopilot as two processes, with a TCP ground-station link on a free
    port (as ArduPilot SITL's 5760); stopped after the test. Configure with
    `@pytest.mark.uav_stack(speedup="1", sim_args=["--wind=5,270"], autopilot_args=[...])`."""
    from .stack import Stack, free_port
    import socket
    mark = request.node.get_closest_marker("uav_stack")
    opts = dict(mark.kwargs) if mark else {}
    port = free_port(socket.SOCK_STREAM)
    with tempfile.TemporaryDirectory() as state_dir:
        stack = Stack(str(opts.get("speedup", request.config.getoption("uav_speedup"))),
                      [f"tcpin:127.0.0.1:{port}"], list(opts.get("sim_args", [])), state_dir,
                      hil_port=free_port(), quiet=True, autopilot_args=list(opts.get("autopilot_args", [])))
        try:
            yield RunningStack(f"tcp:127.0.0.1:{port}", stack)
        finally:
            stack.stop()


@dataclass
class RunningFleet:
    """A fleet started for one test: vehicle i answers on `urls[i]` (TCP, its own port) as system
    `sysids[i]`, and every vehicle sends to `udp` (a client listening there hears them all)."""
    urls: list
    sysids: list
    udp: str
    fleet: object

    def client(self, i: int, **kwargs):
        """A gcs_tools Client on vehicle i's own link."""
        from gcs_tools.client import Client
        return Client(self.urls[i], sysid=self.sysids[i], **kwargs)


@pytest.fixture
def uav_fleet(request):
    """N simulator-autopilot pairs (default 2) on one clock, laid out and numbered as
    `uav-gcs up --count N` does, on free ports; stopped after the test. Configure with
    `@pytest.mark.uav_fleet(count=3, speedup="max", sim_args=["-L", "CMAC"])`."""
    from .fleet import PORT_STEP, Fleet, plan
    from .stack import free_port
    import socket
    mark = request.node.get_closest_marker("uav_fleet")
    opts = dict(mark.kwargs) if mark else {}
    count = int(opts.get("count", 2))
    tcp, udp = free_port(socket.SOCK_STREAM), free_port()
    with tempfile.TemporaryDirectory() as state_dir:
        vehicles = plan(count, [f"tcpin:127.0.0.1:{tcp}", f"udpout:127.0.0.1:{udp}"], free_port(), state_dir,
                        list(opts.get("sim_args", [])))
        fleet = Fleet(vehicles, str(opts.get("speedup", request.config.getoption("uav_speedup"))), quiet=True)
        try:
            yield RunningFleet([f"tcp:127.0.0.1:{tcp + PORT_STEP * v.index}" for v in vehicles],
                               [v.sysid for v in vehicles], f"udpin:127.0.0.1:{udp}", fleet)
        finally:
            fleet.stop()


class LockstepFactory:
    """`uav_lockstep(seed=0, wind=(speed, from_deg, w20), params=None, home=None)` builds a harness
    Lockstep (`.sim`, `.ap`, `.run(seconds, until)`) with the aircraft at rest at home;
    `uav_lockstep.fly(items, ...)` uploads a mission, arms in AUTO and flies it to the end
    (harness.inprocess.fly)."""

    def __call__(self, seed: int = 0, wind=(0.0, 0.0, 0.0), params=None, home=None):
        from .inprocess import lockstep
        return lockstep(seed=seed, wind=wind, params=params, home=home)

    @staticmethod
    def fly(items, **kwargs):
        from .inprocess import fly
        return fly(items, **kwargs)


@pytest.fixture
def uav_lockstep() -> LockstepFactory:
    """In-process lockstep flights for a user's test: see LockstepFactory."""
    return LockstepFactory()
