import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pbdcell.tracking import TrackingError, tip_from_rigid_body


def test_pivot_at_tip_returns_the_position():
    quat = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_quat()
    np.testing.assert_allclose(tip_from_rigid_body([1.0, 2.0, 3.0], quat), [1, 2, 3])


def test_offset_is_rotated_into_the_world():
    quat = Rotation.from_euler("z", 90, degrees=True).as_quat()  # x -> y
    np.testing.assert_allclose(tip_from_rigid_body([0, 0, 0], quat, [0, 0, 0]), [0, 0, 0])
    np.testing.assert_allclose(tip_from_rigid_body([10, 0, 0], quat, [100, 0, 0]), [10, 100, 0], atol=1e-12)


def test_non_unit_quaternion_is_refused():
    with pytest.raises(TrackingError, match="unit quaternion"):
        tip_from_rigid_body([0, 0, 0], [0, 0, 0, 2])
