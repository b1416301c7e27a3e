"""Independent cross-check: optirx 1.9 (the reference pure-Python decoder, 2.x only) reads
our encoder's 2.5/2.7/2.9 frames to the same values as our decoder."""
import struct

import pytest

from tests.natnet.natnet_samples import MOTIVE_21, large_29_frame, rich_frame
from pbdcell import natnet

optirx = pytest.importorskip("optirx")


def assert_same_as_optirx(packet, version):
    ours = natnet.decode(packet, version)
    theirs = optirx.unpack(packet, version=version + (0, 0))
    assert theirs.frameno == ours["frame"]
    assert {name.decode(): [list(p) for p in markers] for name, markers in theirs.sets.items()} == {
        s["name"]: s["markers"] for s in ours["marker_sets"]}
    assert [list(p) for p in theirs.other_markers] == ours["unlabeled_markers"]

    def same_bodies(their_bodies, our_bodies):
        assert len(their_bodies) == len(our_bodies)
        for t, o in zip(their_bodies, our_bodies):
            assert (t.id, list(t.position), list(t.orientation)) == (o["id"], o["position"], o["orientation"])
            assert [list(p) for p in t.markers] == o["markers"]
            assert (list(t.mrk_ids), list(t.mrk_sizes), t.mrk_mean_error) == (
                o["marker_ids"], o["marker_sizes"], o["mean_error"])
            assert t.tracking_valid == o["tracking_valid"]
    same_bodies(theirs.rigid_bodies, ours["rigid_bodies"])
    assert [s.id for s in theirs.skeletons] == [s["id"] for s in ours["skeletons"]]
    for t, o in zip(theirs.skeletons, ours["skeletons"]):
        same_bodies(t.rigid_bodies, o["rigid_bodies"])
    assert [(m.id, list(m.position), m.size, m.occluded, m.point_cloud_solved, m.model_solved)
            for m in theirs.labeled_markers] == [
        (m["id"], m["position"], m["size"], *(natnet.marker_flags(m["params"])[flag] for flag in
                                              ("occluded", "point_cloud_solved", "model_solved")))
        for m in ours["labeled_markers"]]
    assert theirs.latency == ours["latency"]
    assert theirs.timecode == (ours["timecode"], ours["timecode_subframe"])
    assert theirs.timestamp == ours["timestamp"]
    assert theirs.is_recording == ours["recording"]
    assert theirs.tracked_models_changed == ours["tracked_models_changed"]


@pytest.mark.parametrize("version", [(2, 5), (2, 6), (2, 7), (2, 9)], ids=lambda v: "%d.%d" % v)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_encoder_made_2x_frames_agree_with_optirx(version, seed):
    # optirx refuses force plates ("not supported"): leave them out
    frame = rich_frame(version, seed=seed, force_plates=False)
    assert_same_as_optirx(natnet.encode(frame, version), version)


@pytest.mark.parametrize("with_marker_sets", [True, False])
def test_large_29_frame_agrees_with_optirx(with_marker_sets):
    assert_same_as_optirx(natnet.encode(large_29_frame(with_marker_sets=with_marker_sets), (2, 9)), (2, 9))


@pytest.mark.parametrize("version", [(2, 5), (2, 9)], ids=lambda v: "%d.%d" % v)
def test_mixed_marker_counts_agree_with_optirx(version):
    bodies = [{"id": i, "markers": [[0.1 * i, 0.5, float(k)] for k in range(count)],
               "marker_ids": list(range(count)), "marker_sizes": [0.25] * count, "tracking_valid": True}
              for i, count in enumerate([4, 4, 2, 4], start=1)]
    assert_same_as_optirx(natnet.encode({"message": "FRAMEOFDATA", "rigid_bodies": bodies}, version), version)


def test_real_30_frame_as_29_agrees_with_optirx():
    frame = natnet.decode((MOTIVE_21 / "mocapframe_packet_v3.bin").read_bytes(), (3, 0))
    assert_same_as_optirx(natnet.encode(frame, (2, 9)), (2, 9))


def test_sender_packet_agrees_with_optirx():
    packet = natnet.encode({"message": "SERVERINFO", "app_name": "NatNetLib",
                            "app_version": [2, 9, 0, 0], "natnet_version": [2, 9, 0, 0]}, (2, 9))
    theirs = optirx.unpack(packet, version=(2, 9, 0, 0))
    assert (theirs.appname, theirs.version, theirs.natnet_version) == (b"NatNetLib", (2, 9, 0, 0), (2, 9, 0, 0))


def test_optirx_cannot_read_30_so_known_values_stand_in():
    # optirx 1.9 has no 3.0 layout; the real 3.0 frame is checked against the values
    # published with the capture in test_real_packets.py instead.
    packet = (MOTIVE_21 / "mocapframe_packet_v3.bin").read_bytes()
    with pytest.raises(struct.error):
        optirx.unpack(packet, version=(3, 0, 0, 0))
