"""Connection URLs: `udpin:ADDR:PORT` (serve whoever sends), `udpout:HOST:PORT` (send there),
`tcpin:ADDR:PORT` (TCP server), `tcp:HOST:PORT` (TCP client)."""
from __future__ import annotations

from dataclasses import dataclass

KINDS = ("udpin", "udpout", "tcpin", "tcp")


@dataclass(frozen=True)
class Url:
    kind: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


def parse_port(text: str, where: str = "") -> int:
    """A UDP/TCP port number, 1..65535; ValueError prefixed with `where` otherwise."""
    try:
        port = int(text)
    except ValueError:
        raise ValueError(f"{where}port {text!r} is not a number") from None
    if not 0 < port < 65536:
        raise ValueError(f"{where}port {port} is outside 1..65535")
    return port


def parse_url(text: str) -> Url:
    parts = text.strip().split(":")
    if len(parts) != 3 or parts[0] not in KINDS:
        raise ValueError(f"connection URL {text!r}: expected KIND:HOST:PORT with KIND one of {', '.join(KINDS)}")
    kind, host, port_s = parts
    port = parse_port(port_s, f"connection URL {text!r}: ")
    if not host:
        raise ValueError(f"connection URL {text!r}: no host")
    return Url(kind, host, port)
