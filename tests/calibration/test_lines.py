"""TLS line and plane fits, closest approach, and the robust line fit."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pbdcell.calibration.lines import Line, closest_approach, fit_line, fit_line_robust, fit_plane_normal


def test_exact_points_give_the_exact_line_and_plane():
    direction = np.array([2.0, -1.0, 0.5]) / np.linalg.norm([2.0, -1.0, 0.5])
    points = np.array([10.0, 20.0, 30.0]) + np.outer(np.linspace(-50, 300, 40), direction)
    line = fit_line(points)
    assert abs(abs(line.direction @ direction) - 1) < 1e-12
    assert line.distances(points).max() < 1e-9
    plane = np.column_stack([np.linspace(0, 100, 50), np.sin(np.arange(50)) * 40, np.zeros(50)])
    assert abs(abs(fit_plane_normal(plane)[2]) - 1) < 1e-12


def test_the_line_fit_is_rotation_invariant():
    rng = np.random.default_rng(5)
    points = np.outer(np.linspace(0, 200, 60), [1.0, 0, 0]) + rng.normal(0, 0.5, (60, 3))
    rotation = Rotation.random(random_state=rng).as_matrix()
    plain, rotated = fit_line(points), fit_line(points @ rotation.T)
    assert np.allclose(rotated.centre, rotation @ plain.centre)
    assert abs(abs(rotated.direction @ (rotation @ plain.direction)) - 1) < 1e-12


def test_direction_scatter_matches_sigma_squared_over_stt():
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 400.0, 100)
    sigma = 0.5
    tilts = []
    for _ in range(2000):
        points = np.outer(t, [1.0, 0, 0]) + rng.normal(0, sigma, (100, 3))
        d = fit_line(points).direction
        tilts.append((d / d[0])[1:])
    predicted = sigma / np.sqrt(np.sum((t - t.mean()) ** 2))
    assert np.std(tilts, axis=0) == pytest.approx([predicted, predicted], rel=0.06)


def test_closest_approach_of_skew_lines():
    a = Line(np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    b = Line(np.array([5.0, 7.0, 2.0]), np.array([0.0, 1.0, 0.0]))
    midpoint, skew = closest_approach(a, b)
    assert np.allclose(midpoint, [5.0, 0.0, 1.0])
    assert skew == pytest.approx(2.0)
    with pytest.raises(ValueError):
        closest_approach(a, Line(np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])))


def test_robust_fit_rejects_the_points_off_the_line_only():
    rng = np.random.default_rng(11)
    points = np.outer(np.linspace(0, 400, 200), [1.0, 0, 0]) + rng.normal(0, 0.3, (200, 3))
    points[90:100, 2] += 4.0  # the ball lifts off for ten frames
    fit = fit_line_robust(points)
    assert not fit.inliers[90:100].any()
    assert fit.inliers.sum() >= 188
    assert fit.sigma_mm == pytest.approx(0.3, rel=0.15)
    assert abs(fit.line.direction[2]) < 1e-3
