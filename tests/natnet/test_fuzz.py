"""Property-based fuzzing: whatever the bytes, decode returns plain data or raises NatNetError,
and anything that decodes re-encodes to the same bytes. Derandomized (fixed seed)."""
import json
import math
import struct
import tracemalloc

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.natnet.natnet_samples import ALL_VERSIONS, MOTIVE_21, rich_frame, rich_modeldef
from pbdcell import natnet
from pbdcell.natnet import NatNetError

FUZZ = settings(max_examples=1000, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


def _seeds():
    seeds = [(p.read_bytes(), (3, 0)) for p in sorted(MOTIVE_21.glob("*.bin"))]
    for v in ALL_VERSIONS:
        seeds.append((natnet.encode(rich_frame(v, n_bodies=2, n_markers=3), v), v))
        seeds.append((natnet.encode(rich_modeldef(v), v), v))
    seeds.append((natnet.encode({"message": "CONNECT", "bitstream_version": [4, 2, 0, 0]}, (4, 2)), (4, 2)))
    return seeds


SEEDS = _seeds()
versions = st.sampled_from(ALL_VERSIONS)
seed_packets = st.sampled_from(SEEDS)


def _has_nan(value) -> bool:
    if isinstance(value, float):
        return math.isnan(value)
    if isinstance(value, dict):
        return any(_has_nan(v) for v in value.values())
    if isinstance(value, list):
        return any(_has_nan(v) for v in value)
    return False


def check(packet: bytes, version) -> None:
    try:
        message = natnet.decode(packet, version)
    except NatNetError:
        return
    json.dumps(message)
    # a signalling NaN cannot survive a Python float; any other packet re-encodes exactly
    assert natnet.encode(message, version) == packet or _has_nan(message)


def with_length(packet: bytes) -> bytes:
    """Keep the header's payload length true, so the body parser itself is exercised."""
    return packet[:2] + struct.pack("<H", max(len(packet) - 4, 0) & 0xFFFF) + packet[4:]


@FUZZ
@given(st.binary(max_size=400), versions)
def test_random_bytes(data, version):
    check(data, version)


@FUZZ
@given(st.sampled_from(sorted(natnet.MESSAGE_NAMES)), st.binary(max_size=400), versions)
def test_random_payload_behind_a_valid_header(message_id, payload, version):
    check(struct.pack("<HH", message_id, len(payload)) + payload, version)


@FUZZ
@given(seed_packets, st.data())
def test_truncations(seed, data):
    packet, version = seed
    cut = data.draw(st.integers(0, len(packet) - 1))
    check(packet[:cut], version)
    check(with_length(packet[:cut]), version)


@FUZZ
@given(st.sampled_from([s for s in SEEDS if len(s[0]) > 4]), st.data())
def test_bit_flips(seed, data):
    packet, version = seed
    mutated = bytearray(packet)
    for _ in range(data.draw(st.integers(1, 4))):
        bit = data.draw(st.integers(32, len(packet) * 8 - 1))
        mutated[bit // 8] ^= 1 << (bit % 8)
    check(bytes(mutated), version)


ABSURD = st.sampled_from([2**31 - 1, -1, -(2**31), 1 << 20, 65536, 1000, 300])


@FUZZ
@given(seed_packets, ABSURD, st.data())
def test_absurd_counts(seed, count, data):
    packet, version = seed
    offset = data.draw(st.integers(4, max(len(packet) - 4, 4)))
    mutated = packet[:offset] + struct.pack("<i", count) + packet[offset + 4:]
    check(with_length(mutated[:len(packet)]), version)


@FUZZ
@given(versions, versions, st.integers(0, 10**6))
def test_frames_convert_between_any_two_versions(source, target, seed):
    frame = natnet.decode(natnet.encode(rich_frame(source, seed=seed, n_bodies=2, n_markers=2), source), source)
    converted = natnet.encode(frame, target)
    again = natnet.decode(converted, target)
    assert natnet.encode(again, target) == converted
    assert [rb["position"] for rb in again["rigid_bodies"]] == [rb["position"] for rb in frame["rigid_bodies"]]


# 4.2 frame: every section count sits 8 bytes after the previous one (count, byte count)
@pytest.mark.parametrize("count_offset", [8, 16, 24, 32, 40, 48, 56, 64])
def test_huge_counts_allocate_nothing_large(count_offset):
    packet = bytearray(natnet.encode({"message": "FRAMEOFDATA"}, (4, 2)))
    packet[count_offset:count_offset + 4] = struct.pack("<i", 2**31 - 1)
    tracemalloc.start()
    try:
        with pytest.raises(NatNetError):
            natnet.decode(bytes(packet), (4, 2))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20
