"""The compiled FRAMEOFDATA decoder (_frame_fast.c) against the pure-Python one.

The contract: for any bytes, the C function returns exactly decode_frame_pure's dict (same
keys, same order, same types, same float bits, same shared lists), or None wherever the
pure decoder raises or keeps the `section_sizes` extra; through the codec both paths then
give the same dict or the same NatNetError message.
"""
import contextlib
import os
import random
import struct
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.natnet.natnet_samples import ALL_VERSIONS, MOTIVE_21, large_29_frame, rich_frame
from pbdcell import natnet
from pbdcell.natnet import NatNetError, frame_decode
from pbdcell.natnet.pcap import read_udp_datagrams
from pbdcell.natnet.versions import layout

PROPERTY = settings(max_examples=500, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
HEADER = struct.Struct("<HH")

# CI must not silently lose the extension: in this environment it is built by `pip install -e`.
needs_compiled = pytest.mark.skipif(frame_decode.FORCED_PURE, reason="PBDCELL_NATNET_PURE is set")


@needs_compiled
def test_the_compiled_decoder_is_built_and_active():
    assert frame_decode._frame_fast is not None, "pbdcell.natnet._frame_fast did not import: pip install -e ."
    assert natnet.FRAME_DECODER == frame_decode.FRAME_DECODER == "compiled"
    assert frame_decode.decode_frame is not frame_decode.decode_frame_pure


def test_pure_is_forced_by_the_environment_variable():
    code = "from pbdcell import natnet; print(natnet.FRAME_DECODER)"
    env = {**os.environ, "PBDCELL_NATNET_PURE": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "pure"


# ---------------------------------------------------------------- comparison helpers

def exact(value):
    """A form of value that compares equal only when key order, types and float bits match
    (NaN included: compared by its bit pattern)."""
    if isinstance(value, dict):
        return ("dict", tuple((key, exact(item)) for key, item in value.items()))
    if isinstance(value, list):
        return ("list", tuple(exact(item) for item in value))
    if isinstance(value, float):
        return ("float", struct.pack("<d", value))
    return (type(value).__name__, value)


def shared_lists(frame: dict) -> list:
    """Which top-level list values are the very same object (decode_frame_pure starts with
    `force_plates = devices = []`)."""
    keys = [k for k, v in frame.items() if isinstance(v, list)]
    return [(a, b) for i, a in enumerate(keys) for b in keys[i + 1:] if frame[a] is frame[b]]


def compiled_payload(packet: bytes, version):
    """The C function itself on a packet's payload: the frame dict, or None."""
    return frame_decode._frame_fast.decode_frame(
        packet, HEADER.size, len(packet), frame_decode.layout_flags(layout(version)))


@contextlib.contextmanager
def pure_decoder():
    saved = frame_decode.decode_frame
    frame_decode.decode_frame = frame_decode.decode_frame_pure
    try:
        yield
    finally:
        frame_decode.decode_frame = saved


def outcome(packet: bytes, version):
    """What natnet.decode gives: ("ok", exact dict, shared lists) or ("error", message)."""
    try:
        message = natnet.decode(packet, version)
    except NatNetError as error:
        return ("error", str(error))
    return ("ok", exact(message), shared_lists(message))


def assert_same_both_ways(packet: bytes, version) -> None:
    """The codec gives the same result through both decoders, and the C function declines
    (None) exactly where the pure decoder raises or keeps section_sizes."""
    with pure_decoder():
        want = outcome(packet, version)
    assert outcome(packet, version) == want
    if frame_decode.FRAME_DECODER != "compiled":
        return
    is_frame = (len(packet) >= 4 and HEADER.unpack_from(packet) == (natnet.NAT_FRAMEOFDATA, len(packet) - 4))
    if not is_frame:
        return
    direct = compiled_payload(packet, version)
    try:
        pure = frame_decode.decode_frame_pure(packet, HEADER.size, len(packet), layout(version))
    except (NatNetError, struct.error, ValueError, OverflowError, MemoryError):
        assert direct is None
        return
    if "section_sizes" in pure:
        assert direct is None
    else:
        assert direct is not None, "the compiled decoder declined a regular frame"
        assert exact(direct) == exact(pure)
        assert shared_lists(direct) == shared_lists(pure)


# ---------------------------------------------------------------- real and sample packets

@pytest.mark.parametrize("path", sorted(MOTIVE_21.glob("*.bin")), ids=lambda p: p.name)
def test_real_fixture_packets(path):
    packet = path.read_bytes()
    assert_same_both_ways(packet, (3, 0))
    if HEADER.unpack_from(packet)[0] == natnet.NAT_FRAMEOFDATA and frame_decode.FRAME_DECODER == "compiled":
        assert compiled_payload(packet, (3, 0)) is not None


def test_the_518_frames_of_the_capture():
    datagrams = read_udp_datagrams((MOTIVE_21 / "raw" / "traffic.pcapng").read_bytes())
    frames = [d.payload for d in datagrams if HEADER.unpack_from(d.payload)[0] == natnet.NAT_FRAMEOFDATA]
    assert len(frames) == 518
    for packet in frames:
        assert_same_both_ways(packet, (3, 0))


def _sample_frames():
    real = [natnet.decode(p.read_bytes(), (3, 0)) for p in sorted(MOTIVE_21.glob("mocapframe*.bin"))]
    mixed = {"message": "FRAMEOFDATA", "rigid_bodies": [
        {"id": i, "markers": [[0.1 * i, 0.5, float(k)] for k in range(count)],
         "marker_ids": list(range(count)), "marker_sizes": [0.25] * count, "tracking_valid": True}
        for i, count in enumerate([4, 4, 0, 2, 4], start=1)]}
    negative_ids = {"message": "FRAMEOFDATA", "frame": -5, "labeled_markers": [
        {"id": -1, "position": [1.0, 2.0, 3.0]}, {"id": -(2**31)}, {"id": 2**31 - 1}]}
    return {"rich": lambda v: rich_frame(v), "rich_seed_5": lambda v: rich_frame(v, seed=5, n_bodies=7),
            "large_29": lambda v: large_29_frame(), "large_29_bare": lambda v: large_29_frame(with_marker_sets=False),
            "real_frame": lambda v: real[0], "real_occluded": lambda v: real[1],
            "mixed_marker_counts": lambda v: mixed, "negative_ids": lambda v: negative_ids,
            "empty": lambda v: {"message": "FRAMEOFDATA"}}


SAMPLES = _sample_frames()


@pytest.mark.parametrize("version", ALL_VERSIONS, ids=lambda v: "%d.%d" % v)
@pytest.mark.parametrize("sample", sorted(SAMPLES))
def test_every_sample_at_every_version(sample, version):
    packet = natnet.encode(SAMPLES[sample](version), version)
    assert_same_both_ways(packet, version)


@needs_compiled
@pytest.mark.parametrize("version", [(4, 1), (4, 2)], ids=lambda v: "%d.%d" % v)
def test_disagreeing_section_sizes_go_to_the_pure_decoder(version):
    frame = {**rich_frame(version), "section_sizes": {"rigid_bodies": 3, "devices": 0}}
    packet = natnet.encode(frame, version)
    assert compiled_payload(packet, version) is None
    decoded = natnet.decode(packet, version)
    assert decoded["section_sizes"] == {"rigid_bodies": 3, "devices": 0}
    assert_same_both_ways(packet, version)


@needs_compiled
def test_odd_arguments_go_to_the_pure_decoder():
    packet = natnet.encode(rich_frame((3, 0)), (3, 0))
    flags = frame_decode.layout_flags(layout((3, 0)))
    fast = frame_decode._frame_fast.decode_frame
    for args in [(bytearray(packet), 4, len(packet)), (packet, -1, len(packet)), (packet, 4, len(packet) + 1),
                 (packet, 10, 9), (packet, 4.0, len(packet)), (packet, 4, 2**70)]:
        assert fast(*args, flags) is None
    with pytest.raises(TypeError):
        fast(packet, 4, len(packet))
    # payload inside a larger buffer: decoded between off and end, like the pure decoder
    padded = b"\xff" * 7 + packet + b"\xee" * 5
    lay = layout((3, 0))
    assert exact(fast(padded, 11, 7 + len(packet), flags)) == exact(
        frame_decode.decode_frame_pure(padded, 11, 7 + len(packet), lay))


# ---------------------------------------------------------------- random frames

f32s = st.floats(width=32, allow_nan=True, allow_infinity=True)
vec3 = st.lists(f32s, min_size=3, max_size=3)
int32 = st.integers(-(2**31), 2**31 - 1)
uint16 = st.integers(0, 0xFFFF)
# any bytes but NUL, as the str the decoder makes of them (surrogateescape round-trips)
names = st.binary(max_size=12).map(lambda b: b.replace(b"\0", b"").decode("utf-8", "surrogateescape"))


@st.composite
def rigid_bodies(draw, max_size=4):
    bodies = []
    for _ in range(draw(st.integers(0, max_size))):
        m = draw(st.integers(0, 5))
        bodies.append({"id": draw(int32), "position": draw(vec3), "orientation": draw(st.lists(f32s, min_size=4, max_size=4)),
                       "mean_error": draw(f32s), "params": draw(uint16),
                       "markers": draw(st.lists(vec3, min_size=m, max_size=m)),
                       "marker_ids": draw(st.lists(int32, min_size=m, max_size=m)),
                       "marker_sizes": draw(st.lists(f32s, min_size=m, max_size=m))})
    return bodies


markers = st.lists(st.fixed_dictionaries({"id": int32, "position": vec3, "size": f32s, "params": uint16,
                                          "residual": f32s}), max_size=5)
analog = st.lists(st.fixed_dictionaries({"id": int32, "channels": st.lists(st.lists(f32s, max_size=4), max_size=3)}),
                  max_size=2)
uint32 = st.integers(0, 2**32 - 1)
uint64 = st.integers(0, 2**64 - 1)

random_frames = st.fixed_dictionaries({
    "message": st.just("FRAMEOFDATA"), "frame": int32,
    "marker_sets": st.lists(st.fixed_dictionaries({"name": names, "markers": st.lists(vec3, max_size=4)}), max_size=3),
    "unlabeled_markers": st.lists(vec3, max_size=4),
    "rigid_bodies": rigid_bodies(),
    "skeletons": st.lists(st.fixed_dictionaries({"id": int32, "rigid_bodies": rigid_bodies(2)}), max_size=2),
    "assets": st.lists(st.fixed_dictionaries({"id": int32, "rigid_bodies": rigid_bodies(2), "markers": markers}),
                       max_size=2),
    "labeled_markers": markers, "force_plates": analog, "devices": analog,
    "latency": f32s, "timecode": uint32, "timecode_subframe": uint32,
    "timestamp": st.floats(allow_nan=True, allow_infinity=True),
    "camera_mid_exposure": uint64, "camera_data_received": uint64, "transmit_timestamp": uint64,
    "precision_timestamp_secs": uint32, "precision_timestamp_fraction": uint32, "params": uint16,
})


@PROPERTY
@given(random_frames, st.sampled_from(ALL_VERSIONS))
def test_random_frames_at_random_versions(frame, version):
    if layout(version).timestamp == "f":
        frame["timestamp"] = frame["latency"]  # a float32 version: any double would not pack
    packet = natnet.encode(frame, version)
    assert_same_both_ways(packet, version)


# ---------------------------------------------------------------- damaged packets

def _damage_seeds():
    seeds = [(p.read_bytes(), (3, 0)) for p in sorted(MOTIVE_21.glob("mocapframe*.bin"))]
    for version in ALL_VERSIONS:
        seeds.append((natnet.encode(rich_frame(version, n_bodies=2, n_markers=3), version), version))
    return seeds


DAMAGE_SEEDS = _damage_seeds()


def with_true_length(packet: bytes) -> bytes:
    """The header's payload length made true again, so the frame parser itself sees the damage."""
    return packet[:2] + struct.pack("<H", max(len(packet) - 4, 0) & 0xFFFF) + packet[4:]


@pytest.mark.parametrize("seed", range(len(DAMAGE_SEEDS)), ids=lambda i: "%d.%d" % DAMAGE_SEEDS[i][1])
def test_truncation_at_every_offset(seed):
    packet, version = DAMAGE_SEEDS[seed]
    for cut in range(len(packet)):
        assert_same_both_ways(packet[:cut], version)
        assert_same_both_ways(with_true_length(packet[:cut]), version)


@pytest.mark.parametrize("seed", range(len(DAMAGE_SEEDS)), ids=lambda i: "%d.%d" % DAMAGE_SEEDS[i][1])
def test_every_count_made_absurd(seed):
    packet, version = DAMAGE_SEEDS[seed]
    for offset in range(4, len(packet) - 3):
        for count in (-1, 2**31 - 1, 300, 2):
            assert_same_both_ways(packet[:offset] + struct.pack("<i", count) + packet[offset + 4:], version)


@PROPERTY
@given(st.sampled_from(DAMAGE_SEEDS), st.data())
def test_random_bit_and_byte_flips(seed, data):
    packet, version = seed
    mutated = bytearray(packet)
    for _ in range(data.draw(st.integers(1, 6))):
        position = data.draw(st.integers(4, len(packet) - 1))
        if data.draw(st.booleans()):
            mutated[position] ^= 1 << data.draw(st.integers(0, 7))
        else:
            mutated[position] = data.draw(st.integers(0, 255))
    assert_same_both_ways(bytes(mutated), version)


@PROPERTY
@given(st.sampled_from(DAMAGE_SEEDS), st.binary(min_size=1, max_size=16), st.data())
def test_random_insertions_and_deletions(seed, chunk, data):
    packet, version = seed
    at = data.draw(st.integers(4, len(packet)))
    if data.draw(st.booleans()):
        mutated = packet[:at] + chunk + packet[at:]
    else:
        mutated = packet[:at] + packet[at + len(chunk):]
    assert_same_both_ways(with_true_length(mutated), version)


# ---------------------------------------------------------------- reference counting

def _rss_bytes() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@needs_compiled
@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="RSS read from /proc")
def test_no_leaks_over_200k_decodes():
    fast = frame_decode._frame_fast.decode_frame
    real = (MOTIVE_21 / "mocapframe_packet_v3.bin").read_bytes()
    real_flags = frame_decode.layout_flags(layout((3, 0)))
    others = [(p, frame_decode.layout_flags(layout(v))) for p, v in DAMAGE_SEEDS]
    rng = random.Random(3)
    damaged = []  # truncations and flips the C decoder declines part-way (partial lists freed)
    for packet, flags in others:
        for _ in range(50):
            cut = rng.randrange(4, len(packet))
            damaged.append((packet[:cut], flags))
            flipped = bytearray(packet)
            flipped[rng.randrange(4, len(packet))] ^= 0xFF
            damaged.append((bytes(flipped), flags))

    def run(rounds):
        for _ in range(rounds):
            fast(real, 4, len(real), real_flags)
        for _ in range(rounds // 1000):
            for packet, flags in others:
                fast(packet, 4, len(packet), flags)
            for packet, flags in damaged:
                fast(packet, 4, len(packet), flags)

    run(20_000)  # warm up: free lists and allocator arenas reach their steady size
    before = _rss_bytes()
    run(200_000)
    growth = _rss_bytes() - before
    # one leaked float per decode would be 4.8 MB here
    assert growth < 2 << 20, f"RSS grew by {growth} bytes"
