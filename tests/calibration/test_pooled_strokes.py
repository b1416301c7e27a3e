"""Several strokes of one edge, pooled into one fit (the calibrator's add_stroke)."""
import numpy as np
import pytest

from pbdcell.calibration import fit_user_frame
from pbdcell.calibration.edges import pooled_strokes
from pbdcell.calibration.errors import CalibrationError
from pbdcell.calibration.montecarlo import SyntheticTest, synthetic_trial

CONFIG = SyntheticTest(noise_mm=0.05, tip_radius_mm=3.0, cuboid_height_mm=50.0, rest_points=200)


def strokes_of_one_pose(count: int):
    """`count` strokes of each edge of one cuboid, each with long rests at both ends (200 points,
    twice its moving part)."""
    trials = [synthetic_trial(CONFIG, np.random.default_rng(seed)) for seed in range(count)]
    base = trials[0]

    def moved(trial, line):  # the trial's trace in the first trial's pose
        return base.origin_mocap_mm + (line - trial.origin_mocap_mm) @ trial.R_mocap_from_user @ base.R_mocap_from_user.T

    return base, [moved(t, t.x_line) for t in trials], [moved(t, t.y_line) for t in trials]


def test_each_stroke_loses_its_rests_before_the_strokes_are_pooled():
    base, xs, ys = strokes_of_one_pose(3)
    pooled = pooled_strokes(xs, "X line")
    moving = CONFIG.points_per_edge
    assert 3 * moving * 0.9 <= len(pooled) <= 3 * moving + 3 * 20  # not the 1200 rest points
    fit = fit_user_frame(pooled, pooled_strokes(ys, "Y line"), tip_radius=3.0, cuboid_height=50.0,
                         method="optimal", trim_rest=False)
    assert np.linalg.norm(fit.origin_mocap_mm - base.origin_mocap_mm) < 0.05
    # stacked untrimmed, the rests of the inner ends would pull the fit (and the rest trim only
    # takes the outer ends): the pooled fit is at least as close as the untrimmed stack
    stacked = fit_user_frame(np.vstack(xs), np.vstack(ys), tip_radius=3.0, cuboid_height=50.0, method="optimal")
    assert (np.linalg.norm(fit.origin_mocap_mm - base.origin_mocap_mm)
            <= np.linalg.norm(stacked.origin_mocap_mm - base.origin_mocap_mm) + 0.01)


def test_a_stroke_that_cannot_be_used_is_named():
    _, xs, _ = strokes_of_one_pose(2)
    with pytest.raises(CalibrationError, match="X line, stroke 2"):
        pooled_strokes([xs[0], xs[1][:5]], "X line")
    with pytest.raises(CalibrationError, match="no stroke"):
        pooled_strokes([], "X line")
