"""The uncertainty a fit predicts from its own residuals matches the scatter of repeated fits."""
import numpy as np
import pytest

from pbdcell.calibration import fit_user_frame
from pbdcell.calibration.montecarlo import SyntheticTest, synthetic_trial


def test_predicted_sigmas_match_the_monte_carlo_scatter():
    config = SyntheticTest(tip_radius_mm=3.0, cuboid_height_mm=100.0)
    rng = np.random.default_rng(40)
    origin_errors, rotation_errors, transverse, predicted = [], [], [], []
    one_metre_along_x = np.array([1000.0, 0.0, 0.0])
    for _ in range(400):
        trial = synthetic_trial(config, rng)
        fit = fit_user_frame(trial.x_line, trial.y_line, tip_radius=3.0, cuboid_height=100.0)
        true_R = trial.R_mocap_from_user
        origin_errors.append(true_R.T @ (fit.origin - trial.origin_mocap_mm))  # user coordinates
        small = true_R.T @ fit.rotation - np.eye(3)
        rotation_errors.append([small[2, 1], small[0, 2], small[1, 0]])  # rotation vector
        miss = true_R.T @ (fit.origin + fit.rotation @ one_metre_along_x - trial.origin_mocap_mm) - one_metre_along_x
        transverse.append(np.hypot(miss[1], miss[2]))
        u = fit.uncertainty
        predicted.append(np.concatenate([u.origin_sigma_user_mm, np.radians(u.rotation_sigma_deg),
                                         u.transverse_at_1m_mm[:1]]))
    observed = np.concatenate([np.std(origin_errors, axis=0), np.std(rotation_errors, axis=0),
                               [np.sqrt(np.mean(np.square(transverse)))]])
    assert np.median(predicted, axis=0) == pytest.approx(observed, rel=0.12)


def test_uncertainty_fields_are_consistent():
    trial = synthetic_trial(SyntheticTest(), np.random.default_rng(41))
    u = fit_user_frame(trial.x_line, trial.y_line).uncertainty
    rotation_var = np.radians(u.rotation_sigma_deg) ** 2
    assert np.radians(u.axis_angle_sigma_deg[0]) == pytest.approx(np.sqrt(rotation_var[1] + rotation_var[2]))
    # 1 m out the angle dominates (the corner error partly cancels it: they are correlated)
    assert u.transverse_at_1m_mm == pytest.approx(1000.0 * np.radians(u.axis_angle_sigma_deg[:2]), rel=0.3)
    assert np.allclose(u.origin_covariance_mocap_mm2, u.origin_covariance_mocap_mm2.T)
    assert np.trace(u.origin_covariance_mocap_mm2) == pytest.approx(np.sum(u.origin_sigma_user_mm**2))
    assert u.noise_sigma_mm == pytest.approx([1 / np.sqrt(3)] * 2, rel=0.15)
