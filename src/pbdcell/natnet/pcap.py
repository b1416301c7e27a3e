"""A pure pcap / pcapng reader (UDP over IPv4) and a tiny pcap writer.

read_udp_datagrams(bytes) -> [Datagram(timestamp, src, dst, payload)] for every UDP/IPv4
datagram in a capture: link types Ethernet (with 802.1Q/802.1ad VLAN tags), raw IPv4,
BSD loopback and Linux cooked; IPv4 fragments are reassembled (NatNet frames exceed the
MTU). Other packets are skipped, and so are packets cut short by the capture's snap length.
write_pcap(datagrams) -> bytes writes a classic pcap (raw IPv4, microseconds).
"""
from __future__ import annotations

import struct
from typing import Iterable, Iterator, NamedTuple

from pbdcell.errors import PbdError

PCAPNG_SECTION = 0x0A0D0D0A
PCAPNG_BYTE_ORDER_MAGIC = 0x1A2B3C4D
PCAP_MAGIC_US, PCAP_MAGIC_NS = 0xA1B2C3D4, 0xA1B23C4D
LINK_NULL, LINK_ETHERNET, LINK_RAW, LINK_LINUX_SLL, LINK_IPV4 = 0, 1, 101, 113, 228
ETHERTYPE_IPV4, VLAN_TAGS = 0x0800, (0x8100, 0x88A8, 0x9100)
IPPROTO_UDP = 17
MAX_UDP_PAYLOAD = 0xFFFF - 20 - 8


class PcapError(PbdError):
    """A capture file that is not a readable pcap/pcapng, or a datagram that cannot be written."""


class Datagram(NamedTuple):
    timestamp: float           # seconds since the epoch (capture clock)
    src: tuple[str, int]       # (ip, port)
    dst: tuple[str, int]
    payload: bytes


def read_udp_datagrams(data: bytes) -> list[Datagram]:
    if len(data) < 4:
        raise PcapError("not a capture file: fewer than 4 bytes")
    frames = _pcapng_packets(data) if struct.unpack_from("<I", data)[0] == PCAPNG_SECTION \
        else _pcap_packets(data)
    reassembler = _Reassembler()
    datagrams = []
    for timestamp, link_type, frame in frames:
        ip = _ip_packet(link_type, frame)
        if ip is None:
            continue
        datagram = reassembler.add(timestamp, ip)
        if datagram is not None:
            datagrams.append(datagram)
    return datagrams


# ---------------------------------------------------------------- containers

def _pcap_packets(data: bytes) -> Iterator[tuple[float, int, bytes]]:
    if len(data) < 24:
        raise PcapError("truncated pcap global header")
    for order in "<>":
        magic = struct.unpack_from(order + "I", data)[0]
        if magic in (PCAP_MAGIC_US, PCAP_MAGIC_NS):
            break
    else:
        raise PcapError(f"not a pcap or pcapng file (magic {data[:4].hex()})")
    tick = 1e-6 if magic == PCAP_MAGIC_US else 1e-9
    link_type = struct.unpack_from(order + "I", data, 20)[0] & 0x0FFFFFFF
    record = struct.Struct(order + "IIII")
    off = 24
    while off < len(data):
        if off + 16 > len(data):
            raise PcapError(f"truncated pcap record header at byte {off}")
        seconds, fraction, captured, _ = record.unpack_from(data, off)
        off += 16
        if off + captured > len(data):
            raise PcapError(f"pcap record at byte {off - 16} claims {captured} bytes, {len(data) - off} remain")
        yield seconds + fraction * tick, link_type, data[off:off + captured]
        off += captured


def _pcapng_packets(data: bytes) -> Iterator[tuple[float, int, bytes]]:
    off, order = 0, "<"
    interfaces: list[tuple[int, float]] = []   # (link type, seconds per timestamp unit)
    while off < len(data):
        if off + 12 > len(data):
            raise PcapError(f"truncated pcapng block at byte {off}")
        block_type = struct.unpack_from(order + "I", data, off)[0]
        if block_type == PCAPNG_SECTION:
            magic = data[off + 8:off + 12]
            order = {b"\x4d\x3c\x2b\x1a": "<", b"\x1a\x2b\x3c\x4d": ">"}.get(magic)
            if order is None:
                raise PcapError(f"pcapng section at byte {off} has a bad byte-order magic")
            interfaces = []
        length = struct.unpack_from(order + "I", data, off + 4)[0]
        if length < 12 or length % 4 or off + length > len(data):
            raise PcapError(f"pcapng block at byte {off} has a bad length {length}")
        body = data[off + 8:off + length - 4]
        off += length
        if block_type == 1:                         # interface description
            if len(body) < 8:
                raise PcapError("truncated pcapng interface description")
            interfaces.append((struct.unpack_from(order + "H", body)[0], _tsresol(body[8:], order)))
        elif block_type in (6, 2):                  # enhanced / obsolete packet block
            if len(body) < 20:
                raise PcapError("truncated pcapng packet block")
            if block_type == 6:
                iface, high, low, captured = struct.unpack_from(order + "IIII", body)
            else:
                iface, _, high, low, captured = struct.unpack_from(order + "HHIII", body)
            if iface >= len(interfaces):
                raise PcapError(f"pcapng packet names interface {iface}, which is not described")
            link_type, unit = interfaces[iface]
            yield ((high << 32) | low) * unit, link_type, body[20:20 + captured]
        elif block_type == 3:                       # simple packet block: no timestamp
            if not interfaces or len(body) < 4:
                raise PcapError("pcapng simple packet before any interface description")
            (original_length,) = struct.unpack_from(order + "I", body)
            yield 0.0, interfaces[0][0], body[4:4 + original_length]  # drop the 32-bit padding


def _tsresol(options: bytes, order: str) -> float:
    off = 0
    while off + 4 <= len(options):
        code, length = struct.unpack_from(order + "HH", options, off)
        if code == 0:
            break
        if code == 9 and length >= 1:
            value = options[off + 4]
            return 2.0 ** -(value & 0x7F) if value & 0x80 else 10.0 ** -value
        off += 4 + (length + 3) // 4 * 4
    return 1e-6


# ---------------------------------------------------------------- link and IP layers

def _ip_packet(link_type: int, frame: bytes) -> bytes | None:
    if link_type == LINK_ETHERNET:
        off, ethertype = 12, None
        while off + 2 <= len(frame):
            ethertype = struct.unpack_from(">H", frame, off)[0]
            if ethertype not in VLAN_TAGS:
                break
            off += 4
        return frame[off + 2:] if ethertype == ETHERTYPE_IPV4 else None
    if link_type in (LINK_RAW, LINK_IPV4):
        return frame if frame[:1] and frame[0] >> 4 == 4 else None
    if link_type == LINK_NULL:
        return frame[4:] if len(frame) > 4 and frame[4] >> 4 == 4 else None
    if link_type == LINK_LINUX_SLL:
        return frame[16:] if len(frame) > 16 and frame[14:16] == b"\x08\x00" else None
    return None


class _Reassembler:
    """Joins IPv4 fragments; yields a Datagram when a UDP datagram is complete."""

    def __init__(self) -> None:
        self.pending: dict[tuple, dict[int, bytes]] = {}
        self.total: dict[tuple, int] = {}

    def add(self, timestamp: float, ip: bytes) -> Datagram | None:
        if len(ip) < 20 or ip[0] >> 4 != 4:
            return None
        header_len = (ip[0] & 0x0F) * 4
        total_len, ident, flags_offset, protocol = struct.unpack_from(">HHHxB", ip, 2)
        if protocol != IPPROTO_UDP or header_len < 20 or total_len > len(ip) or total_len < header_len:
            return None  # not UDP, or cut short by the snap length
        src, dst = ip[12:16], ip[16:20]
        body = ip[header_len:total_len]
        more, offset = flags_offset & 0x2000, (flags_offset & 0x1FFF) * 8
        if more or offset:
            key = (src, dst, ident)
            parts = self.pending.setdefault(key, {})
            parts[offset] = body
            if not more:
                self.total[key] = offset + len(body)
            if key not in self.total:
                return None
            joined, expected = b"", 0
            for start in sorted(parts):
                if start != expected:
                    return None
                joined += parts[start]
                expected += len(parts[start])
            if expected != self.total[key]:
                return None
            del self.pending[key], self.total[key]
            body = joined
        if len(body) < 8:
            return None
        src_port, dst_port, udp_len = struct.unpack_from(">HHH", body)
        if udp_len < 8 or udp_len > len(body):
            return None
        return Datagram(timestamp, (_ip_text(src), src_port), (_ip_text(dst), dst_port),
                        bytes(body[8:udp_len]))


def _ip_text(raw: bytes) -> str:
    return ".".join(str(b) for b in raw)


# ---------------------------------------------------------------- writer

def _ip_bytes(text: str) -> bytes:
    try:
        parts = [int(p) for p in text.split(".")]
        if len(parts) != 4:
            raise ValueError
        return bytes(parts)
    except (ValueError, AttributeError):
        raise PcapError(f"not a dotted IPv4 address: {text!r}") from None


def _checksum(header: bytes) -> int:
    total = sum(struct.unpack(f">{len(header) // 2}H", header))
    while total > 0xFFFF:
        total = (total & 0xFFFF) + (total >> 16)
    return ~total & 0xFFFF


def pcap_header() -> bytes:
    """The global header of a classic pcap (raw IPv4 link type, microsecond stamps)."""
    return struct.pack("<IHHiIII", PCAP_MAGIC_US, 2, 4, 0, 0, 0xFFFF, LINK_RAW)


def pcap_record(item: Datagram | tuple, ident: int = 0) -> bytes:
    """One UDP datagram as a pcap record (IPv4 + UDP headers), to append after `pcap_header()`."""
    timestamp, (src_ip, src_port), (dst_ip, dst_port), payload = item
    if len(payload) > MAX_UDP_PAYLOAD:
        raise PcapError(f"UDP payload of {len(payload)} bytes exceeds {MAX_UDP_PAYLOAD}")
    total = 28 + len(payload)
    header = struct.pack(">BBHHHBBH4s4s", 0x45, 0, total, ident & 0xFFFF, 0, 64, IPPROTO_UDP,
                         0, _ip_bytes(src_ip), _ip_bytes(dst_ip))
    header = header[:10] + struct.pack(">H", _checksum(header)) + header[12:]
    udp = struct.pack(">HHHH", src_port, dst_port, 8 + len(payload), 0)
    micros = round(timestamp * 1e6)
    return b"".join([struct.pack("<IIII", micros // 1_000_000, micros % 1_000_000, total, total),
                     header, udp, bytes(payload)])


def write_pcap(datagrams: Iterable[Datagram | tuple]) -> bytes:
    """A classic pcap (raw IPv4 link type, microsecond stamps) holding the datagrams."""
    return pcap_header() + b"".join(pcap_record(item, ident) for ident, item in enumerate(datagrams))
