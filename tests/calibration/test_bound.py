"""The Cramer-Rao bound of the corner against the closed forms of algorithms.md section 6."""
import numpy as np
import pytest

from pbdcell.calibration import cramer_rao_bound


def test_perpendicular_bound_matches_the_closed_forms_for_uniform_sampling():
    n, length, sigma = 100, 400.0, 1.0
    t = np.linspace(0.0, length, n)
    s_tt, t_mean = np.sum((t - t.mean()) ** 2), t.mean()
    bound = cramer_rao_bound(t, t, sigma_mm=sigma)
    variances = np.diag(bound)
    assert variances[0] == pytest.approx(sigma**2 * (1 / n + t_mean**2 / (2 * s_tt)), rel=1e-9)
    assert variances[1] == pytest.approx(variances[0], rel=1e-9)
    # o_z: the mean of the two lines' heights at the corner
    assert variances[2] == pytest.approx(0.5 * sigma**2 * (1 / n + t_mean**2 / s_tt), rel=1e-9)
    # theta_y tilts the X line out of the plane; its height at the corner is shared with the
    # Y line, so the bound is below a lone line's sigma^2 / S_tt (algorithms.md 6.2 quotes that)
    sum_tt = np.sum(t**2)
    assert variances[4] == pytest.approx(sigma**2 * (1 / sum_tt + n * t_mean**2 / (2 * sum_tt * s_tt)), rel=1e-9)
    assert variances[5] == pytest.approx(sigma**2 / (2 * s_tt), rel=1e-9)  # theta_z, pooled
    # the published figures: sigma(o_x) ~ 1.58 sigma / sqrt(n), E|do|^2 ~ 7 sigma^2 / n
    assert np.sqrt(variances[0]) == pytest.approx(1.58 * sigma / np.sqrt(n), rel=0.02)
    assert variances[:3].sum() == pytest.approx(7 * sigma**2 / n, rel=0.03)
    assert np.degrees(np.sqrt(variances[4])) == pytest.approx(np.sqrt(5 / 8) * 0.0496, rel=0.02)
    assert np.degrees(np.sqrt(variances[5])) == pytest.approx(0.0351, rel=0.02)


def test_the_free_edge_angle_model_is_never_better():
    rng = np.random.default_rng(3)
    t_x, t_y = np.sort(rng.uniform(0, 400, 80)), np.sort(rng.uniform(0, 250, 60))
    perpendicular = cramer_rao_bound(t_x, t_y, sigma_mm=0.6)
    free = cramer_rao_bound(t_x, t_y, sigma_mm=0.6, model="free")
    assert free.shape == (7, 7)
    # the marginal covariance of the shared parameters can only grow
    assert np.linalg.eigvalsh(free[:6, :6] - perpendicular).min() > -1e-15
    # the X axis of the free model no longer pools the Y edge's direction
    assert free[5, 5] > 1.1 * perpendicular[5, 5]


def test_the_bound_scales_with_noise_squared_and_per_edge_noise_counts():
    t = np.linspace(0, 400, 50)
    assert np.allclose(cramer_rao_bound(t, t, sigma_mm=2.0), 4 * cramer_rao_bound(t, t, sigma_mm=1.0))
    noisy_y = cramer_rao_bound(t, t, sigma_mm=1.0, sigma_y_mm=3.0)
    assert noisy_y[0, 0] > cramer_rao_bound(t, t)[0, 0]  # o_x comes from the Y line
