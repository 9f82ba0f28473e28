"""MAVLink 2 signing for the ground-station links, sans I/O: one key, one replay table, one policy.

https://mavlink.io/en/guide/message_signing.html. pymavlink does the framing (it signs what the
sessions pack and calls back for frames it cannot accept); this module decides:

- Key: 32 bytes. A key file holds exactly 32 raw bytes, or 64 hex digits, or else a passphrase
  (its first line) hashed with SHA-256, as MAVProxy's `signing setup PASSPHRASE` does. An
  all-zero key is refused (it means "signing off" in SETUP_SIGNING).
- One `Signing` for every link (ArduPilot shares its signing_streams the same way): a frame
  captured on one connection and replayed on another, even from a new UDP port, is a replay.
- Incoming signed frames: the signature is checked *before* the timestamp is believed.
  (pymavlink's own check records the stream timestamp first, so one forged frame with a huge
  timestamp would lock the real ground station out as "replays"; `attach` replaces it.)
  A stream's timestamps must increase; a new stream may start at most 60 s behind our clock.
- With a key, unsigned and wrongly signed frames are refused and counted, except the read-only
  requests in ALLOWED_UNSIGNED (so a display without the key still gets heartbeats, telemetry,
  parameters and the mission) and RADIO_STATUS, as ArduPilot accepts it. An unsigned
  HEARTBEAT does not count for the ground-station failsafe (gcs.py).
- SETUP_SIGNING (`setup_request`) only from a validly signed frame: it rotates the key or, with an
  all-zero key, turns signing off. Without a key it is refused: ArduPilot takes the first key
  only over USB (physical access), and a loopback port is open to every process on the machine,
  so the first key comes from the operator (`--signing-key FILE`, or STATE_DIR/signing.key). A
  key given on the command line is never changed over MAVLink.
- Timestamps are 10 us units since 2015-01-01; ours follows the wall clock handed in (`advance`).
"""
from __future__ import annotations

import hashlib
import hmac
import re
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

EPOCH_2015_UNIX_S = 1420070400
KEY_LEN = 32
NEW_STREAM_WINDOW = 60 * 100_000        # 60 s in 10 us units, as pymavlink and the C library
MAX_STREAMS = 256                       # replay table entries (only validly signed streams add)
MAX_TIMESTAMP = 2**48 - 1               # the wire's 48 bits (pymavlink cannot pack more)

ALLOWED_UNSIGNED = frozenset({
    mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO,
    mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST, mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST,
})
_HEX_KEY = re.compile(r"[0-9a-fA-F]{64}")


class SigningKeyError(ValueError):
    """A key (file) that cannot be used; the message names the source."""


def signing_timestamp(unix_s: float) -> int:
    """MAVLink's signing timestamp for a Unix time."""
    return int(max(0.0, unix_s - EPOCH_2015_UNIX_S) * 100_000)


def key_from_passphrase(passphrase: str) -> bytes:
    """MAVProxy's `signing setup PASSPHRASE` key."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def parse_key(data: bytes, source: str) -> bytes:
    """The 32-byte key a key file's bytes stand for (see the module's docstring)."""
    if len(data) == KEY_LEN:
        key = bytes(data)
    else:
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise SigningKeyError(f"{source}: neither 32 raw bytes, 64 hex digits nor a UTF-8 passphrase") from None
        stripped = text.strip()
        if _HEX_KEY.fullmatch(stripped):
            key = bytes.fromhex(stripped)
        else:
            lines = text.splitlines()
            passphrase = lines[0].strip() if lines else ""
            if not passphrase:
                raise SigningKeyError(f"{source}: empty (no key, no passphrase)")
            key = key_from_passphrase(passphrase)
    if key == bytes(KEY_LEN):
        raise SigningKeyError(f"{source}: an all-zero key means signing off; remove the key instead")
    return key


@dataclass
class SetupResult:
    ok: bool
    reason: str
    key: bytes | None = None      # the new key (None: signing off) when ok
    timestamp: int = 0


@dataclass
class Counts:
    signed: int = 0               # validly signed frames accepted
    unsigned_accepted: int = 0    # read-only frames accepted without a (valid) signature
    refused_unsigned: int = 0
    refused_bad_signature: int = 0
    refused_replay: int = 0
    refused_types: dict[str, int] = field(default_factory=dict)

    @property
    def refused(self) -> int:
        return self.refused_unsigned + self.refused_bad_signature + self.refused_replay


class Signing:
    def __init__(self, key: bytes | None, unix_now: float, mono_now: float, fixed: bool = False,
                 link_id: int = 0) -> None:
        """`fixed`: the key came from the command line and is not to be changed over MAVLink.
        `unix_now`/`mono_now`: wall clock and monotonic clock at the same instant, so `advance`
        can follow the wall clock from monotonic time."""
        self.state = mavlink.MAVLinkSigning()  # shared by every link's pymavlink MAVLink object
        self.state.link_id = link_id
        self.state.allow_unsigned_callback = self._allow_unsigned
        self.fixed = fixed
        self.counts = Counts()
        self._verdict: str | None = None  # why the frame being decoded failed its check
        self._unix0, self._mono0 = unix_now, mono_now
        self.state.timestamp = signing_timestamp(unix_now)
        self.set_key(key)

    @property
    def enabled(self) -> bool:
        return self.state.secret_key is not None

    def set_key(self, key: bytes | None, timestamp: int = 0) -> None:
        if key is not None and (len(key) != KEY_LEN or key == bytes(KEY_LEN)):
            raise SigningKeyError("a signing key is 32 bytes, not all zero")
        if key != self.state.secret_key:  # the same key again must not forget what was seen:
            self.state.stream_timestamps.clear()  # that would accept the last minute's frames again
        self.state.secret_key = bytes(key) if key is not None else None
        self.state.sign_outgoing = key is not None
        self.state.timestamp = max(self.state.timestamp, min(int(timestamp), MAX_TIMESTAMP))

    def attach(self, mav) -> None:
        """Make a pymavlink MAVLink object (one link's) sign and check with this key and table."""
        mav.signing = self.state
        mav.check_signature = self._check

    def advance(self, mono_now: float) -> None:
        """Keep our timestamp at least at the wall clock (it also counts up per signed frame)."""
        now = signing_timestamp(self._unix0 + (mono_now - self._mono0))
        if now > self.state.timestamp:
            self.state.timestamp = now

    # --- pymavlink's hooks -------------------------------------------------------------------
    def _check(self, msgbuf, src_system: int, src_component: int) -> bool:
        st = self.state
        digest = hashlib.sha256(st.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            self._verdict = "bad_signature"
            return False
        link_id = msgbuf[-13]
        timestamp = int.from_bytes(bytes(msgbuf[-12:-6]), "little")
        stream = (link_id, src_system, src_component)
        last = st.stream_timestamps.get(stream)
        if (timestamp <= last) if last is not None else (timestamp + NEW_STREAM_WINDOW < st.timestamp):
            self._verdict = "replay"
            return False
        if last is None and len(st.stream_timestamps) >= MAX_STREAMS:
            st.stream_timestamps.pop(next(iter(st.stream_timestamps)))
        st.stream_timestamps[stream] = timestamp
        st.timestamp = max(st.timestamp, timestamp)
        self._verdict = None
        self.counts.signed += 1
        return True

    def _allow_unsigned(self, mav, msg_id: int) -> bool:
        reason, self._verdict = self._verdict or "unsigned", None
        if msg_id in ALLOWED_UNSIGNED:
            self.counts.unsigned_accepted += 1
            return True
        c = self.counts
        setattr(c, f"refused_{reason}", getattr(c, f"refused_{reason}") + 1)
        cls = mavlink.mavlink_map.get(msg_id)
        name = cls.msgname if cls is not None else "unknown"  # bounded: the dialect's names
        c.refused_types[name] = c.refused_types.get(name, 0) + 1
        return False

    # --- SETUP_SIGNING ---------------------------------------------------------------------------
    def setup_request(self, secret_key, initial_timestamp: int, signed: bool) -> SetupResult:
        """Whether a SETUP_SIGNING may change the key, and to what. Nothing changes here: the
        caller persists the key first and then calls set_key."""
        try:
            key = bytes(secret_key)
        except (TypeError, ValueError):
            return SetupResult(False, "Signing setup refused: unreadable key")
        if len(key) != KEY_LEN:
            return SetupResult(False, "Signing setup refused: key is not 32 bytes")
        if self.fixed:
            return SetupResult(False, "Signing setup refused: key set by --signing-key")
        if not self.enabled:
            return SetupResult(False, "Signing setup refused: no key (use --signing-key)")
        if not signed:
            return SetupResult(False, "Signing setup refused: not signed")
        off = key == bytes(KEY_LEN)
        return SetupResult(True, "Signing off" if off else "Signing key set", None if off else key,
                           int(initial_timestamp) if not off else 0)

    # --- across restarts ---------------------------------------------------------------------
    def _key_id(self) -> str | None:
        """Names the key without revealing it: a saved replay table belongs to one key."""
        key = self.state.secret_key
        return None if key is None else hashlib.sha256(b"uav-sitl signing state\0" + key).hexdigest()[:16]

    def snapshot(self) -> dict:
        """What a restart must not forget: our timestamp, and each stream's last one. Without it a
        frame captured in the minute before a restart is a 'new stream' within the window after it."""
        st = self.state
        return {"key_id": self._key_id(), "timestamp": int(st.timestamp),
                "streams": [[*stream, int(t)] for stream, t in st.stream_timestamps.items()]}

    def restore(self, snap: dict, source: str) -> str | None:
        """Take up a snapshot saved under the same key; the reason when it is not taken up (nothing
        changes then)."""
        if not isinstance(snap, dict) or snap.get("key_id") != self._key_id() or self._key_id() is None:
            return f"{source}: saved for another key (or none): not used"
        ts, streams = snap.get("timestamp"), snap.get("streams")
        ok = (type(ts) is int and 0 <= ts <= MAX_TIMESTAMP and isinstance(streams, list)
              and len(streams) <= MAX_STREAMS
              and all(isinstance(e, list) and len(e) == 4 and all(type(v) is int for v in e)
                      and 0 <= e[0] <= 255 and 0 <= e[1] <= 255 and 0 <= e[2] <= 255
                      and 0 <= e[3] <= MAX_TIMESTAMP for e in streams))
        if not ok:
            return f"{source}: malformed signing state: not used"
        st = self.state
        st.timestamp = max(st.timestamp, ts)
        for link, sysid, comp, t in streams:
            key = (link, sysid, comp)
            st.stream_timestamps[key] = max(t, st.stream_timestamps.get(key, 0))
        return None

    def summary(self) -> dict:
        c = self.counts
        return {"enabled": self.enabled, "signed": c.signed, "unsigned_accepted": c.unsigned_accepted,
                "refused_unsigned": c.refused_unsigned, "refused_bad_signature": c.refused_bad_signature,
                "refused_replay": c.refused_replay, "refused_types": dict(sorted(c.refused_types.items()))}
