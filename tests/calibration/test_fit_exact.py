"""Noise-free and invariance properties of both fits (algorithms.md 5.3)."""
import numpy as np
import pytest

from pbdcell.calibration import fit_user_frame
from pbdcell.calibration.montecarlo import SyntheticTest, frame_errors, synthetic_trial


@pytest.mark.parametrize("method", ["optimal", "paper"])
@pytest.mark.parametrize("radius, height", [(0.0, 0.0), (3.0, 80.0)])
def test_noise_free_traces_give_the_exact_frame_for_random_poses(method, radius, height):
    config = SyntheticTest(noise_mm=0.0, tip_radius_mm=radius, cuboid_height_mm=height)
    rng = np.random.default_rng(21)
    for _ in range(20):
        trial = synthetic_trial(config, rng)
        fit = fit_user_frame(trial.x_line, trial.y_line, tip_radius=radius, cuboid_height=height, method=method)
        errors = frame_errors(fit.origin, fit.rotation, trial.origin_mocap_mm, trial.R_mocap_from_user)
        assert errors["origin_mm"] < 1e-6
        assert errors["rotation_deg"] < 1e-6
        assert np.allclose(fit.rotation.T @ fit.rotation, np.eye(3), atol=1e-12)
        assert np.linalg.det(fit.rotation) == pytest.approx(1.0)


def test_noise_free_non_square_corner_gives_the_exact_frame_and_angle():
    config = SyntheticTest(noise_mm=0.0, edge_angle_deg=85.0, tip_radius_mm=4.0, cuboid_height_mm=30.0)
    trial = synthetic_trial(config, np.random.default_rng(2))
    fit = fit_user_frame(trial.x_line, trial.y_line, tip_radius=4.0, cuboid_height=30.0)
    errors = frame_errors(fit.origin, fit.rotation, trial.origin_mocap_mm, trial.R_mocap_from_user)
    assert errors["origin_mm"] < 1e-6 and errors["rotation_deg"] < 1e-6
    assert fit.edge_angle_deg == pytest.approx(85.0, abs=1e-6)
    assert fit.diagnostics.edge_model == "free"


def test_point_order_and_stroke_direction_change_nothing():
    trial = synthetic_trial(SyntheticTest(), np.random.default_rng(4))
    reference = fit_user_frame(trial.x_line, trial.y_line, trim_rest=False)
    permutation = np.random.default_rng(0).permutation(len(trial.x_line))
    shuffled = fit_user_frame(trial.x_line[permutation], trial.y_line[::-1], trim_rest=False)
    assert np.allclose(shuffled.origin, reference.origin, atol=1e-9)
    assert np.allclose(shuffled.rotation, reference.rotation, atol=1e-12)


def test_swapping_the_lines_gives_the_mirrored_right_handed_frame():
    trial = synthetic_trial(SyntheticTest(noise_mm=0.0), np.random.default_rng(8))
    swapped = fit_user_frame(trial.y_line, trial.x_line)
    # X and Y exchanged: a right-handed frame needs Z flipped (the cuboid seen from below)
    assert np.allclose(swapped.rotation[:, 0], trial.R_mocap_from_user[:, 1], atol=1e-9)
    assert np.allclose(swapped.rotation[:, 2], -trial.R_mocap_from_user[:, 2], atol=1e-9)
    assert np.linalg.det(swapped.rotation) == pytest.approx(1.0)
