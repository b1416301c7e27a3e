"""The UDP sockets of a NatNet client (the only place capture touches the network)."""
from __future__ import annotations

import socket
import struct
import time

MAX_DATAGRAM = 65535


def command_socket(local_address: str = "0.0.0.0") -> socket.socket:
    """The client's command socket: CONNECT, requests, keep-alives; unicast frames arrive here too."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
    sock.bind((local_address, 0))
    sock.setblocking(False)
    return sock


def multicast_socket(group: str, port: int, interface: str = "0.0.0.0") -> socket.socket:
    """The data socket of a multicast stream: bound to the data port, member of the group on `interface`."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
    sock.bind(("", port))
    membership = struct.pack("4s4s", socket.inet_aton(group), socket.inet_aton(interface))
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
    sock.setblocking(False)
    return sock


def drain(sock: socket.socket) -> list[tuple[bytes, tuple[str, int], int]]:
    """Every datagram waiting on a non-blocking socket, with its sender and its receive time
    (wall clock, ns), read as it leaves the socket: latency is counted from there."""
    out = []
    while True:
        try:
            data, sender = sock.recvfrom(MAX_DATAGRAM)
            out.append((data, sender, time.time_ns()))
        except BlockingIOError:
            return out
        except ConnectionRefusedError:  # ICMP port unreachable from a server not yet up
            continue
