"""The pcap/pcapng reader and the pcap writer."""
import struct

import pytest

from tests.natnet.natnet_samples import MOTIVE_21
from pbdcell.errors import PbdError
from pbdcell.natnet.pcap import Datagram, PcapError, read_udp_datagrams, write_pcap

CAPTURE = MOTIVE_21 / "raw" / "traffic.pcapng"


def sample(n=3, size=40):
    return [Datagram(1_700_000_000.25 + i / 120, ("127.0.0.1", 40000 + i), ("127.0.0.1", 1511),
                     bytes(range(i, i + size))) for i in range(n)]


def same(a, b):
    assert [(d.src, d.dst, d.payload) for d in a] == [(d.src, d.dst, d.payload) for d in b]
    assert all(abs(x.timestamp - y.timestamp) < 1e-6 for x, y in zip(a, b))


def test_error_type():
    assert issubclass(PcapError, PbdError)


def test_real_pcapng():
    datagrams = read_udp_datagrams(CAPTURE.read_bytes())
    assert len(datagrams) == 550
    first = datagrams[0]
    assert (first.src, first.dst, len(first.payload)) == (("192.168.0.100", 49465), ("192.168.0.255", 1510), 268)
    frames = [d for d in datagrams if d.dst == ("239.255.42.99", 1511)]
    assert len(frames) == 518 and all(len(d.payload) == 336 for d in frames)
    gaps = sorted(b.timestamp - a.timestamp for a, b in zip(frames, frames[1:]))
    assert gaps[len(gaps) // 2] == pytest.approx(0.008343, abs=2e-5)  # median, natnet.md 3.2


def test_write_then_read_roundtrip():
    datagrams = sample()
    same(read_udp_datagrams(write_pcap(datagrams)), datagrams)


def test_real_capture_rewritten_as_pcap():
    datagrams = read_udp_datagrams(CAPTURE.read_bytes())
    same(read_udp_datagrams(write_pcap(datagrams)), datagrams)


def _classic(records, link_type, order="<", magic=0xA1B2C3D4):
    out = struct.pack(order + "IHHiIII", magic, 2, 4, 0, 0, 65535, link_type)
    for ts_sec, ts_frac, frame in records:
        out += struct.pack(order + "IIII", ts_sec, ts_frac, len(frame), len(frame)) + frame
    return out


def _ipv4(payload, src=b"\x0a\x00\x00\x01", dst=b"\x0a\x00\x00\x02", ident=1, flags_offset=0):
    return struct.pack(">BBHHHBBH4s4s", 0x45, 0, 20 + len(payload), ident, flags_offset, 64, 17, 0, src, dst) + payload


def _udp(payload, sport=1510, dport=5000):
    return struct.pack(">HHHH", sport, dport, 8 + len(payload), 0) + payload


def test_big_endian_nanosecond_pcap_with_vlan_ethernet():
    eth = b"\xff" * 6 + b"\x02" * 6 + b"\x81\x00\x00\x05" + b"\x08\x00"
    frame = eth + _ipv4(_udp(b"\x07\x00\x00\x00"))
    data = _classic([(10, 500_000_000, frame)], 1, ">", 0xA1B23C4D)
    (d,) = read_udp_datagrams(data)
    assert d == Datagram(10.5, ("10.0.0.1", 1510), ("10.0.0.2", 5000), b"\x07\x00\x00\x00")


def test_fragmented_datagram_is_reassembled_and_others_skipped():
    udp = _udp(bytes(range(256)) * 12)          # 3080 bytes: three fragments
    pieces = [udp[0:1480], udp[1480:2960], udp[2960:]]
    frames = [_ipv4(p, ident=9, flags_offset=(0x2000 if i < 2 else 0) | (i * 1480 // 8))
              for i, p in enumerate(pieces)]
    tcp = bytearray(_ipv4(b"\0" * 20)); tcp[9] = 6
    records = [(1, 0, frames[2]), (1, 1, bytes(tcp)), (1, 2, frames[0]), (1, 3, frames[1])]
    (d,) = read_udp_datagrams(_classic(records, 101))
    assert d.payload == udp[8:] and d.timestamp == pytest.approx(1.000003)


def test_linux_cooked_and_loopback_links():
    ip = _ipv4(_udp(b"hi"))
    assert read_udp_datagrams(_classic([(0, 0, b"\0" * 14 + b"\x08\x00" + ip)], 113))[0].payload == b"hi"
    assert read_udp_datagrams(_classic([(0, 0, b"\x02\0\0\0" + ip)], 0))[0].payload == b"hi"
    assert read_udp_datagrams(_classic([(0, 0, ip)], 147)) == []  # unknown link type: skipped


def test_snap_length_cut_packets_are_skipped():
    ip = _ipv4(_udp(b"x" * 100))
    assert read_udp_datagrams(_classic([(0, 0, ip[:60])], 101)) == []


@pytest.mark.parametrize("data, match", [
    (b"abc", "fewer than 4"),
    (b"\x00" * 30, "not a pcap"),
    (b"\xd4\xc3\xb2\xa1" + b"\0" * 10, "truncated pcap global header"),
    (_classic([(0, 0, b"x" * 10)], 1)[:-3], "claims 10 bytes"),
    (b"\x0a\x0d\x0d\x0a" + struct.pack("<I", 28) + b"\x00" * 20, "byte-order magic"),
    (b"\x0a\x0d\x0d\x0a" + struct.pack("<I", 999) + b"\x4d\x3c\x2b\x1a" + b"\0" * 16, "bad length"),
])
def test_malformed_captures(data, match):
    with pytest.raises(PcapError, match=match):
        read_udp_datagrams(data)


def test_writer_refuses_bad_datagrams():
    with pytest.raises(PcapError, match="exceeds"):
        write_pcap([Datagram(0.0, ("1.2.3.4", 1), ("1.2.3.4", 2), b"\0" * 70000)])
    with pytest.raises(PcapError, match="IPv4"):
        write_pcap([Datagram(0.0, ("localhost", 1), ("1.2.3.4", 2), b"")])


def _pcapng_block(block_type, body):
    body += b"\0" * (-len(body) % 4)
    length = 12 + len(body)
    return struct.pack("<II", block_type, length) + body + struct.pack("<I", length)


def test_pcapng_simple_packet_and_nanosecond_interface():
    ip = _ipv4(_udp(b"abc"))                                   # 31 bytes: padded in the block
    section = _pcapng_block(0x0A0D0D0A, struct.pack("<IHHq", 0x1A2B3C4D, 1, 0, -1))
    tsresol = struct.pack("<HHB3x", 9, 1, 9) + struct.pack("<HH", 0, 0)
    interface = _pcapng_block(1, struct.pack("<HHI", 101, 0, 65535) + tsresol)
    simple = _pcapng_block(3, struct.pack("<I", len(ip)) + ip)
    stamp = 1_500_000_000_123_456_789
    enhanced = _pcapng_block(6, struct.pack("<IIIII", 0, stamp >> 32, stamp & 0xFFFFFFFF, len(ip), len(ip)) + ip)
    first, second = read_udp_datagrams(section + interface + simple + enhanced)
    assert first.payload == second.payload == b"abc" and first.timestamp == 0.0
    assert second.timestamp == pytest.approx(1_500_000_000.123456789, abs=1e-6)
