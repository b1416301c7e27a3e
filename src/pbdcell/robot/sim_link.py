"""A slow link for the simulated controller: what the gateway sends reaches the program late.

A real `NETT:` link between a cell server and a controller has latency (Nagle's delayed ACK,
a loaded server, a switch): a record the program waits for arrives some time after it was
asked for. `DelayedReceiver` reads a socket on its own thread, stamps each chunk with the
real time it arrived and hands it to the program only `delay_s` later. `take` tells the
caller whether the program had to wait: the simulated controller then advances its clock
(the arm finished its move and stands still, docs/pdl2.md "A slow link").
"""
from __future__ import annotations

import collections
import socket
import threading
import time


def receive_chunk(connection: socket.socket) -> bytes | None:
    """What the socket has (b"" once the peer closed or the link broke), None on its timeout:
    the caller polls (HOLD, shutdown) and asks again."""
    try:
        return connection.recv(65536)
    except socket.timeout:
        return None
    except OSError:
        return b""


class DelayedReceiver:
    def __init__(self, connection: socket.socket, delay_s: float):
        self.connection, self.delay_s = connection, float(delay_s)
        self._chunks: collections.deque = collections.deque()    # (deliverable at, bytes); b"": closed
        self._ready = threading.Condition()
        self._thread = threading.Thread(target=self._receive, name="sim-link", daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        while True:
            data = receive_chunk(self.connection)
            if data is None:
                continue
            with self._ready:
                self._chunks.append((time.monotonic() + self.delay_s, data))
                self._ready.notify_all()
            if not data:
                return

    def take(self, poll, wait_s: float = 0.02) -> tuple[bytes, float]:
        """The next chunk (b"" once the peer closed) and the real time the program waited for it
        (0.0 when it was there already). `poll` runs between waits (HOLD, shutdown)."""
        start, waited = time.monotonic(), False
        while True:
            poll()
            with self._ready:
                now = time.monotonic()
                if self._chunks and self._chunks[0][0] <= now:
                    data = self._chunks.popleft()[1]
                    return data, (now - start) if waited else 0.0
                waited = True
                due = self._chunks[0][0] - now if self._chunks else wait_s
                self._ready.wait(min(wait_s, max(due, 0.0)))
