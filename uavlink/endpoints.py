"""Thin asyncio endpoints. Each calls `on_data(data, peer)` for what arrives and offers `send`."""
from __future__ import annotations

import asyncio
import socket
from typing import Callable

from .urls import Url

OnData = Callable[[bytes, object], None]


class _Udp(asyncio.DatagramProtocol):
    def __init__(self, owner: "UdpEndpoint") -> None:
        self.owner = owner
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        self.owner.on_data(data, addr)

    def error_received(self, exc) -> None:  # e.g. ICMP port unreachable while a peer is down
        pass


class UdpEndpoint:
    """udpin: bound to ADDR:PORT, replies to each sender; udpout: sends to HOST:PORT from a socket
    connected to it, so the kernel delivers datagrams from that peer only (and the socket is bound
    to the interface that reaches it: loopback for a loopback peer, not every interface)."""

    def __init__(self, url: Url, on_data: OnData | None = None) -> None:
        self.url = url
        self.on_data = on_data or (lambda data, peer: None)
        self._proto = _Udp(self)
        self.default_peer = (url.host, url.port) if url.kind == "udpout" else None

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        family = socket.AF_INET6 if ":" in self.url.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        sock.setblocking(False)
        try:
            if self.url.kind == "udpin":
                sock.bind((self.url.host, self.url.port))
            else:
                sock.connect((self.url.host, self.url.port))
        except OSError:
            sock.close()
            raise
        self._sock = sock
        await loop.create_datagram_endpoint(lambda: self._proto, sock=sock)

    def drain(self, limit: int = 4096) -> list[tuple[bytes, object]]:
        """The datagrams already queued behind the one being handled, oldest first: a receiver
        that fell behind (a real-time peer streaming while it was busy) takes them in one go."""
        out = []
        sock = getattr(self, "_sock", None)
        while sock is not None and len(out) < limit:
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:   # e.g. ICMP port unreachable reported on a connected socket
                break
            out.append((data, addr))
        return out

    def send(self, data: bytes, peer=None) -> None:
        transport = self._proto.transport
        if not data or transport is None:
            return
        if self.url.kind == "udpout":
            transport.sendto(data)  # connected: its one peer
        elif peer is not None:
            transport.sendto(data, peer)

    def close(self) -> None:
        if self._proto.transport is not None:
            self._proto.transport.close()


MAX_TCP_PEERS = 32          # as the UDP endpoints cap their sessions
MAX_TCP_BUFFERED = 1 << 20  # bytes queued for one TCP client before its frames are dropped


class TcpServer:
    """tcpin: every client connection is a peer (its StreamWriter)."""

    def __init__(self, url: Url, on_data: OnData | None = None,
                 on_close: Callable[[object], None] = lambda peer: None) -> None:
        self.url = url
        self.on_data = on_data or (lambda data, peer: None)
        self.on_close = on_close
        self.on_connect: Callable[[object], None] = lambda peer: None
        self.server: asyncio.AbstractServer | None = None
        self.peers: set = set()

    async def start(self) -> None:
        self.server = await asyncio.start_server(self._client, self.url.host, self.url.port)

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if len(self.peers) >= MAX_TCP_PEERS:  # each peer costs a session and its streams
            writer.close()
            return
        self.peers.add(writer)
        self.on_connect(writer)
        try:
            while True:
                data = await reader.read(4096)
                if not data:
                    break
                self.on_data(data, writer)
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        finally:
            self.peers.discard(writer)
            self.on_close(writer)
            writer.close()

    def send(self, data: bytes, peer) -> None:
        if data and peer in self.peers and not peer.is_closing():
            # A client that does not read would grow our write buffer without end: past the
            # bound its frames are dropped (telemetry is periodic; it catches up when it reads).
            if peer.transport.get_write_buffer_size() <= MAX_TCP_BUFFERED:
                peer.write(data)

    def close(self) -> None:
        if self.server is not None:
            self.server.close()
        for w in list(self.peers):
            w.close()
