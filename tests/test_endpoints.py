"""The TCP server's limits: a client that never reads cannot grow the autopilot's memory, and the
number of clients is capped."""
import asyncio

from uavlink.endpoints import MAX_TCP_BUFFERED, MAX_TCP_PEERS, TcpServer
from uavlink.urls import Url


def test_a_client_that_never_reads_stops_being_written_to_past_the_bound():
    async def run():
        server = TcpServer(Url("tcpin", "127.0.0.1", 0))
        await server.start()
        port = server.server.sockets[0].getsockname()[1]
        connected = asyncio.Event()
        server.on_connect = lambda peer: connected.set()
        reader, writer = await asyncio.open_connection("127.0.0.1", port)  # and never read
        await asyncio.wait_for(connected.wait(), 5)
        (peer,) = server.peers
        frame = b"x" * 4096
        for _ in range(32 * MAX_TCP_BUFFERED // len(frame)):  # 32 MB offered, far past the kernel buffers
            server.send(frame, peer)
            await asyncio.sleep(0)
        buffered = peer.transport.get_write_buffer_size()
        writer.close()
        server.close()
        return buffered

    assert asyncio.run(run()) <= MAX_TCP_BUFFERED + 4096


def test_clients_beyond_the_cap_are_closed():
    async def run():
        server = TcpServer(Url("tcpin", "127.0.0.1", 0))
        await server.start()
        port = server.server.sockets[0].getsockname()[1]
        conns = [await asyncio.open_connection("127.0.0.1", port) for _ in range(MAX_TCP_PEERS + 2)]
        await asyncio.sleep(0.3)
        peers = len(server.peers)
        extra_reader = conns[-1][0]
        eof = await asyncio.wait_for(extra_reader.read(1), 2)  # the server closed it: EOF
        for _, w in conns:
            w.close()
        server.close()
        return peers, eof

    peers, eof = asyncio.run(run())
    assert peers == MAX_TCP_PEERS and eof == b""
