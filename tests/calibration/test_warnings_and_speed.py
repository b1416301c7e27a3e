"""Warnings a user should see, and strokes at uneven speed (arc-length handling)."""
import numpy as np
import pytest

from pbdcell.calibration import fit_user_frame
from pbdcell.calibration.montecarlo import SyntheticTest, frame_errors, synthetic_trial
from pbdcell.calibration.rest import bin_by_abscissa


def warnings_of(config, seed=80, **kwargs):
    trial = synthetic_trial(config, np.random.default_rng(seed))
    return fit_user_frame(trial.x_line, trial.y_line, **kwargs).diagnostics.warnings


def test_a_clean_calibration_has_no_warnings():
    assert warnings_of(SyntheticTest()) == ()


@pytest.mark.parametrize("config, expected", [
    (SyntheticTest(edge_length_mm=80.0), "X edge is short"),
    (SyntheticTest(points_per_edge=20), "X line has few points (20 < 30)"),
    (SyntheticTest(y_edge_length_mm=100.0), "edge lengths very unequal"),
    (SyntheticTest(corner_gap_mm=60.0), "from the corner: the origin is extrapolated"),
    (SyntheticTest(edge_angle_deg=88.0), "X follows the X edge, Y is orthogonalised in the fitted plane"),
])
def test_warnings(config, expected):
    assert any(expected in warning for warning in warnings_of(config))


def test_the_paper_method_warns_that_it_assumes_a_square_corner():
    found = warnings_of(SyntheticTest(edge_angle_deg=88.0), method="paper")
    assert any("assumes a square corner" in warning for warning in found)


def test_binning_by_arc_length_keeps_one_mean_point_per_bin():
    points = np.column_stack([np.r_[np.linspace(0, 10, 50), np.linspace(10.5, 100, 20)], np.zeros(70), np.ones(70)])
    binned = bin_by_abscissa(points, points[:, 0], 10.0)
    assert len(binned) == 11
    assert binned[0, 0] == pytest.approx(np.linspace(0, 10, 50)[:-1].mean())
    assert np.allclose(binned[:, 1:], [0.0, 1.0])


def slow_in_the_middle(trial, extra=300):
    """The X stroke dawdles around its middle: many extra frames between two neighbours."""
    x = trial.x_line
    middle = len(x) // 2
    crawl = np.linspace(x[middle], x[middle + 1], extra)
    return np.vstack([x[:middle], crawl, x[middle + 1:]])


def test_uneven_speed_leaves_the_frame_exact_with_or_without_binning():
    trial = synthetic_trial(SyntheticTest(noise_mm=0.0), np.random.default_rng(81))
    x_line = slow_in_the_middle(trial)
    for bin_mm in (None, 5.0):
        fit = fit_user_frame(x_line, trial.y_line, arc_length_bin_mm=bin_mm)
        errors = frame_errors(fit.origin, fit.rotation, trial.origin_mocap_mm, trial.R_mocap_from_user)
        assert errors["origin_mm"] < 1e-6 and errors["rotation_deg"] < 1e-6
    binned = fit_user_frame(x_line, trial.y_line, arc_length_bin_mm=5.0)
    assert binned.diagnostics.x.points_kept <= 400 / 5 + 1  # the dawdle no longer counts 300 times


def test_binning_a_dawdle_with_noise_stays_accurate():
    rng = np.random.default_rng(82)
    errors = []
    for _ in range(100):
        trial = synthetic_trial(SyntheticTest(), rng)
        noisy_crawl = slow_in_the_middle(trial)
        noisy_crawl[len(trial.x_line) // 2:len(trial.x_line) // 2 + 300] += rng.normal(0, 0.577, (300, 3))
        fit = fit_user_frame(noisy_crawl, trial.y_line, arc_length_bin_mm=4.0)
        errors.append(frame_errors(fit.origin, fit.rotation, trial.origin_mocap_mm, trial.R_mocap_from_user))
    assert np.median([e["origin_mm"] for e in errors]) < 0.16
    assert np.median([e["x_axis_deg"] for e in errors]) < 0.03
