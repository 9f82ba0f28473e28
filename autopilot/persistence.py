"""Files the vehicle keeps across restarts: its parameters and its plans, written atomically.

- `atomic_write` writes a temporary file in the same directory, fsyncs it, renames it over the
  target (os.replace) and fsyncs the directory: a process killed at any moment leaves either the
  complete previous file or the complete new one, never a mix. A write killed before the rename
  may leave a `.NAME.*.tmp` file beside the target; it is never read.
- Parameters: only values that differ from the defaults are saved, one `NAME VALUE` line each
  (MAVProxy's format) in `params.TABLE` order, values written so they read back exactly.
  Loading also accepts QGroundControl's files (`sysid compid NAME VALUE type`, tab separated,
  `#` header lines) and MAVProxy/Mission Planner files (`NAME VALUE` or `NAME,VALUE`, `#`
  comments); the format is told by the column count of the first parameter line, and every
  other line must have the same count.
- A file that is there but is not right (unreadable, not UTF-8, a line that does not parse, an
  unknown name, a value out of range, NaN) is refused whole with StoreError naming the file and
  the line: nothing of it is applied, and the caller starts on defaults and says so. A missing
  file is not an error: it means defaults (or empty plans).
- `parse_param_lines` / `parse_param_file` check only the syntax, not the names or ranges, so
  the ground tools can reuse them for `param load` of files from other vehicles.
"""
from __future__ import annotations

import json
import math
import os
import re
import stat
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Mapping

from autopilot.params import BY_NAME, RENAMED, RENAMED_SINCE, TABLE, ParamError, Params

if TYPE_CHECKING:  # mission imports pymavlink, which is slow: only the plan functions need it
    from autopilot.mission import PlanStore


_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,15}")
_NUMBER_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NONFINITE_RE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
_INT_RE = re.compile(r"\d+")
_SPLIT_RE = re.compile(r"[\s,]+")


class StoreError(ValueError):
    """A stored file that is there but cannot be used; the message names the file (and line)."""


# --- files ---------------------------------------------------------------------------------

def atomic_write(path: Path, text: str, mode: int | None = None) -> None:
    """Replace `path` with `text` (UTF-8) so that no crash can leave a partial file. `mode`:
    the new file's permissions (default: the old file's, or 0644); the temporary file is 0600
    from its creation, so a secret is never readable by others, even for a moment."""
    path = Path(path)
    directory = path.parent
    data = text.encode("utf-8")
    if mode is None:
        try:
            mode = stat.S_IMODE(os.stat(path).st_mode)
        except FileNotFoundError:
            mode = 0o644
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), mode)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    _fsync_dir(directory)


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return  # platforms without directory handles
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _read_bytes(path: Path) -> bytes | None:
    """The file's bytes, None if it does not exist, StoreError naming it if it cannot be read."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as e:
        raise StoreError(f"{path}: cannot read: {e.strerror or e}") from None


def _read_text(path: Path) -> str | None:
    """The file's text, None if it does not exist, StoreError if it cannot be read as UTF-8."""
    data = _read_bytes(path)
    if data is None:
        return None
    try:
        return data.decode("utf-8-sig")  # a BOM from a Windows editor is not part of the text
    except UnicodeDecodeError as e:
        raise StoreError(f"{path}: not UTF-8 text (byte {e.start})") from None


# --- parameter files -----------------------------------------------------------------------

@dataclass(frozen=True)
class ParamLine:
    lineno: int  # 1-based, in the file's text
    name: str
    value: float


def parse_param_lines(text: str, source: str) -> list[ParamLine]:
    """Every `NAME VALUE` of a MAVProxy / Mission Planner / QGC parameter file, in file order,
    duplicates included. Syntax only: StoreError "source:line: why" on the first bad line."""
    out: list[ParamLine] = []
    columns: tuple[int, int] | None = None  # (count, line) of the first parameter line
    text = text.removeprefix("\ufeff")

    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue

        def fail(why: str):
            raise StoreError(f"{source}:{lineno}: {why}: {raw.strip()!r}")

        cols = [c for c in _SPLIT_RE.split(line) if c]
        if len(cols) not in (2, 5):
            fail("expected 'NAME VALUE' or QGC 'sysid compid NAME VALUE type'")
        if columns is None:
            columns = (len(cols), lineno)
        elif len(cols) != columns[0]:
            fail(f"{len(cols)} columns where line {columns[1]} had {columns[0]}")
        if len(cols) == 5:
            sysid, compid, name, value, ptype = cols
            for label, v, lo, hi in (("system id", sysid, 0, 255), ("component id", compid, 0, 255),
                                     ("parameter type", ptype, 1, 10)):
                if not _INT_RE.fullmatch(v) or not lo <= int(v) <= hi:
                    fail(f"{label} {v!r} is not an integer in [{lo}, {hi}]")
        else:
            name, value = cols
        if not _NAME_RE.fullmatch(name):
            fail(f"{name!r} is not a parameter name (letters, digits, '_', at most 16)")
        if _NONFINITE_RE.fullmatch(value):
            fail(f"{name}: {value} is not a finite number")
        if not _NUMBER_RE.fullmatch(value):
            fail(f"{name}: {value!r} is not a number")
        v = float(value)
        if not math.isfinite(v):  # e.g. 1e999
            fail(f"{name}: {value} is not a finite number")
        out.append(ParamLine(lineno, name, v))
    return out


def parse_param_file(text: str, source: str) -> dict[str, float]:
    """name -> value of a parameter file (the last line wins for a repeated name); syntax only."""
    return {pl.name: pl.value for pl in parse_param_lines(text, source)}


def _order(values: Mapping[str, float]) -> list[str]:
    known = [p.name for p in TABLE if p.name in values]
    return known + sorted(n for n in values if n not in BY_NAME)


def _format_value(name: str, value: float) -> str:
    v = float(value)
    p = BY_NAME.get(name)
    if p is not None and p.integer and v == int(v):
        return str(int(v))
    return repr(v)  # shortest text that reads back as the same float


def format_param_file(values: Mapping[str, float], style: str = "mavproxy", sysid: int = 1,
                      compid: int = 1, comment: str | None = None) -> str:
    """A parameter file parse_param_file reads back to `values`: known names in TABLE order,
    others after them sorted. style "mavproxy": `NAME VALUE` lines; "qgc": QGroundControl's
    tab-separated `sysid compid NAME VALUE type` with its header. `comment` adds header lines."""
    if style not in ("mavproxy", "qgc"):
        raise ValueError(f"style must be 'mavproxy' or 'qgc', got {style!r}")
    for label, v in (("sysid", sysid), ("compid", compid)):
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 255:
            raise ValueError(f"{label} must be an integer in [0, 255], got {v!r}")
    for name, value in values.items():
        if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
            raise StoreError(f"cannot write parameter name {name!r}")
        try:
            finite = math.isfinite(float(value))
        except (TypeError, ValueError):
            finite = False
        if not finite:
            raise StoreError(f"cannot write {name} = {value!r}: not a finite number")

    extra = [f"# {c}".rstrip() for c in (comment.splitlines() if comment else [])]
    if style == "mavproxy":
        lines = ["# uav-sitl parameters (MAVProxy format: NAME VALUE)", *extra]
        lines += [f"{n:<16} {_format_value(n, values[n])}" for n in _order(values)]
    else:
        from autopilot.services.param_service import mav_param_type  # (pymavlink: only QGC files need it)
        lines = [f"# Onboard parameters for Vehicle {sysid}", "#", "# Stack: ArduPilot",
                 "# Vehicle: Fixed Wing", *extra, "#", "# Vehicle-Id Component-Id Name Value Type"]
        for n in _order(values):
            lines.append(f"{sysid}\t{compid}\t{n}\t{_format_value(n, values[n])}\t{mav_param_type(n)}")
    return "\n".join(lines) + "\n"


def save_params(path, params: Params) -> None:
    """Write the values of `params` that differ from the defaults, atomically."""
    changed = {n: v for n, v in params.items() if v != BY_NAME[n].default}
    atomic_write(Path(path), format_param_file(
        changed, "mavproxy", comment="only values that differ from the defaults; the rest are defaults"))


def load_params(path) -> tuple[Params, list[str]]:
    """Defaults plus the file's values, and warnings (a name given twice: the later line wins).
    Missing file: defaults, no warning. Anything wrong in the file: StoreError "file:line: why",
    nothing applied."""
    path = Path(path)
    text = _read_text(path)
    if text is None:
        return Params(), []
    checker = Params()
    values: dict[str, float] = {}
    first_line: dict[str, int] = {}
    warnings: list[str] = []
    for pl in parse_param_lines(text, str(path)):
        if pl.name in RENAMED:
            new = RENAMED[pl.name]
            since = RENAMED_SINCE.get(pl.name, "ArduPlane 4.5")
            warnings.append(f"{path}:{pl.lineno}: {pl.name} is {new} since {since}: read as {new}")
            pl = replace(pl, name=new)
        try:
            values[pl.name] = checker.check(pl.name, pl.value)
        except ParamError as e:
            raise StoreError(f"{path}:{pl.lineno}: {e}") from None
        if pl.name in first_line:
            warnings.append(f"{path}:{pl.lineno}: {pl.name} is also on line {first_line[pl.name]};"
                            f" the value of line {pl.lineno} is used")
        else:
            first_line[pl.name] = pl.lineno
    return Params(values), warnings


# --- signing key ---------------------------------------------------------------------------

def load_signing_key(path) -> bytes | None:
    """The key in a key file (32 raw bytes, 64 hex digits or a passphrase); None when there is no
    file; StoreError naming the file when it cannot be used."""
    from autopilot.services.signing import SigningKeyError, parse_key

    path = Path(path)
    data = _read_bytes(path)
    if data is None:
        return None
    try:
        return parse_key(data, str(path))
    except SigningKeyError as e:
        raise StoreError(str(e)) from None


def save_signing_key(path, key: bytes | None) -> None:
    """Store a key as hex, readable by its owner only (0600), atomically; None removes the file."""
    path = Path(path)
    if key is None:
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        _fsync_dir(path.parent)
        return
    atomic_write(path, key.hex() + "\n", mode=0o600)


def save_signing_state(path, snapshot: dict) -> None:
    """The signing timestamp and replay table (Signing.snapshot), owner-only, atomically."""
    atomic_write(Path(path), json.dumps(snapshot) + "\n", mode=0o600)


def load_signing_state(path) -> dict | None:
    """A saved Signing.snapshot; None when there is none; StoreError naming the file when it is not
    JSON (its fields are Signing.restore's to judge)."""
    text = _read_text(Path(path))
    if text is None:
        return None
    try:
        return json.loads(text)
    except ValueError as e:
        raise StoreError(f"{path}: not JSON ({e})") from None


# --- plans ---------------------------------------------------------------------------------

def save_plans(path, plans: "PlanStore") -> None:
    atomic_write(Path(path), plans.to_json() + "\n")


def load_plans(path, max_items: Mapping[int, int] | None = None) -> "PlanStore":
    """The stored plans; missing file: an empty store; corrupt: StoreError naming the file."""
    from autopilot.mission import PlanStore

    path = Path(path)
    text = _read_text(path)
    if text is None:
        return PlanStore(max_items)
    try:
        return PlanStore.from_json(text, str(path), max_items)
    except Exception as e:  # a corrupt file must come out as StoreError, whatever broke
        msg = str(e) if isinstance(e, ValueError) else f"{type(e).__name__}: {e}"
        raise StoreError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None
