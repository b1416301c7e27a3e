"""Robot-assisted transform, TCP check by rotation, residual map, lift-off frames."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pbdcell.calibration.errors import CalibrationError
from pbdcell.calibration.robot_assisted import (
    corrected_tips, fit_residual_map, fit_transform, tcp_offset_from_rotation)

POSES = np.array([[x, y, z] for x in (0.0, 200.0, 400.0) for y in (-400.0, -200.0, 0.0) for z in (0.0, 30.0, 60.0)])


def test_the_transform_is_recovered_from_noisy_parked_poses():
    R = Rotation.from_euler("xyz", [10, -5, 30], degrees=True).as_matrix()
    origin = np.array([100.0, -20.0, 900.0])
    rng = np.random.default_rng(1)
    measured = POSES @ R.T + origin + rng.normal(0, 0.02, POSES.shape)
    fitted_origin, fitted_R, rms = fit_transform(POSES, measured)
    assert fitted_origin == pytest.approx(origin, abs=0.05)
    assert fitted_R == pytest.approx(R, abs=1e-4)
    assert rms == pytest.approx(0.02 * np.sqrt(3), rel=0.3)
    with pytest.raises(CalibrationError):
        fit_transform(POSES[:, :1].repeat(3, axis=1), measured)  # all on a line


def test_a_tcp_offset_is_read_off_the_circle_the_tip_runs_on():
    e = np.array([0.3, -0.45, 0.0])
    centre = np.array([250.0, -300.0, 10.0])
    headings = np.radians([0.0, 90.0, 180.0, 270.0])
    tips = np.array([centre + Rotation.from_euler("z", h).apply(e) for h in headings])
    assert tcp_offset_from_rotation(headings, tips) == pytest.approx(e, abs=1e-9)
    with pytest.raises(CalibrationError):
        tcp_offset_from_rotation(headings[:2], tips[:2])


def test_the_residual_map_takes_off_a_smooth_distortion_the_rigid_fit_leaves():
    def distortion(p):  # a smooth, non-rigid error of the arm near the work (mm)
        return 0.4 * np.column_stack([np.sin(p[:, 0] / 300.0), np.cos(p[:, 1] / 250.0), p[:, 0] * p[:, 1] / 2e5])

    measured = POSES + distortion(POSES)
    origin, R, rms = fit_transform(POSES, measured)
    residual_map = fit_residual_map(POSES, measured, origin, R)
    inside = np.random.default_rng(2).uniform([50, -350, 10], [350, -50, 50], (200, 3))
    seen = inside + distortion(inside)  # where the bar sees a point the robot is sent to
    before = np.linalg.norm((seen - origin) @ R - inside, axis=1)
    after = np.linalg.norm((corrected_tips(seen, residual_map) - origin) @ R - inside, axis=1)
    assert rms > 0.1 and after.max() < before.max() / 4
