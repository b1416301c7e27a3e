"""Real Motive 2.1 / NatNet 3.0 packets: the values the fixture README and natnet.md give,
byte-exact re-encoding, and the whole pcapng against NaturalPoint's SampleClient printout."""
import re
from decimal import ROUND_HALF_UP, Decimal

import pytest
from pytest import approx

from tests.natnet.natnet_samples import MOTIVE_21
from pbdcell import natnet
from pbdcell.natnet.pcap import read_udp_datagrams

V3 = (3, 0)
PACKETS = sorted(MOTIVE_21.glob("*.bin"))


def load(name):
    return (MOTIVE_21 / name).read_bytes()


@pytest.mark.parametrize("path", PACKETS, ids=lambda p: p.name)
def test_every_real_packet_reencodes_byte_exact(path):
    packet = path.read_bytes()
    assert natnet.encode(natnet.decode(packet, V3), V3) == packet


def test_mocap_frame_values():
    f = natnet.decode(load("mocapframe_packet_v3.bin"), V3)
    assert f["message"] == "FRAMEOFDATA" and f["frame"] == 162734
    assert f["marker_sets"] == [] and len(f["unlabeled_markers"]) == 5
    (rb,) = f["rigid_bodies"]
    assert rb["id"] == 2
    assert rb["position"] == approx([0.1744466, 1.4471314, -0.7343040], abs=1e-7)
    assert rb["orientation"] == approx([-0.05459423, 0.5099482, 0.04370357, -0.8573577], abs=1e-7)
    assert rb["mean_error"] == approx(0.0005152203, rel=1e-6)
    assert rb["tracking_valid"] is True and rb["params"] == 1
    assert f["skeletons"] == [] and f["force_plates"] == [] and f["devices"] == []
    markers = f["labeled_markers"]
    assert len(markers) == 6
    first, last = markers[0], markers[5]
    assert (first["model_id"], first["marker_id"], first["params"]) == (2, 1, 10)
    assert first["position"] == approx([0.1272162, 1.5050275, -0.8858284], abs=1e-7)
    assert first["size"] == approx(0.02143982, rel=1e-6)
    assert first["residual"] == approx(0.0002074828, rel=1e-6)
    flags = natnet.marker_flags(first["params"])
    assert flags["point_cloud_solved"] and flags["has_model"] and not flags["unlabeled"]
    assert (last["model_id"], last["marker_id"], last["params"]) == (0, 50007, 18)
    assert last["position"] == approx([0.1708117, 1.5076591, -0.8402346], abs=1e-7)
    assert natnet.marker_flags(last["params"])["unlabeled"] and not natnet.marker_flags(last["params"])["has_model"]
    assert last["residual"] == approx(0.0005593782, rel=1e-6)
    assert (f["timecode"], f["timecode_subframe"]) == (0, 0)
    assert f["timestamp"] == 1356.1166666666666
    assert (f["camera_mid_exposure"], f["camera_data_received"], f["transmit_timestamp"]) == (
        1416497730518, 1416497745808, 1416497748722)
    assert f["params"] == 0 and f["latency"] is None and f["precision_timestamp_secs"] is None
    # latencies SampleClient printed for this frame, from the server clock of SERVERINFO
    clock = natnet.decode(load("serverinfo_packet_v3.bin"), V3)["clock_frequency_hz"]
    system_ms = (f["transmit_timestamp"] - f["camera_mid_exposure"]) / clock * 1e3
    software_ms = (f["transmit_timestamp"] - f["camera_data_received"]) / clock * 1e3
    assert f"{system_ms:.2f}" == "5.50" and f"{software_ms:.2f}" == "0.88"


def test_occluded_frame_values():
    f = natnet.decode(load("mocapframe_packet_occluded_v3.bin"), V3)
    assert f["frame"] == 269007
    assert [(s["name"], len(s["markers"])) for s in f["marker_sets"]] == [("FakeTree", 5), ("all", 5)]
    (rb,) = f["rigid_bodies"]
    assert rb["id"] == 7
    assert rb["position"] == approx([-0.154132, 0.282945, 0.470664], abs=1e-6)
    assert rb["orientation"] == approx([-0.000334, -0.000148, 0.005249, -0.999986], abs=1e-6)
    markers = f["labeled_markers"]
    assert [(m["model_id"], m["marker_id"]) for m in markers] == [(7, 2), (7, 3), (7, 4), (7, 5)]
    assert markers[0]["params"] == 11 and natnet.marker_flags(11)["occluded"]
    assert not any(m["params"] & natnet.MARKER_OCCLUDED for m in markers[1:])
    assert f["timestamp"] == approx(8966.9, abs=1e-3)
    assert (f["camera_mid_exposure"], f["camera_data_received"], f["transmit_timestamp"]) == (
        8642283567331, 8642283582567, 8642283586925)


def test_modeldef_values():
    m = natnet.decode(load("modeldef_packet_v3.bin"), V3)
    rb, set1, set2 = m["descriptions"]
    assert (rb["type"], rb["name"], rb["id"], rb["parent_id"], rb["offset"]) == (
        "rigid_body", "RaceQuad", 2, -1, [0.0, 0.0, 0.0])
    assert len(rb["markers"]) == 5 and all(mk["active_label"] == 0 for mk in rb["markers"])
    assert rb["markers"][0]["position"] == approx([0.16115899, 0.0350516, -0.0321813], abs=1e-7)
    assert set1 == {"type": "marker_set", "name": "RaceQuad", "markers": [f"Marker{i}" for i in range(1, 6)]}
    assert set2 == {"type": "marker_set", "name": "all", "markers": [f"RaceQuad_{i}" for i in range(1, 6)]}


def test_serverinfo_values():
    s = natnet.decode(load("serverinfo_packet_v3.bin"), V3)
    assert (s["app_name"], s["app_version"], s["natnet_version"]) == ("Motive", [2, 1, 0, 0], [3, 0, 0, 0])
    assert (s["clock_frequency_hz"], s["data_port"], s["multicast"], s["multicast_address"]) == (
        3312787, 1511, True, "239.255.42.99")
    assert s["app_name_garbage"].startswith("6962")  # "ib": Motive's uninitialised buffer, kept


@pytest.mark.parametrize("name, message", [("connect_packet_v3.bin", "CONNECT"),
                                           ("discovery_packet_v3.bin", "DISCOVERY")])
def test_hello_values(name, message):
    c = natnet.decode(load(name), V3)
    assert (c["message"], c["app_name"], c["app_version"], c["natnet_version"]) == (
        message, "NatNetLib", [3, 0, 0, 0], [3, 0, 0, 0])


def test_echo_and_request_values():
    assert natnet.decode(load("echorequest_packet_v3.bin"), V3) == {
        "message": "ECHOREQUEST", "client_timestamp": 278554190}
    assert natnet.decode(load("echoresponse_packet_v3.bin"), V3) == {
        "message": "ECHORESPONSE", "client_timestamp": 278554190, "server_ticks": 1416498545924}
    assert natnet.decode(load("requestmodeldef_packet_v3.bin"), V3) == {"message": "REQUEST_MODELDEF"}


# ---------------------------------------------------------------- the capture

@pytest.fixture(scope="module")
def capture():
    datagrams = read_udp_datagrams((MOTIVE_21 / "raw" / "traffic.pcapng").read_bytes())
    return [(d, natnet.decode(d.payload, V3)) for d in datagrams]


def test_capture_decodes_completely_and_reencodes(capture):
    for datagram, message in capture:
        assert natnet.encode(message, V3) == datagram.payload
    frames = [m for _, m in capture if m["message"] == "FRAMEOFDATA"]
    assert [f["frame"] for f in frames] == list(range(162734, 163252))
    assert all(len(f["rigid_bodies"]) == 1 and len(f["labeled_markers"]) == 6 for f in frames)
    steps = {round((b["timestamp"] - a["timestamp"]) * 120, 9) for a, b in zip(frames, frames[1:])}
    assert steps == {1.0}
    assert frames[-1]["rigid_bodies"][0]["position"] == approx([0.174437, 1.447132, -0.734313], abs=1e-6)
    on_data_port = {d.dst for d, m in capture if m["message"] == "FRAMEOFDATA"}
    assert on_data_port == {("239.255.42.99", 1511)}


def test_capture_handshake(capture):
    messages = [m for _, m in capture if m["message"] != "FRAMEOFDATA"]
    kinds = [m["message"] for m in messages]
    for kind, count in [("DISCOVERY", 1), ("CONNECT", 1), ("SERVERINFO", 2), ("MODELDEF", 1),
                        ("REQUEST_MODELDEF", 1), ("UNRECOGNIZED_REQUEST", 1),
                        ("ECHOREQUEST", 9), ("ECHORESPONSE", 9)]:
        assert kinds.count(kind) == count, kind
    requests = [m["command"] for m in messages if m["message"] == "REQUEST"]
    assert requests[1:] == ["FrameRate", "AnalogSamplesPerMocapFrame", "TestRequest"]
    assert requests[0].startswith("service20,-1,")
    responses = [(m["value"], m["value_type"]) for m in messages if m["message"] == "RESPONSE"]
    assert responses[1:] == [(120.0, "float"), (0, "int")]


FLOAT = r"(-?\d+\.\d\d)"


def two_decimals(value: float) -> str:
    """printf("%.2f") as the SampleClient's (older MSVC) C runtime does it: the value is first
    cut to 17 significant digits, then rounded half away from zero (1356.175 -> "1356.18")."""
    return str(Decimal(f"{value:.17g}").quantize(Decimal("0.01"), ROUND_HALF_UP))


def sample_client_frames():
    """frame id -> the values SampleClient printed (2 decimals, as text)."""
    text = (MOTIVE_21 / "raw" / "SampleClient_output.txt").read_text(errors="replace")
    frames = {}
    for block in re.split(r"(?=^FrameID : )", text, flags=re.M)[1:]:
        frame_id = int(re.match(r"FrameID : (\d+)", block).group(1))
        rigid = re.search(r"Rigid Body \[ID=(\d+)\s+Error=(\S+)\s+Valid=(\d)\]\s*\n\s*x\s+y\s+z\s+qx\s+qy"
                          r"\s+qz\s+qw\s*\n\s*" + r"\s+".join([FLOAT] * 7), block)
        labeled = re.findall(r"Labeled Marker \[ModelID=(\d+), MarkerID=(\d+), Occluded=(\d), "
                             r"PCSolved=(\d), ModelSolved=(\d)\] \[size=" + FLOAT + r"\] \[pos="
                             + ",".join([FLOAT] * 3) + r"\]", block)
        others = re.findall(r"Other Marker \d+ : " + r"\s+".join([FLOAT] * 3), block)
        timestamp = re.search(r"Timestamp : " + FLOAT, block).group(1)
        frames[frame_id] = {"rigid": rigid.groups(), "labeled": labeled, "others": others,
                            "timestamp": timestamp}
    return frames


def test_capture_matches_sample_client(capture):
    printed = sample_client_frames()
    assert len(printed) == 251 and min(printed) == 162734 and max(printed) == 162984
    decoded = {m["frame"]: m for _, m in capture if m["message"] == "FRAMEOFDATA"}
    two = two_decimals
    for frame_id, want in printed.items():
        f = decoded[frame_id]
        (rb,) = f["rigid_bodies"]
        assert want["rigid"][0] == str(rb["id"]) and want["rigid"][1] == two(rb["mean_error"])
        assert want["rigid"][2] == str(int(rb["tracking_valid"]))
        assert list(want["rigid"][3:]) == [two(v) for v in rb["position"] + rb["orientation"]]
        flags = [natnet.marker_flags(m["params"]) for m in f["labeled_markers"]]
        assert want["labeled"] == [
            (str(m["model_id"]), str(m["marker_id"]), str(int(fl["occluded"])),
             str(int(fl["point_cloud_solved"])), str(int(fl["model_solved"])), two(m["size"]),
             *map(two, m["position"])) for m, fl in zip(f["labeled_markers"], flags)]
        assert want["others"] == [tuple(map(two, p)) for p in f["unlabeled_markers"]]
        assert want["timestamp"] == two(f["timestamp"])
