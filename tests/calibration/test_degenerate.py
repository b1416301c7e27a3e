"""Unusable input gets a CalibrationError with a message saying what is wrong, never a frame."""
import numpy as np
import pytest

from pbdcell.calibration import CalibrationError, fit_user_frame
from pbdcell.calibration.montecarlo import SyntheticTest, synthetic_trial
from pbdcell.errors import PbdError


@pytest.fixture
def trial():
    return synthetic_trial(SyntheticTest(), np.random.default_rng(30))


def expect_error(match, x_line, y_line, **kwargs):
    with pytest.raises(CalibrationError, match=match) as caught:
        fit_user_frame(x_line, y_line, **kwargs)
    assert isinstance(caught.value, PbdError)


def test_too_few_points(trial):
    expect_error(r"X line: 5 points, at least 10", trial.x_line[:5], trial.y_line)


def test_nan_and_infinite_points(trial):
    x = trial.x_line.copy()
    x[17, 1] = np.nan
    expect_error(r"X line: 1 points are NaN or infinite \(first at index 17\)", x, trial.y_line)
    y = trial.y_line.copy()
    y[3] = np.inf
    expect_error(r"Y line: 1 points are NaN", trial.x_line, y)


def test_wrong_shapes_and_types(trial):
    expect_error(r"N x 3", trial.x_line[:, :2], trial.y_line)
    expect_error(r"not an array of numbers", [["a", "b", "c"]] * 20, trial.y_line)


def test_parallel_and_collinear_traces(trial):
    shifted = trial.x_line + 50.0 * trial.R_mocap_from_user[:, 1]
    expect_error(r"parallel or collinear", trial.x_line, shifted)
    expect_error(r"parallel or collinear", trial.x_line, trial.x_line[::-1] + 0.01)


def test_a_single_resting_cloud(trial):
    cloud = trial.y_line[0] + np.random.default_rng(1).normal(0.0, 0.6, (150, 3))
    expect_error(r"Y line: the trace spans less than 20 mm \(a resting cloud\?\)", trial.x_line, cloud)


def test_a_stroke_that_barely_moves_between_its_rests():
    config = SyntheticTest(edge_length_mm=30.0, points_per_edge=8, rest_points=80)
    short = synthetic_trial(config, np.random.default_rng(2))
    long = synthetic_trial(SyntheticTest(), np.random.default_rng(2))
    expect_error(r"only \d+ points move between the resting ends", long.x_line, short.y_line)


def test_bad_options(trial):
    expect_error(r"method must be one of", trial.x_line, trial.y_line, method="magic")
    expect_error(r"edge_model must be one of", trial.x_line, trial.y_line, edge_model="round")
    expect_error(r"tip_radius and cuboid_height must be finite and >= 0", trial.x_line, trial.y_line, tip_radius=-1)
