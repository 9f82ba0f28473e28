"""Who this vehicle says it is: the ArduPlane release whose behaviour it emulates, and itself.

Ground stations pick parameter metadata, mode tables and name remaps by the ArduPlane version in
AUTOPILOT_VERSION, so that is ArduPlane's (FIRMWARE_VERSION 4,5,7,OFFICIAL in ArduPlane/version.h
of that release). This project's own version goes beside it, as ArduPilot puts its git hash beside
its version: in flight_custom_version and in the banner's second line.

ArduPilot's GIT_VERSION is written into the binary when it is built. This project has no build
step that could record its git hash (an editable install copies nothing), and the autopilot reads
no file but those named on its command line (tests/test_security.py), so the hash is the fixed
NO_GIT_HASH; GIT_HASH is where a build step would put the real one. The project's version comes
from its installed metadata, read once at import, before any link is served.
"""
from __future__ import annotations

import hashlib
from importlib import metadata

from pymavlink.dialects.v20 import ardupilotmega as mavlink

EMULATED = (4, 5, 7)                                    # ArduPlane V4.5.7
FIRMWARE_TYPE = mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL  # 255
NO_GIT_HASH = "00000000"   # 8 hex digits, as GIT_VERSION: none known
GIT_HASH = NO_GIT_HASH
PROJECT = "uav-sitl"
PROJECT_WHAT = "Wang et al. flying wing SITL"


def _installed_version() -> str:
    try:
        return metadata.version(PROJECT)
    except metadata.PackageNotFoundError:
        return "unknown"


PROJECT_VERSION = _installed_version()


def flight_sw_version() -> int:
    """ArduPilot's encoding (GCS_MAVLINK::send_autopilot_version): major, minor, patch, type."""
    major, minor, patch = EMULATED
    return (major << 24) | (minor << 16) | (patch << 8) | FIRMWARE_TYPE


def git_hash() -> str:
    return GIT_HASH


def firmware_string() -> str:
    """THISFIRMWARE " (" GIT_VERSION ")", ArduPilot's fw_string: the banner's first line."""
    major, minor, patch = EMULATED
    return f"ArduPlane V{major}.{minor}.{patch} ({git_hash()})"


def banner() -> list[str]:
    """What ArduPilot's send_banner says, in order: the firmware string, then (where ArduPilot
    names its middleware and OS) this project and its version."""
    return [firmware_string(), f"{PROJECT} {PROJECT_VERSION}: {PROJECT_WHAT}"]


def custom_version() -> list[int]:
    """flight_custom_version: the 8 ASCII bytes of the git hash, as ArduPilot copies fw_hash_str."""
    return list(git_hash().encode("ascii")[:8].ljust(8, b"\0"))


def uid(sysid: int) -> int:
    """A stable, non-zero 64-bit id per system id (ArduPilot SITL leaves uid 0 and has no board
    id for uid2; a ground station telling two simulated vehicles apart needs one)."""
    digest = hashlib.sha256(f"{PROJECT}/{int(sysid)}".encode()).digest()
    return int.from_bytes(digest[:8], "little") or 1
