import numpy as np
import pytest

from pbdcell.robot import kinematics
from pbdcell.robot.kinematics import JointLimits, KinematicsError


def test_reference_poses_of_pdl2_md():
    # pdl2.md section 4: {0,0,-90,0,0,0} -> flange at x 1044, z 1485; with axis 5 at 90 the tool points down.
    assert np.allclose(kinematics.forward([0, 0, -90, 0, 0, 0])[:3, 3], [1044, 0, 1485])
    down = kinematics.forward([0, 0, -90, 0, 90, 0])
    assert np.allclose(down[:3, 3], [924, 0, 1365])
    assert np.allclose(down[:3, :3], np.diag([-1, 1, -1]), atol=1e-12)


def test_reach_matches_the_published_figure():
    assert kinematics.WRIST_REACH_MM == pytest.approx(1350.8, abs=0.1)
    assert kinematics.SHOULDER_OFFSET_MM + kinematics.WRIST_REACH_MM == pytest.approx(1650.8, abs=0.1)


def test_inverse_recovers_random_joint_vectors():
    rng = np.random.default_rng(7)
    for _ in range(300):
        joints = rng.uniform(kinematics.JOINT_MIN_DEG / 4, kinematics.JOINT_MAX_DEG / 4)
        pose = kinematics.forward(joints)
        solutions = kinematics.inverse(pose)
        assert solutions, joints
        for solution in solutions:
            assert np.allclose(kinematics.forward(solution), pose, atol=1e-6)
        assert min(np.max(np.abs(s - joints)) for s in solutions) < 1e-6


def test_out_of_reach_has_no_solution():
    pose = np.eye(4)
    pose[:3, 3] = [2500.0, 0.0, 600.0]
    assert kinematics.inverse(pose) == []
    with pytest.raises(KinematicsError, match="outside"):
        kinematics.nearest_solution(pose, np.zeros(6))


def test_joint_limits_filter_solutions():
    limits = JointLimits()
    assert limits.violations([0, 0, -90, 0, 90, 0]) == []
    assert limits.violations([0, -70, 0, 0, 0, 0]) == ["axis 2 at -70.00 deg is outside [-60, 155] deg"]
    pose = kinematics.forward([0, 0, -90, 0, 90, 0])
    assert all(not limits.violations(q) for q in kinematics.solutions_within(pose, limits))


def test_bad_input_is_refused():
    with pytest.raises(KinematicsError):
        kinematics.forward([0, 0, 0])
    with pytest.raises(KinematicsError):
        kinematics.inverse(np.full((4, 4), np.nan))


def test_nearest_solution_keeps_multi_turn_axes_continuous():
    previous = np.array([10.0, 20.0, -80.0, 170.0, 40.0, 350.0])
    pose = kinematics.forward(previous + [0, 0, 0, 20.0, 0, 20.0])     # axes 4 and 6 past +180 / +360
    nearest = kinematics.nearest_solution(pose, previous)
    assert np.allclose(nearest, previous + [0, 0, 0, 20.0, 0, 20.0], atol=1e-6)
    assert np.allclose(kinematics.forward(nearest), pose, atol=1e-6)
