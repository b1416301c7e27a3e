"""Decoded NatNet frames to bus messages, for every version."""
import numpy as np
import pytest

from pbdcell import natnet
from pbdcell.mocap import mocap_frame_message

FRAME = {
    "message": "FRAMEOFDATA", "frame": 5, "timestamp": 1.25,
    "labeled_markers": [
        {"id": 1 << 16 | 1, "position": [0.1, 0.2, 0.3], "size": 0.01, "params": 0x04},
        {"id": 1 << 16 | 2, "position": [0.0, 0.0, 0.0], "size": 0.01, "params": 0x01},  # occluded
        {"id": 50001, "position": [0.4, 0.5, 0.6], "size": 0.01, "params": 0x10},
    ],
    "unlabeled_markers": [[0.4, 0.5, 0.6]],
    "rigid_bodies": [{"id": 1, "position": [0.1, 0.2, 0.3], "orientation": [0, 0, 0, 1], "mean_error": 0.0002,
                      "tracking_valid": True}],
}


@pytest.mark.parametrize("version", [(2, 5), (2, 6), (2, 9), (3, 0), (4, 1), (4, 2)])
def test_every_visible_marker_once_in_mm(version):
    frame = natnet.decode(natnet.encode(FRAME, version), version)
    message = mocap_frame_message(frame, seq=0, source="natnet", receive_time_ns=1)
    assert message["frame"] == 5
    expected = [[100, 200, 300], [400, 500, 600]]
    if version < (2, 6):  # no marker params yet: an occluded marker cannot be told apart
        expected.insert(1, [0, 0, 0])
    assert np.allclose(message["markers_mm"], expected, atol=1e-3)
    assert message["rigid_bodies"][0]["position_mm"] == pytest.approx([100, 200, 300], abs=1e-3)
    if version >= (2, 7):
        assert message["mocap_timestamp_s"] == pytest.approx(1.25)


def test_streams_without_labeled_markers_use_the_unlabeled_list():
    frame = {"message": "FRAMEOFDATA", "frame": 1, "unlabeled_markers": [[0.001, 0.002, 0.003]]}
    message = mocap_frame_message(natnet.decode(natnet.encode(frame, (2, 5)), (2, 5)), seq=0, source="natnet",
                                  receive_time_ns=1)
    assert np.allclose(message["markers_mm"], [[1, 2, 3]]) and message["mocap_timestamp_s"] is None
