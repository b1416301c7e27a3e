"""Encoder-made messages in every version: decode back to what was given, re-encode byte-exact,
and convert a real frame between versions."""
import json

import pytest

from tests.natnet.natnet_samples import ALL_VERSIONS, MOTIVE_21, assert_subset, rich_frame, rich_modeldef
from pbdcell import natnet
from pbdcell.natnet.versions import layout


def roundtrip(message, version):
    packet = natnet.encode(message, version)
    decoded = natnet.decode(packet, version)
    assert natnet.encode(decoded, version) == packet
    # the decoded dict is plain JSON and survives it unchanged
    assert json.loads(json.dumps(decoded)) == decoded
    assert natnet.decode(natnet.encode(json.loads(json.dumps(decoded)), version), version) == decoded
    return packet, decoded


@pytest.mark.parametrize("version", ALL_VERSIONS, ids=lambda v: "%d.%d" % v)
def test_full_frame_roundtrip(version):
    given = rich_frame(version, seed=version[0] * 100 + version[1])
    packet, decoded = roundtrip(given, version)
    assert_subset(given, decoded)
    lay = layout(version)
    assert len(decoded["skeletons"][0]["rigid_bodies"]) == 2
    assert bool(decoded["assets"]) == lay.assets
    assert bool(decoded["force_plates"]) == lay.force_plates
    assert bool(decoded["devices"]) == lay.devices
    assert (decoded["timestamp"] is None) == (lay.timestamp is None)
    assert (decoded["labeled_markers"][0]["residual"] is None) == (not lay.labeled_marker_residual)
    if lay.frame_params:
        assert decoded["params"] == 1 and decoded["recording"] is True
        # the SDK's cross-check: params sit 6 bytes before the end of the payload
        assert int.from_bytes(packet[-6:-4], "little") == decoded["params"]
    for marker in decoded["labeled_markers"]:
        assert marker["id"] == marker["model_id"] << 16 | marker["marker_id"]


@pytest.mark.parametrize("version", ALL_VERSIONS, ids=lambda v: "%d.%d" % v)
def test_full_modeldef_roundtrip(version):
    given = rich_modeldef(version)
    _, decoded = roundtrip(given, version)
    assert_subset(given, decoded)
    types = [d["type"] for d in decoded["descriptions"]]
    lay = layout(version)
    assert ("force_plate" in types) == lay.device_descriptions
    assert ("asset" in types) == lay.asset_descriptions


@pytest.mark.parametrize("version", ALL_VERSIONS, ids=lambda v: "%d.%d" % v)
def test_empty_frame_from_nothing(version):
    packet, decoded = roundtrip({"message": "FRAMEOFDATA"}, version)
    assert decoded["frame"] == 0 and decoded["rigid_bodies"] == [] and decoded["labeled_markers"] == []


def test_simulator_style_partial_frame():
    packet = natnet.encode({"message": "FRAMEOFDATA", "frame": 7, "timestamp": 1.5, "labeled_markers": [
        {"model_id": 1, "marker_id": 2, "position": [0.5, 0.25, -1.0], "size": 0.015625}]}, (3, 0))
    f = natnet.decode(packet, (3, 0))
    assert f["frame"] == 7 and f["timestamp"] == 1.5
    (m,) = f["labeled_markers"]
    assert (m["id"], m["position"], m["size"], m["params"], m["residual"]) == (
        65538, [0.5, 0.25, -1.0], 0.015625, 0, 0.0)
    rb_packet = natnet.encode({"message": "FRAMEOFDATA", "rigid_bodies": [{"id": 3}]}, (3, 0))
    (rb,) = natnet.decode(rb_packet, (3, 0))["rigid_bodies"]
    assert rb["orientation"] == [0.0, 0.0, 0.0, 1.0] and rb["tracking_valid"] is False


def test_flags_and_params_combine():
    marker = {"id": 5, "params": 0x40, "occluded": True, "unlabeled": False}
    f = natnet.decode(natnet.encode({"message": "FRAMEOFDATA", "labeled_markers": [marker]}, (4, 2)), (4, 2))
    assert f["labeled_markers"][0]["params"] == 0x41
    negative = {"message": "FRAMEOFDATA", "rigid_bodies": [{"params": -1}]}
    (rb,) = natnet.decode(natnet.encode(negative, (3, 0)), (3, 0))["rigid_bodies"]
    assert rb["params"] == 0xFFFF and rb["tracking_valid"]


def test_real_frame_converts_to_42_and_back_byte_exact():
    real = (MOTIVE_21 / "mocapframe_packet_v3.bin").read_bytes()
    frame = natnet.decode(real, (3, 0))
    as_42 = natnet.encode(frame, (4, 2))
    frame_42 = natnet.decode(as_42, (4, 2))
    assert len(as_42) == len(real) + 8 * 4 + 4 + 8  # 8 byte counts, asset count, precision stamp
    assert natnet.encode(frame_42, (3, 0)) == real
    assert {k: v for k, v in frame_42.items() if not k.startswith("precision")} == \
        {k: v for k, v in frame.items() if not k.startswith("precision")}


def test_real_frame_converts_to_29_and_back():
    real = (MOTIVE_21 / "mocapframe_packet_v3.bin").read_bytes()
    frame = natnet.decode(real, (3, 0))
    frame_29 = natnet.decode(natnet.encode(frame, (2, 9)), (2, 9))
    # 2.9 has no residuals, no camera stamps; it has the latency float and RB marker blocks
    for key in ("frame", "marker_sets", "unlabeled_markers", "skeletons", "force_plates",
                "timecode", "timecode_subframe", "timestamp", "params"):
        assert frame_29[key] == frame[key], key
    assert frame_29["devices"] == [] and frame_29["camera_mid_exposure"] is None
    for a, b in zip(frame["rigid_bodies"], frame_29["rigid_bodies"], strict=True):
        assert a == b
    for a, b in zip(frame["labeled_markers"], frame_29["labeled_markers"], strict=True):
        assert {**a, "residual": None} == b
    back = natnet.decode(natnet.encode(frame_29, (3, 0)), (3, 0))
    assert back["rigid_bodies"] == frame["rigid_bodies"]
    assert [m["position"] for m in back["labeled_markers"]] == [m["position"] for m in frame["labeled_markers"]]
    assert back["timestamp"] == frame["timestamp"]


def test_real_modeldef_converts_to_42_and_back():
    real = (MOTIVE_21 / "modeldef_packet_v3.bin").read_bytes()
    models = natnet.decode(real, (3, 0))
    models_42 = natnet.decode(natnet.encode(models, (4, 2)), (4, 2))
    assert models_42["descriptions"][0]["orientation_offset"] == [0.0, 0.0, 0.0, 1.0]
    assert [m["name"] for m in models_42["descriptions"][0]["markers"]] == [""] * 5
    assert natnet.encode(models_42, (3, 0)) == real


def test_41_byte_counts_are_section_sizes():
    frame = {"message": "FRAMEOFDATA", "unlabeled_markers": [[1.0, 2.0, 3.0]] * 3}
    packet = natnet.encode(frame, (4, 1))
    # header 4, frame 4, marker sets (count 0, size 0), unlabeled (count 3, size 36)
    assert packet[16:24] == (3).to_bytes(4, "little") + (36).to_bytes(4, "little")


def test_41_mismatched_byte_count_is_kept():
    packet = bytearray(natnet.encode({"message": "FRAMEOFDATA"}, (4, 1)))
    packet[12:16] = (99).to_bytes(4, "little")  # marker-set section size
    frame = natnet.decode(bytes(packet), (4, 1))
    assert frame["section_sizes"] == {"marker_sets": 99}
    assert natnet.encode(frame, (4, 1)) == bytes(packet)


def test_41_unknown_description_type_is_skipped_and_kept():
    known = natnet.encode({"message": "MODELDEF", "descriptions": [
        {"type": "unknown", "type_id": 42, "payload": "0102"},
        {"type": "marker_set", "name": "all", "markers": []}]}, (4, 1))
    models = natnet.decode(known, (4, 1))
    assert models["descriptions"][0] == {"type": "unknown", "type_id": 42, "payload": "0102"}
    assert models["descriptions"][1]["name"] == "all"
    with pytest.raises(natnet.NatNetError, match="unknown data description type 42"):
        natnet.decode(natnet.encode({"message": "MODELDEF"}, (3, 0))[:4].replace(b"\x04\x00", b"\x0c\x00")
                      + b"\x01\x00\x00\x00" + (42).to_bytes(4, "little") + b"\x00" * 4, (3, 0))


@pytest.mark.parametrize("version", [(2, 5), (2, 9)], ids=lambda v: "%d.%d" % v)
def test_2x_rigid_bodies_with_different_marker_counts(version):
    bodies = [{"id": i, "markers": [[float(i), float(k), 0.5] for k in range(count)],
               "marker_ids": list(range(count)), "marker_sizes": [0.25] * count, "tracking_valid": True}
              for i, count in enumerate([3, 3, 5, 0, 3], start=1)]
    packet, decoded = roundtrip({"message": "FRAMEOFDATA", "rigid_bodies": bodies}, version)
    assert [len(rb["markers"]) for rb in decoded["rigid_bodies"]] == [3, 3, 5, 0, 3]
    assert_subset(bodies if version >= (2, 6) else [{k: v for k, v in rb.items() if k != "tracking_valid"}
                                                    for rb in bodies], decoded["rigid_bodies"])
