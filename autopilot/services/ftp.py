"""MAVLink FTP (https://mavlink.io/en/services/ftp.html) as ArduPilot serves it, sans I/O.

The one file is ArduPilot's @PARAM/param.pck (`param_pck`): QGroundControl, MAVProxy and Mission
Planner ask for it first and read the whole parameter list in a burst or two instead of one
PARAM_VALUE per parameter. Behaviour follows libraries/GCS_MAVLink/GCS_FTP.cpp:

- Sessions are the client's (its sysid, compid and the session byte of its request), at most
  MAX_SESSIONS; the least recently used is taken over for a new one unless it was active in the
  last SESSION_TIMEOUT_S (NAK NoSessionsAvailable). One open file per session; a session idle
  for SESSION_KILL_S is closed. ResetSessions closes the client's sessions and is always ACKed.
- A reply's seq is the request's + 1; a request repeating the last one (its reply's seq - 1) is
  answered with the same reply again.
- OpenFileRO answers the size estimate (parameters x 12, AP_Filesystem_Param::stat) and, for
  param.pck, sends the banner (ArduPilot's "compatibility with old protocol banner download").
  ReadFile and BurstReadFile read at the request's offset; a burst's packets carry consecutive
  seq numbers, the last one burst_complete, and a read past the end is NAK EndOfFile. ArduPilot
  ends a burst after 2000 packets, paced to the link; here a burst is one datagram, so it ends
  after MAX_BURST_PACKETS and the client asks for the next part.
- NAK codes as GCS_FTP::error gives them: a failing file operation is FailErrno with its errno,
  ENOENT as FileNotFound and EEXIST as FileExists. This vehicle's files are read-only: creating,
  writing, removing or renaming fails with EROFS. TruncateFile and unknown opcodes are NAK Fail
  with ArduPilot's debug STATUSTEXT "Unsupported FTP: N". A request whose size exceeds the
  payload is InvalidDataSize, as is a path whose length does not match its size.
- ListDirectory: the root holds @PARAM (ArduPilot's virtual directories); @PARAM itself cannot
  be listed (AP_Filesystem_Param has no directory listing): FileNotFound.
- The onboard logs are `logs/` at the root, where ArduPilot SITL keeps them (its log directory is
  `logs` in the directory it runs in, which its MAVFTP root lists; on a board it is `APM/LOGS`
  on the SD card): what MAVProxy's `ftp list logs` and QGroundControl's file browser show, as
  `F00000001.BIN\t<size>` and `FLASTLOG.TXT\t<size>` entries, as many as fit in a reply from the
  request's entry offset on. They can be opened, read, burst-read and CRC'd; not changed here.
- CalcFileCRC32: ArduPilot's AP_Filesystem::crc32 (64-byte reads, its CRC-32 with no inversion).

Requests come in through `handle(msg, now)` (decoded FILE_TRANSFER_PROTOCOL for this vehicle,
`now` wall seconds); FILE_TRANSFER_PROTOCOL messages come out; STATUSTEXTs to send are in
`events` as (MAV_SEVERITY, text). Replies (Ack, Nack) from a client are not answered.
"""
from __future__ import annotations

import errno
import struct
import zlib
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..params import Params
from . import firmware, param_pck
from .param_pck import FileError, ParamFile

HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, pad, offset
DATA_SIZE = 239
PAYLOAD_SIZE = HEADER.size + DATA_SIZE
MAX_SESSIONS = 5                 # AP_MAVLINK_FTP_MAX_SESSIONS
SESSION_TIMEOUT_S = 3.0          # FTP_SESSION_TIMEOUT: a session this quiet may be taken over
SESSION_KILL_S = 20.0            # FTP_SESSION_KILL_TIMEOUT: a session this quiet is closed
MAX_BURST_PACKETS = 60           # about 16 kB: one datagram
CRC_READ_SIZE = 64               # AP_Filesystem::crc32's buffer


class Op:
    NONE, TERMINATE_SESSION, RESET_SESSIONS, LIST_DIRECTORY, OPEN_FILE_RO, READ_FILE = 0, 1, 2, 3, 4, 5
    CREATE_FILE, WRITE_FILE, REMOVE_FILE, CREATE_DIRECTORY, REMOVE_DIRECTORY, OPEN_FILE_WO = 6, 7, 8, 9, 10, 11
    TRUNCATE_FILE, RENAME, CALC_FILE_CRC32, BURST_READ_FILE = 12, 13, 14, 15
    ACK, NACK = 128, 129


class Err:
    FAIL, FAIL_ERRNO, INVALID_DATA_SIZE, INVALID_SESSION, NO_SESSIONS_AVAILABLE = 1, 2, 3, 4, 5
    END_OF_FILE, UNKNOWN_COMMAND, FILE_EXISTS, FILE_PROTECTED, FILE_NOT_FOUND = 6, 7, 8, 9, 10


@dataclass
class Packet:
    """One FTP payload (the header's fields and up to DATA_SIZE bytes of data)."""
    seq: int
    session: int
    opcode: int
    size: int = 0
    req_opcode: int = 0
    burst_complete: bool = False
    offset: int = 0
    data: bytes = b""

    @classmethod
    def parse(cls, payload: bytes) -> Packet:
        seq, session, opcode, size, req_opcode, burst, _, offset = HEADER.unpack_from(payload)
        return cls(seq, session, opcode, size, req_opcode, bool(burst), offset, bytes(payload[HEADER.size:PAYLOAD_SIZE]))

    def pack(self) -> bytes:
        head = HEADER.pack(self.seq & 0xFFFF, self.session, self.opcode, self.size, self.req_opcode,
                           1 if self.burst_complete else 0, 0, self.offset & 0xFFFFFFFF)
        return (head + self.data[:DATA_SIZE]).ljust(251, b"\0")

    def path(self) -> str:
        return self.data.split(b"\0", 1)[0].decode("ascii", errors="replace")


def _nak(reply: Packet, error: int, code: int | None = None) -> Packet:
    """GCS_FTP::error: FailErrno carries the errno, except ENOENT and EEXIST, which have codes."""
    if error == Err.FAIL_ERRNO and code == errno.ENOENT:
        error, code = Err.FILE_NOT_FOUND, None
    elif error == Err.FAIL_ERRNO and code == errno.EEXIST:
        error, code = Err.FILE_EXISTS, None
    reply.opcode = Op.NACK
    reply.data = bytes([error] if code is None else [error, code & 0xFF])
    reply.size = len(reply.data)
    return reply


def _name_len_ok(request: Packet) -> bool:
    """GCS_FTP::Session::check_name_len: the size is the path's length (with its NUL or not)."""
    length = len(request.data.split(b"\0", 1)[0][:DATA_SIZE])
    if request.size == 0:
        return False
    return length == request.size or (request.size - length == 1 and request.data[DATA_SIZE - 1:DATA_SIZE] in (b"\0", b""))


def _param_name(path: str) -> str | None:
    """The name under @PARAM/, or None for a path elsewhere."""
    prefix = param_pck.PARAM_DIR + "/"
    return path[len(prefix):] if path.startswith(prefix) else None


def _exists(path: str) -> bool:
    """Is `path` one of the parameter files (for the read-only answers; logs/ paths count too)."""
    if _log_file_name(path) is not None or path.strip("/") == LOGS_DIR:
        return True
    name = _param_name(path)
    return path.rstrip("/") == param_pck.PARAM_DIR or (name is not None and param_pck.is_param_file(name))


def _arduPilot_crc32(data: bytes) -> int:
    """crc_crc32 from 0 with no pre- or post-inversion, as zlib's crc32 inverted at both ends."""
    return ~zlib.crc32(data, 0xFFFFFFFF) & 0xFFFFFFFF


LOGS_DIR = "logs"


def _log_file_name(path: str) -> str | None:
    """The file name under logs/ (with or without a leading /), or None for a path elsewhere."""
    path = path.lstrip("/")
    prefix = LOGS_DIR + "/"
    if not path.startswith(prefix):
        return None
    name = path[len(prefix):]
    return name if name and "/" not in name and name not in (".", "..") else None


class _DiskFile:
    """An open file of the log directory: reads as ParamFile's, FileError on failure."""

    def __init__(self, store, name: str) -> None:
        try:
            self.file = store.open_file(name)
        except OSError as e:
            raise FileError(e.errno or errno.EIO) from None
        self.size = self.file.size

    def read(self, offset: int, size: int) -> bytes:
        try:
            return self.file.read(offset, size)
        except OSError as e:
            raise FileError(e.errno or errno.EIO) from None


@dataclass
class _Session:
    session_id: int = -1
    client: tuple[int, int] = (0, 0)
    file: ParamFile | _DiskFile | None = None
    last_send: float = 0.0  # 0: not active

    def close(self) -> None:
        self.file = None
        self.last_send = 0.0


@dataclass
class FtpServer:
    params: Params
    events: list = field(default_factory=list)
    logs: object = None  # the onboard logs' LogStore (autopilot.log_store), served under logs/

    def __post_init__(self) -> None:
        self._sessions = [_Session() for _ in range(MAX_SESSIONS)]
        self._last: tuple[tuple[int, int], Packet] | None = None  # the last reply, to whom

    # --- the link's entry point ---
    def handle(self, msg, now: float) -> list:
        client = (msg.get_srcSystem(), msg.get_srcComponent())
        payload = bytes(msg.payload)
        if len(payload) < HEADER.size:
            return []
        request = Packet.parse(payload)
        if request.opcode in (Op.ACK, Op.NACK):  # a reply, not a request: eaten, as ArduPilot
            return []
        return [self._message(client, p) for p in self._replies(client, request, now)]

    def _message(self, client: tuple[int, int], packet: Packet):
        return mavlink.MAVLink_file_transfer_protocol_message(0, client[0], client[1], list(packet.pack()))

    def _replies(self, client, request: Packet, now: float) -> list[Packet]:
        self._kill_idle(now)
        if request.opcode == Op.RESET_SESSIONS:
            for s in self._sessions:
                if s.client == client:
                    s.close()
            return [self._remember(client, self._reply_to(request, Op.ACK))]
        session = self._session_for(client, request.session, now)
        if session is None:
            return [self._remember(client, _nak(self._reply_to(request), Err.NO_SESSIONS_AVAILABLE))]
        last = self._last
        if (last is not None and last[0] == client and last[1].session == request.session
                and (request.seq + 1) & 0xFFFF == last[1].seq and last[1].data[:1] != bytes([Err.NO_SESSIONS_AVAILABLE])):
            session.last_send = now
            return [last[1]]  # the client lost our reply: the same again
        replies = self._handle(session, request, now)
        for r in replies:
            session.last_send = 0.0 if r.req_opcode == Op.TERMINATE_SESSION else now
        self._remember(client, replies[-1])
        return replies

    def _remember(self, client, reply: Packet) -> Packet:
        self._last = (client, reply)
        return reply

    def _kill_idle(self, now: float) -> None:
        for s in self._sessions:
            if s.last_send and now - s.last_send > SESSION_KILL_S:
                s.close()

    def _session_for(self, client, session_id: int, now: float) -> _Session | None:
        for s in self._sessions:
            if s.client == client and s.session_id == session_id:
                return s
        oldest = max(self._sessions, key=lambda s: now - s.last_send if s.last_send else float("inf"))
        if oldest.last_send and now - oldest.last_send < SESSION_TIMEOUT_S:
            return None
        oldest.close()
        oldest.session_id, oldest.client = session_id, client
        return oldest

    @staticmethod
    def _reply_to(request: Packet, opcode: int = Op.ACK) -> Packet:
        return Packet(request.seq + 1, request.session, opcode, req_opcode=request.opcode)

    # --- one request on its session ---
    def _handle(self, session: _Session, request: Packet, now: float) -> list[Packet]:
        reply = self._reply_to(request)
        if request.size > DATA_SIZE:
            return [_nak(reply, Err.INVALID_DATA_SIZE)]
        op = request.opcode
        if op == Op.NONE:
            return [reply]
        if op == Op.TERMINATE_SESSION:
            session.close()
            return [reply]
        if op == Op.BURST_READ_FILE:
            return self._burst_read(session, request, reply)
        handler = {
            Op.LIST_DIRECTORY: self._list_directory, Op.OPEN_FILE_RO: self._open_read_only,
            Op.READ_FILE: self._read, Op.CALC_FILE_CRC32: self._crc32, Op.WRITE_FILE: self._write,
            Op.CREATE_FILE: self._open_for_writing, Op.OPEN_FILE_WO: self._open_for_writing,
            Op.CREATE_DIRECTORY: self._create_directory, Op.REMOVE_FILE: self._remove,
            Op.REMOVE_DIRECTORY: self._remove, Op.RENAME: self._rename,
        }.get(op)
        if handler is None:  # TruncateFile and what the protocol does not have
            self.events.append((mavlink.MAV_SEVERITY_DEBUG, f"Unsupported FTP: {op}"))
            return [_nak(reply, Err.FAIL)]
        return [handler(session, request, reply, now)]

    def _open_read_only(self, session: _Session, request: Packet, reply: Packet, now: float) -> Packet:
        if session.file is not None and now - session.last_send > SESSION_TIMEOUT_S:
            session.close()  # the client gave up on the open's reply: let it open again
        if session.file is not None:
            return _nak(reply, Err.FAIL)
        if not _name_len_ok(request):
            return _nak(reply, Err.INVALID_DATA_SIZE)
        path = request.path()
        log_file = self._log_file(path)
        if log_file is not None:
            try:
                session.file = _DiskFile(self.logs, log_file)
            except FileError as e:
                return _nak(reply, Err.FAIL_ERRNO, e.errno)
            reply.data, reply.size = struct.pack("<I", session.file.size & 0xFFFFFFFF), 4
            return reply
        name = _param_name(path)
        if name is None or not param_pck.is_param_file(name):
            return _nak(reply, Err.FAIL_ERRNO, errno.ENOENT)
        try:
            session.file = ParamFile(self.params, name)
        except FileError as e:
            return _nak(reply, Err.FAIL_ERRNO, e.errno)
        reply.data, reply.size = struct.pack("<I", param_pck.estimated_size()), 4
        if path.startswith(f"{param_pck.PARAM_DIR}/{param_pck.FILE_NAME}"):
            self.events += [(mavlink.MAV_SEVERITY_INFO, line) for line in firmware.banner()]
        return reply

    def _read(self, session: _Session, request: Packet, reply: Packet, now: float) -> Packet:
        if session.file is None:
            return _nak(reply, Err.FILE_NOT_FOUND)
        try:
            data = session.file.read(request.offset, min(DATA_SIZE, request.size))
        except FileError as e:
            return _nak(reply, Err.FAIL_ERRNO, e.errno)
        if not data:
            return _nak(reply, Err.END_OF_FILE)
        reply.offset, reply.data, reply.size = request.offset, data, len(data)
        return reply

    def _burst_read(self, session: _Session, request: Packet, reply: Packet) -> list[Packet]:
        if session.file is None:
            return [_nak(reply, Err.FILE_NOT_FOUND)]
        max_read = request.size or DATA_SIZE
        out = []
        offset, seq = request.offset, reply.seq
        for i in range(MAX_BURST_PACKETS):
            try:
                data = session.file.read(offset, min(DATA_SIZE, max_read))
            except FileError as e:
                out.append(_nak(Packet(seq, request.session, 0, req_opcode=request.opcode, offset=offset),
                                Err.FAIL_ERRNO, e.errno))
                break
            if not data:
                out.append(_nak(Packet(seq, request.session, 0, req_opcode=request.opcode, offset=offset),
                                Err.END_OF_FILE))
                break
            last = len(data) < max_read or i == MAX_BURST_PACKETS - 1
            out.append(Packet(seq, request.session, Op.ACK, len(data), request.opcode, last, offset, data))
            offset += len(data)
            seq += 1
        return out

    def _crc32(self, session: _Session, request: Packet, reply: Packet, now: float) -> Packet:
        if not _name_len_ok(request):
            return _nak(reply, Err.INVALID_DATA_SIZE)
        log_file = self._log_file(request.path())
        name = _param_name(request.path())
        if log_file is None and (name is None or not param_pck.is_param_file(name)):
            return _nak(reply, Err.FAIL_ERRNO, errno.ENOENT)
        try:
            handle = _DiskFile(self.logs, log_file) if log_file is not None else ParamFile(self.params, name)
            data, offset = b"", 0
            while chunk := handle.read(offset, CRC_READ_SIZE):
                data, offset = data + chunk, offset + len(chunk)
        except FileError as e:
            return _nak(reply, Err.FAIL_ERRNO, e.errno)
        reply.data, reply.size = struct.pack("<I", _arduPilot_crc32(data)), 4
        return reply

    def _list_directory(self, session: _Session, request: Packet, reply: Packet, now: float) -> Packet:
        reply.offset = request.offset
        if not _name_len_ok(request):
            return _nak(reply, Err.INVALID_DATA_SIZE)
        path = request.path()
        if len(path) > 1:
            path = path.rstrip("/") or "/"
        if path in ("/", ""):
            entries = [f"D{param_pck.PARAM_DIR}\0".encode()]
            if self.logs is not None:
                entries.append(f"D{LOGS_DIR}\0".encode())
        elif self.logs is not None and path.lstrip("/") == LOGS_DIR:
            entries = self._log_entries()
        else:
            return _nak(reply, Err.FAIL_ERRNO, errno.ENOENT)
        entries = entries[request.offset:]
        if not entries:
            return _nak(reply, Err.END_OF_FILE)
        data = b""
        for entry in entries:  # as many whole entries as fit
            if len(data) + len(entry) > DATA_SIZE:
                break
            data += entry
        reply.data = data
        reply.size = len(reply.data)
        return reply

    # --- the onboard logs ---
    def _log_file(self, path: str) -> str | None:
        """The name of the file a logs/ path names, if it is there (a log or LASTLOG.TXT)."""
        name = _log_file_name(path)
        if self.logs is None or name is None:
            return None
        return name if name in dict(self.logs.files()) else None

    def _log_entries(self) -> list[bytes]:
        """logs/ as ArduPilot lists a directory: F<name>\\t<size> per file, sorted by name."""
        return [f"F{name}\t{size}\0".encode() for name, size in self.logs.files()]

    # --- this vehicle's files are read-only ---
    def _open_for_writing(self, session: _Session, request: Packet, reply: Packet, now: float) -> Packet:
        if session.file is not None:
            return _nak(reply, Err.FAIL)
        if not _name_len_ok(request):
            return _nak(reply, Err.INVALID_DATA_SIZE)
        return _nak(reply, Err.FAIL_ERRNO, errno.EROFS)

    def _write(self, session: _Session, request: Packet, reply: Packet, now: float) -> Packet:
        # no file is ever open for writing: as ArduPilot's with no file, or one open for reading
        return _nak(reply, Err.FILE_NOT_FOUND if session.file is None else Err.FAIL)

    def _create_directory(self, session: _Session, request: Packet, reply: Packet, now: float) -> Packet:
        if not _name_len_ok(request):
            return _nak(reply, Err.INVALID_DATA_SIZE)
        return _nak(reply, Err.FAIL_ERRNO, errno.EEXIST if _exists(request.path()) else errno.EROFS)

    def _remove(self, session: _Session, request: Packet, reply: Packet, now: float) -> Packet:
        if not _name_len_ok(request):
            return _nak(reply, Err.INVALID_DATA_SIZE)
        return _nak(reply, Err.FAIL_ERRNO, errno.EROFS if _exists(request.path()) else errno.ENOENT)

    def _rename(self, session: _Session, request: Packet, reply: Packet, now: float) -> Packet:
        names = request.data[:request.size].split(b"\0")
        if request.size == 0 or len(names) < 2 or not names[0] or not names[1]:
            return _nak(reply, Err.INVALID_DATA_SIZE)
        source = names[0].decode("ascii", errors="replace")
        return _nak(reply, Err.FAIL_ERRNO, errno.EROFS if _exists(source) else errno.ENOENT)
