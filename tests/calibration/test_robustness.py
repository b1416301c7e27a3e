"""Resting ends, lift-offs, non-square corners and unequal edges (fixed seeds)."""
import numpy as np
import pytest

from pbdcell.calibration import fit_user_frame
from pbdcell.calibration.montecarlo import BOUND, BOUND_FREE, SyntheticTest, simulate, summarize, synthetic_trial


def medians(config, trials, seed, **kwargs):
    summary = summarize(simulate(config, trials, np.random.default_rng(seed), **kwargs))
    return {name: {metric: values["median"] for metric, values in metrics.items()} for name, metrics in summary.items()}


def test_trimming_the_resting_ends_costs_at_most_ten_percent():
    # the same moving points (paired seeds), once bare and once with 60 resting frames at each end
    bare = medians(SyntheticTest(), 400, 3, methods=("optimal",), bound_models=())
    rested = medians(SyntheticTest(rest_points=60), 400, 3, methods=("optimal",), bound_models=())
    for metric in ("origin_mm", "x_axis_deg"):
        assert rested["optimal"][metric] <= 1.10 * bare["optimal"][metric]


def test_resting_points_are_trimmed_and_counted():
    trial = synthetic_trial(SyntheticTest(rest_points=60, tip_radius_mm=2.5, cuboid_height_mm=40.0),
                            np.random.default_rng(6))
    fit = fit_user_frame(trial.x_line, trial.y_line, tip_radius=2.5, cuboid_height=40.0)
    for edge in (fit.diagnostics.x, fit.diagnostics.y):
        assert edge.points_in == 220
        assert 60 <= edge.trimmed_start <= 70 and 60 <= edge.trimmed_end <= 70
        assert edge.points_kept == 220 - edge.trimmed_start - edge.trimmed_end - len(edge.rejected)


def with_liftoff(trial, start=40, count=8, height_mm=5.0):
    """The ball leaves the X edge for `count` frames, `height_mm` up along user Z."""
    lifted = trial.x_line.copy()
    lifted[start:start + count] += height_mm * trial.R_mocap_from_user[:, 2]
    return lifted


def test_lift_offs_are_rejected_and_reported():
    rng = np.random.default_rng(12)
    ours, paper, clean = [], [], []
    for _ in range(60):
        trial = synthetic_trial(SyntheticTest(), rng)
        lifted = with_liftoff(trial)
        fit = fit_user_frame(lifted, trial.y_line)
        rejected = set(fit.diagnostics.x.rejected)
        assert set(range(40, 48)) <= rejected
        assert len(rejected) <= 10
        assert any("lift-offs" in warning for warning in fit.diagnostics.warnings)
        ours.append(np.linalg.norm(fit.origin - trial.origin_mocap_mm))
        clean.append(np.linalg.norm(fit_user_frame(trial.x_line, trial.y_line).origin - trial.origin_mocap_mm))
        paper_fit = fit_user_frame(lifted, trial.y_line, method="paper")
        assert paper_fit.diagnostics.x.rejected == ()  # the published steps do not reject
        paper.append(np.linalg.norm(paper_fit.origin - trial.origin_mocap_mm))
    assert np.median(ours) <= 1.10 * np.median(clean)
    assert np.median(paper) > 1.3 * np.median(ours)


@pytest.fixture(scope="module")
def non_square():
    config = SyntheticTest(edge_angle_deg=88.0, tip_radius_mm=3.0, cuboid_height_mm=60.0)
    rng = np.random.default_rng(9)
    angle_errors, models = [], []
    for _ in range(300):
        trial = synthetic_trial(config, rng)
        fit = fit_user_frame(trial.x_line, trial.y_line, tip_radius=3.0, cuboid_height=60.0)
        angle_errors.append(fit.edge_angle_deg - 88.0)
        models.append(fit.diagnostics.edge_model)
        sigma = fit.edge_angle_sigma_deg
    return config, np.array(angle_errors), models, sigma


def test_non_square_corner_is_detected_and_its_angle_measured(non_square):
    config, angle_errors, models, sigma = non_square
    assert set(models) == {"free"}
    assert np.percentile(np.abs(angle_errors), 99) < 0.1
    assert abs(angle_errors.mean()) < 3 * angle_errors.std() / np.sqrt(len(angle_errors))  # unbiased
    assert sigma == pytest.approx(angle_errors.std(), rel=0.15)  # the predicted sigma is right


def test_non_square_frame_follows_the_x_edge_at_the_larger_models_bound(non_square):
    config = non_square[0]
    result = medians(config, 300, 10, methods=("optimal", "paper"), bound_models=("free",))
    ours, bound = result["optimal"], result[BOUND_FREE]
    assert ours["origin_mm"] <= 1.08 * bound["origin_mm"]
    assert ours["x_axis_deg"] <= 1.08 * bound["x_axis_deg"]
    assert result["paper"]["x_axis_deg"] > 0.9  # the published method averages the two edges' directions


def test_square_corners_keep_the_perpendicular_model():
    rng = np.random.default_rng(13)
    models = [fit_user_frame(t.x_line, t.y_line).diagnostics.edge_model
              for t in (synthetic_trial(SyntheticTest(), rng) for _ in range(200))]
    assert models.count("perpendicular") >= 195


@pytest.mark.parametrize("changes", [
    dict(y_edge_length_mm=100.0, y_points=25),  # a short Y edge with few points
    dict(y_noise_mm=3.0),  # a shaky Y stroke: weights by each edge's own noise
])
def test_unequal_edges_stay_at_the_bound(changes):
    config = SyntheticTest(**changes)
    result = medians(config, 300, 14, bound_models=("perpendicular",))
    ours, bound, paper = result["optimal"], result[BOUND], result["paper"]
    assert ours["origin_mm"] <= 1.08 * bound["origin_mm"]
    assert ours["x_axis_deg"] <= 1.08 * bound["x_axis_deg"]
    assert ours["origin_mm"] < paper["origin_mm"]
