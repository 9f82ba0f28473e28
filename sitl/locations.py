"""Where the simulated aircraft starts: `LAT,LON,ALT[,HEADING]` or a name from a locations file in
ArduPilot SITL's format (`NAME=lat,lon,alt_amsl,heading`, `#` comments), as `sim_vehicle.py -L`
takes them. The built-in table is sitl/data/locations.txt."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from uavmath.geodesy import Home

BUILTIN = Path(__file__).with_name("data") / "locations.txt"


@dataclass(frozen=True)
class Location:
    home: Home
    heading_deg: float = 0.0  # the launch heading, degrees true


def parse_location(text: str, where: str) -> Location:
    """`LAT,LON,ALT[,HEADING]`, every field a finite number in range, or ValueError naming `where`."""
    fields = [f.strip() for f in text.split(",")]
    if len(fields) not in (3, 4):
        raise ValueError(f"{where}: expected LAT,LON,ALT[,HEADING], found {len(fields)} fields in {text!r}")
    try:
        lat, lon, alt, *heading = (float(f) for f in fields)
    except ValueError:
        raise ValueError(f"{where}: expected numbers in LAT,LON,ALT[,HEADING], got {text!r}") from None
    hdg = heading[0] if heading else 0.0
    if not all(math.isfinite(v) for v in (lat, lon, alt, hdg)) or not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise ValueError(f"{where}: latitude in [-90, 90], longitude in [-180, 180], all finite: got {text!r}")
    return Location(Home(lat, lon, alt), hdg % 360.0)


def read_locations(path: Path = BUILTIN) -> dict[str, Location]:
    """Every NAME=... line of a locations file, by name (case kept; lookups ignore case)."""
    out = {}
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, value = line.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"{path}: line {n}: expected NAME=lat,lon,alt,heading, got {line!r}")
        out[name.strip()] = parse_location(value, f"{path}: line {n}")
    return out


def resolve(text: str, locations_file: Path | None = None) -> Location:
    """A location from `LAT,LON,ALT[,HEADING]` or a name in the locations file (any case)."""
    if "," in text:
        return parse_location(text, "home")
    table = read_locations(locations_file or BUILTIN)
    by_name = {k.lower(): v for k, v in table.items()}
    if text.strip().lower() not in by_name:
        raise ValueError(f"home {text!r}: not LAT,LON,ALT[,HEADING] and not a location name "
                         f"(known: {', '.join(sorted(table))})")
    return by_name[text.strip().lower()]


def join_negative_values(argv: list[str], options=("--home",)) -> list[str]:
    """`--home -35.36,149.16,584` as `--home=-35.36,...`: argparse takes a value that starts with
    '-' and is not a plain number for an option, so a home south of the equator was refused."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in options and i + 1 < len(argv) and argv[i + 1][:1] == "-" and argv[i + 1][1:2].isdigit():
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out
