import numpy as np
from scipy.spatial.transform import Rotation

from pbdcell.geometry import quat_xyzw_from_matrix


def test_quaternion_matches_scipy_for_random_and_half_turn_rotations():
    rotations = Rotation.random(500, random_state=1)
    half_turns = Rotation.from_rotvec(np.pi * np.eye(3))
    for r in [*rotations, *half_turns, Rotation.identity()]:
        expected = r.as_quat()
        expected = expected if expected[3] >= 0 else -expected
        q = np.array(quat_xyzw_from_matrix(r.as_matrix()))
        assert np.allclose(q, expected, atol=1e-12) or np.allclose(q, -expected, atol=1e-12)
        assert Rotation.from_quat(q).approx_equal(r, atol=1e-12)
