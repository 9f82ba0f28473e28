"""Several vehicles at once (`uav-gcs up --count N`), as ArduPilot's `sim_vehicle.py --count N
--auto-sysid`: vehicle i (from 0) is a simulator-autopilot pair with system id START+i, its own
state directory, its own ports in SITL's instance scheme (each listening port + 10*i: TCP 5760,
5770, ...; the HIL link 14560, 14570, ...) and a home offset from the first. Links that send
(udpout) are shared: every vehicle sends to the same ground-station port, so QGroundControl or
MAVProxy listening on UDP 14550 sees N vehicles, told apart by system id.

The plan (ports, homes, directories) is pure and checked before anything starts; `Fleet` starts
one `Stack` per vehicle and stops them all. A fleet of two or more shares one simulated clock
(harness/clock.py, run in this process): no simulator steps ahead of another, at `--speedup
max` as at N x real time.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from uavlink.urls import parse_url

from .clock import FleetClock
from .stack import READY_TIMEOUT_S, Stack, stop_processes

PORT_STEP = 10                  # SITL instance i: TCP 5760+10*i, SIM ports 5501+10*i, ...
DEFAULT_HOME_OFFSET = (20.0, 0.0)  # metres east, north between neighbours: a line abreast
HOME_OPTIONS = ("--home", "-L", "--location")


@dataclass(frozen=True)
class Offset:
    """A vehicle's home relative to the first's, as a swarm file line gives it."""
    east_m: float
    north_m: float
    up_m: float = 0.0
    heading_deg: float | None = None  # absolute; None: the first home's heading


@dataclass(frozen=True)
class Vehicle:
    index: int
    sysid: int | None        # None: the state directory's SYSID_THISMAV (a single vehicle, as before)
    hil_port: int
    gcs: list[str]
    state_dir: str
    sim_args: list[str]
    home: str | None = None  # LAT,LON,ALT,HEADING given to the simulator, when laid out


def parse_swarm(text: str, where: str = "swarm file") -> dict[int, Offset]:
    """ArduPilot's swarm file (Tools/autotest/swarminit.txt): `INSTANCE=EAST,NORTH,UP,HEADING`
    lines, metres and degrees, instances from 0, `#` comments. UP and HEADING may be left out."""
    out: dict[int, Offset] = {}
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        inst, sep, value = line.partition("=")
        try:
            fields = [float(f) for f in value.split(",")] if sep else []
            if not 2 <= len(fields) <= 4 or not all(math.isfinite(f) for f in fields):
                raise ValueError
            i = int(inst)
            if i < 0:
                raise ValueError
        except ValueError:
            raise ValueError(f"{where}: line {n}: expected INSTANCE=EAST,NORTH[,UP[,HEADING]], got {line!r}") from None
        if i in out:
            raise ValueError(f"{where}: line {n}: instance {i} given twice")
        out[i] = Offset(fields[0], fields[1], fields[2] if len(fields) > 2 else 0.0,
                        fields[3] % 360.0 if len(fields) > 3 else None)
    return out


def layout(count: int, step: tuple[float, float] = DEFAULT_HOME_OFFSET,
           swarm: dict[int, Offset] | None = None) -> list[Offset]:
    """Each vehicle's offset: the swarm file's line for its instance, else i steps along the line."""
    swarm = swarm or {}
    return [swarm.get(i, Offset(i * step[0], i * step[1])) for i in range(count)]


def spawn(base, offset: Offset) -> str:
    """`base` (sitl.locations.Location) moved by `offset`, as the simulator's --home takes it."""
    from uavmath.geodesy import ned_to_geodetic
    lat, lon, alt = ned_to_geodetic(base.home, offset.north_m, offset.east_m, -offset.up_m)
    heading = base.heading_deg if offset.heading_deg is None else offset.heading_deg
    return f"{lat:.7f},{lon:.7f},{alt:.2f},{heading:g}"


def shifted(url: str, index: int) -> str:
    """Vehicle `index`'s copy of a link: a listening one (tcpin, udpin) on port + 10*index, as
    SITL's instances; one that sends (udpout) unchanged, shared by the fleet."""
    u = parse_url(url)
    if u.kind in ("tcpin", "udpin"):
        return f"{u.kind}:{u.host}:{u.port + PORT_STEP * index}"
    return url


def split_sim_args(sim_args: list[str]) -> tuple[str | None, int, list[str]]:
    """(the --home/-L value or None, --seed or 0, the other simulator options)."""
    home, seed, rest, i = None, 0, [], 0
    while i < len(sim_args):
        a = sim_args[i]
        name, eq, value = a.partition("=")
        if name in HOME_OPTIONS + ("--seed",):
            if not eq:
                if i + 1 >= len(sim_args):
                    raise ValueError(f"simulator option {a} needs a value")
                value, i = sim_args[i + 1], i + 1
            if name == "--seed":
                try:
                    seed = int(value)
                except ValueError:
                    raise ValueError(f"--seed {value!r}: an integer") from None
            else:
                home = value
        else:
            rest.append(a)
        i += 1
    return home, seed, rest


def plan(count: int, gcs: list[str], hil_port: int, state_dir: str, sim_args: list[str],
         sysid_start: int | None = None, step: tuple[float, float] | None = None,
         swarm: dict[int, Offset] | None = None) -> list[Vehicle]:
    """Every vehicle's ports, directory, system id and home; ValueError for a fleet that cannot
    start (ids beyond 255, two vehicles on one port). One vehicle without a swarm file is started
    exactly as `uav-gcs up` always started it."""
    start = 1 if sysid_start is None else sysid_start
    check_count(count, start)
    if count == 1 and swarm is None:
        return [Vehicle(0, sysid_start, hil_port, list(gcs), state_dir, list(sim_args))]
    home_text, seed, rest = split_sim_args(sim_args)
    from sitl.locations import Location, resolve
    from sitl.simulator import DEFAULT_HOME
    base = resolve(home_text) if home_text is not None else Location(DEFAULT_HOME, 0.0)
    vehicles = []
    for i, offset in enumerate(layout(count, step or DEFAULT_HOME_OFFSET, swarm)):
        home = spawn(base, offset)
        # another seed each: the same one would give every vehicle the same sensor noise and gusts
        args = [f"--home={home}", f"--seed={seed + i}", *rest]
        directory = state_dir if count == 1 else str(Path(state_dir) / f"vehicle-{start + i}")
        sysid = sysid_start if count == 1 else start + i  # one vehicle keeps its stored id unless told
        vehicles.append(Vehicle(i, sysid, hil_port + PORT_STEP * i, [shifted(u, i) for u in gcs],
                                directory, args, home))
    check_ports(vehicles)
    return vehicles


def check_count(count: int, sysid_start: int) -> None:
    """ValueError for a fleet of no vehicles or with system ids beyond MAVLink's 1-255."""
    if count < 1:
        raise ValueError(f"--count {count}: at least 1")
    if not (1 <= sysid_start and sysid_start + count - 1 <= 255):
        raise ValueError(f"system ids {sysid_start}..{sysid_start + count - 1}: MAVLink ids are 1-255")


def check_ports(vehicles: list[Vehicle]) -> None:
    """ValueError when two of the fleet's listening sockets would take one port, or a shared
    udpout link would send into a vehicle's listening UDP port."""
    bound: dict[tuple[str, int], str] = {}
    targets = []
    for v in vehicles:
        mine = [("udp", v.hil_port, f"vehicle {v.index} HIL link")]
        for url in v.gcs:
            u = parse_url(url)
            if u.kind == "udpout":
                targets.append((u.port, url))
            else:
                mine.append(("tcp" if u.kind == "tcpin" else "udp", u.port, f"vehicle {v.index} {url}"))
        for proto, port, what in mine:
            if (proto, port) in bound:
                raise ValueError(f"{proto} port {port}: both {bound[proto, port]} and {what} "
                                 "(choose another --hil-port or other --gcs ports)")
            bound[proto, port] = what
    for port, url in targets:
        if ("udp", port) in bound:
            raise ValueError(f"{url} sends into {bound['udp', port]}'s port")


def shared_clock(count: int, speedup: str) -> FleetClock | None:
    """The clock a fleet of `count` at `speedup` ("max" or a factor) shares; None for one vehicle."""
    if count < 2:
        return None
    return FleetClock(count, None if str(speedup) == "max" else float(speedup))


class Fleet:
    """One Stack per vehicle of a plan; `stop()` stops every process, `processes` lists them."""

    def __init__(self, vehicles: list[Vehicle], speedup: str = "1", quiet: bool = False,
                 autopilot_args: list[str] | None = None, wait: bool = True) -> None:
        self.vehicles = vehicles
        self.stacks: list[Stack] = []
        self.clock = shared_clock(len(vehicles), speedup)
        clock_args = [] if self.clock is None else ["--clock", self.clock.url]
        try:
            for v in vehicles:
                self.stacks.append(Stack(speedup, v.gcs, v.sim_args + clock_args, v.state_dir, v.hil_port, quiet,
                                         autopilot_args, wait=False, sysid=v.sysid))
            if wait:
                self.wait_ready()
        except BaseException:
            self.stop()
            raise

    @property
    def processes(self) -> list:
        """Every child process (Popen), simulators and autopilots."""
        return [p for s in self.stacks for p in (s.sim, s.autopilot)]

    def wait_ready(self, timeout: float = READY_TIMEOUT_S) -> None:
        """Each vehicle serves a position on its own listening link (they start together)."""
        deadline = time.monotonic() + timeout
        for s in self.stacks:
            s.wait_ready(max(1.0, deadline - time.monotonic()))

    def alive(self) -> bool:
        return all(s.alive() for s in self.stacks)

    def stop(self, timeout: float = 5.0) -> None:
        stop_processes(self.processes, timeout)
        if self.clock is not None:
            self.clock.stop()
            self.clock = None

    def __enter__(self) -> "Fleet":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
