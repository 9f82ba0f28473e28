"""The onboard log directory, as ArduPilot's AP_Logger_File keeps it.

Logs are `NNNNNNNN.BIN` (the log number, eight digits) in one directory (ArduPilot SITL's `logs/`
beside its parameters; `APM/LOGS` on a board's SD card), and `LASTLOG.TXT` holds the number of
the newest ("N\\r\\n"). A new log takes the next number, or reuses the newest when it is empty;
after LOG_MAX_FILES (500) the numbers wrap to 1. Ground stations name logs by list entry,
1..num_logs from the oldest: `log_number(entry)` maps one to the other as ArduPilot's
log_num_from_list_entry does. Erasing removes every log file and LASTLOG.TXT.

File I/O only (no MAVLink, no clock): the services and the flight logger call it.
"""
from __future__ import annotations

import os
from pathlib import Path

MAX_LOGS = 500  # LOG_MAX_FILES' default
LASTLOG = "LASTLOG.TXT"


def log_name(num: int) -> str:
    return f"{num:08d}.BIN"


class LogStore:
    def __init__(self, directory: Path | str, max_logs: int = MAX_LOGS) -> None:
        self.dir = Path(directory)
        self.max_logs = max_logs
        self.writing: int | None = None  # the log number being written, if any

    def path(self, num: int) -> Path:
        return self.dir / log_name(num)

    # --- what is there ---
    def last_log(self) -> int:
        """LASTLOG.TXT's number (its leading digits, as strtol reads them); 0 without one."""
        try:
            text = (self.dir / LASTLOG).read_text("ascii", errors="replace")
        except OSError:
            return 0
        digits = ""
        for ch in text.lstrip():
            if not ch.isdigit():
                break
            digits += ch
        return int(digits) if digits else 0

    def numbers(self) -> list[int]:
        """The log numbers of the .BIN files in the directory, sorted."""
        try:
            names = os.listdir(self.dir)
        except OSError:
            return []
        out = []
        for name in names:
            if len(name) >= 5 and name.endswith(".BIN"):
                digits = name[:-4]
                if digits.isdigit() and 0 < int(digits) <= self.max_logs:
                    out.append(int(digits))
        return sorted(out)

    def num_logs(self) -> int:
        """AP_Logger_File::get_num_logs: up to the newest, plus the older ones above it once the
        numbers have wrapped."""
        if not self.dir.is_dir():
            return 0
        high = self.last_log()
        above = [n for n in self.numbers() if n > high]
        return high + ((self.max_logs - min(above)) + 1 if above else 0)

    def oldest(self) -> int:
        """AP_Logger_File::find_oldest_log: the first log after the newest when wrapped, else the lowest."""
        last = self.last_log()
        if last == 0:
            return 0
        nums = self.numbers()
        if not nums:
            return 0
        above = [n for n in nums if n > last]
        return min(above) if above else min(nums)

    def log_number(self, entry: int) -> int:
        """The log number of list entry `entry` (1 = the oldest); 0 for none."""
        oldest = self.oldest()
        if oldest == 0:
            return 0
        num = oldest + entry - 1
        return num - self.max_logs if num > self.max_logs else num

    def info(self, entry: int) -> tuple[int, int]:
        """(size in bytes, modification time in UTC seconds) of a list entry; (0, 0) for none."""
        num = self.log_number(entry)
        if num == 0:
            return 0, 0
        try:
            st = os.stat(self.path(num))
        except OSError:
            return 0, 0
        return st.st_size, int(st.st_mtime)

    def read(self, entry: int, offset: int, count: int) -> bytes:
        num = self.log_number(entry)
        if num == 0:
            return b""
        try:
            with open(self.path(num), "rb") as f:
                f.seek(offset)
                return f.read(count)
        except OSError:
            return b""

    def files(self) -> list[tuple[str, int]]:
        """(name, size) of every file in the directory, sorted by name (for a MAVFTP listing)."""
        try:
            entries = sorted(os.scandir(self.dir), key=lambda e: e.name)
        except OSError:
            return []
        out = []
        for e in entries:
            try:
                if e.is_file():
                    out.append((e.name, e.stat().st_size))
            except OSError:
                pass
        return out

    def open_file(self, name: str) -> "OpenFile":
        """A file of the directory (by a name `files` lists) open for reading; OSError if not."""
        if name not in dict(self.files()):
            raise FileNotFoundError(2, "No such file", name)
        return OpenFile(self.dir / name)

    # --- changing it ---
    def new_log(self):
        """Open the next log for writing: (its number, a binary file object). LASTLOG.TXT names it."""
        self.dir.mkdir(parents=True, exist_ok=True)
        num = self.last_log()
        try:
            empty = num > 0 and self.path(num).stat().st_size == 0
        except OSError:
            empty = True  # named but not there: reuse the number (AP_Logger_File: size 0)
        if num == 0 or not empty:
            num += 1
        if num > self.max_logs:
            num = 1
        f = open(self.path(num), "wb")
        (self.dir / LASTLOG).write_text(f"{num}\r\n", "ascii")
        self.writing = num
        return num, f

    def erase_all(self) -> None:
        """Every log file and LASTLOG.TXT (AP_Logger_File::EraseAll, erase_next)."""
        for num in self.numbers():
            try:
                self.path(num).unlink()
            except OSError:
                pass
        try:
            (self.dir / LASTLOG).unlink()
        except OSError:
            pass


class OpenFile:
    """A file open for reading: its size when opened and reads at an offset."""

    def __init__(self, path: Path) -> None:
        self.handle = open(path, "rb")
        self.size = os.fstat(self.handle.fileno()).st_size

    def read(self, offset: int, size: int) -> bytes:
        self.handle.seek(offset)
        return self.handle.read(size)
