"""Torch orientation from welding practice, and the Comau ZYZ convention."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pbdcell.planning.orientation import (OrientationError, aws_angles_deg, matrix_from_zyz, tool_rotations,
                                          torch_axes, torch_poses, zyz_from_matrix)

RNG = np.random.default_rng(11)


def test_flat_plate_default_is_ten_degrees_push():
    travel = np.array([[1, 0, 0], [0, -1, 0], [0.6, 0.8, 0]])
    expected = np.cos(np.radians(10)) * np.array([0, 0, -1]) + np.sin(np.radians(10)) * travel
    np.testing.assert_allclose(torch_axes(travel), expected, atol=1e-12)


def test_travel_on_a_sloping_seam_leans_against_the_plate_not_the_slope():
    z = torch_axes(np.array([[1, 0, 0.2]]), travel_angle_deg=0)
    np.testing.assert_allclose(z, [[0, 0, -1]], atol=1e-12)


@pytest.mark.parametrize("work, travel", [(90, 10), (45, 0), (60, -15), (120, 25), (90, 0)])
def test_aws_angles_recomputed_from_the_pose_equal_the_settings(work, travel):
    directions = RNG.normal(size=(20, 3))
    directions[:, 2] *= 0.1
    z = torch_axes(directions, work, travel)
    work_back, travel_back = aws_angles_deg(z, directions)
    np.testing.assert_allclose(work_back, work, atol=1e-9)
    np.testing.assert_allclose(travel_back, travel, atol=1e-9)


def test_work_angle_below_90_leans_the_torch_body_left_of_travel():
    z, = torch_axes(np.array([[1.0, 0, 0]]), work_angle_deg=60, travel_angle_deg=0)
    # Torch body is at -z from the tip; left of +X travel on a plate is +Y.
    assert -z[1] > 0 and z[2] < 0


def test_roll_is_fixed_to_the_work_so_the_wrist_does_not_wind_up():
    """Around a full circle of travel, tool X stays within the lean of the reference."""
    angles = np.linspace(0, 2 * np.pi, 73)
    travel = np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)])
    R = tool_rotations(torch_axes(travel))
    tool_x = R[:, :, 0]
    assert np.degrees(np.arccos(np.clip(tool_x @ [-1, 0, 0], -1, 1))).max() <= 10 + 1e-9
    # The pose changes by no more than twice the lean around the whole circle.
    relative = Rotation.from_matrix(R[0]).inv() * Rotation.from_matrix(R)
    assert np.degrees(relative.magnitude()).max() <= 20 + 1e-9
    np.testing.assert_allclose(np.linalg.det(R), 1)
    np.testing.assert_allclose(np.einsum("nij,nik->njk", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)


def test_torch_pointing_down_with_default_roll_is_comau_tool_down():
    R = tool_rotations(np.array([[0, 0, -1.0]]))[0]
    np.testing.assert_allclose(R, np.diag([-1, 1, -1]), atol=1e-12)
    np.testing.assert_allclose(zyz_from_matrix(R), [0, 180, 0], atol=1e-9)


def test_torch_along_the_roll_reference_still_gets_a_frame():
    R = tool_rotations(np.array([[-1.0, 0, 0]]))[0]
    np.testing.assert_allclose(R[:, 2], [-1, 0, 0])
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_zyz_matches_scipy_intrinsic_zyz_and_round_trips():
    angles = np.column_stack([RNG.uniform(-180, 180, 200), RNG.uniform(1, 179, 200), RNG.uniform(-180, 180, 200)])
    R = Rotation.from_euler("ZYZ", angles, degrees=True).as_matrix()
    # R = Rz(a) Ry(e) Rz(r), as a product of elementary rotations:
    a, e, r = np.radians(angles[0])
    rz = lambda t: np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
    ry = lambda t: np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
    np.testing.assert_allclose(rz(a) @ ry(e) @ rz(r), R[0], atol=1e-12)
    np.testing.assert_allclose(zyz_from_matrix(R), angles, atol=1e-9)


@pytest.mark.parametrize("angles", [[30, 0, 50], [30, 180, -50], [0, 180, 0], [-170, 0, 20], [90, 180, 90]])
def test_zyz_gimbal_cases_round_trip_the_rotation(angles):
    R = matrix_from_zyz(angles)
    back = zyz_from_matrix(R)
    np.testing.assert_allclose(matrix_from_zyz(back), R, atol=1e-12)
    assert back[0] == 0 and back[1] in (0, 180)


def test_quaternions_are_the_same_rotation_scalar_last():
    travel = RNG.normal(size=(10, 3))
    zyz, quat = torch_poses(travel)
    np.testing.assert_allclose(Rotation.from_quat(quat).as_matrix(), matrix_from_zyz(zyz), atol=1e-12)


def test_degenerate_directions_are_refused():
    with pytest.raises(OrientationError, match="surface normal"):
        torch_axes(np.array([[0, 0, 1.0]]))
