"""Uniform grid, occlusion bridging, Savitzky-Golay with missing samples, noise estimate."""
import numpy as np
import pytest
from scipy.signal import savgol_filter

from pbdcell.planning.smoothing import (attach_ends, collapse_ends, local_polynomial, noise_sigma_mm, resample_uniform,
                                        smoothed_positions, smoothing_gain, thin_polyline)

RNG = np.random.default_rng(2)


def circle(t, speed=30.0, radius=60.0):
    angle = speed * t / radius
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros_like(t)])


def test_local_polynomial_is_savitzky_golay_when_nothing_is_missing():
    values = RNG.normal(size=(400, 3))
    ours = local_polynomial(values, np.ones(400, bool), 61, 3)
    np.testing.assert_allclose(ours[30:-30], savgol_filter(values, 61, 3, axis=0)[30:-30], atol=1e-12)
    slope = local_polynomial(values, np.ones(400, bool), 25, 2, deriv=1)
    np.testing.assert_allclose(slope[12:-12], savgol_filter(values, 25, 2, deriv=1, axis=0)[12:-12], atol=1e-12)


def test_grid_marks_measured_samples_short_and_long_gaps():
    t = np.arange(0, 4, 0.01)
    p = circle(t)
    p[(t > 1) & (t < 1.2)] = np.nan        # short: bridged
    p[(t > 2) & (t < 3)] = np.nan          # long: a break
    track = resample_uniform(t, p, max_gap_s=0.5)
    assert track.dt_s == pytest.approx(0.01)
    assert len(track.runs()) == 2
    inside_short = (track.t_s > 1.01) & (track.t_s < 1.19)
    assert not track.measured[inside_short].any() and np.all(track.run[inside_short] == 0)
    assert np.all(track.run[(track.t_s > 2.01) & (track.t_s < 2.99)] == -1)
    assert np.all(np.isnan(smoothed_positions(track, 0.5)[track.run < 0]))


def test_a_short_occlusion_is_bridged_along_the_curve_not_the_chord():
    t = np.arange(0, 6, 1 / 120)
    truth = circle(t, speed=30, radius=30)
    noisy = truth + RNG.normal(0, 0.05, truth.shape)
    gap = (t > 3) & (t < 3.4)
    noisy[gap] = np.nan
    smooth = smoothed_positions(resample_uniform(t, noisy, 0.5), 0.5)
    # A chord over that 12 mm gap on a 30 mm radius would miss the circle by up to 0.6 mm.
    assert np.abs(np.linalg.norm(smooth[gap, :2], axis=1) - 30).max() < 0.1


def test_smoothing_cuts_the_noise_by_its_gain_and_the_estimate_finds_the_noise():
    t = np.arange(0, 20, 1 / 120)
    truth = circle(t)
    sigma = np.array([0.02, 0.05, 0.15])
    track = resample_uniform(t, truth + RNG.normal(0, 1, truth.shape) * sigma, 0.5)
    np.testing.assert_allclose(noise_sigma_mm(track), sigma, rtol=0.1)
    error = (smoothed_positions(track, 0.5) - truth)[100:-100]
    gain = smoothing_gain(0.5, track.dt_s)
    assert 0.15 < gain < 0.25
    np.testing.assert_allclose(error.std(axis=0), sigma * gain, rtol=0.15)
    assert np.abs(error.mean(axis=0)).max() < 0.01


def test_thin_and_collapse_ends():
    rest = np.zeros((50, 3)) + RNG.normal(0, 0.02, (50, 3))
    line = np.column_stack([np.linspace(0.5, 10, 100), np.zeros(100), np.zeros(100)])
    path = collapse_ends(np.concatenate([rest, line, line[-1] + rest]), 0.1)
    assert len(path) == 1 + 99 + 1  # the line's last point is where the end rest is
    np.testing.assert_allclose(path[0], rest.mean(axis=0))
    thinned = thin_polyline(path, 1.0)
    steps = np.linalg.norm(np.diff(thinned, axis=0), axis=1)
    assert steps[:-1].min() >= 1.0 and np.array_equal(thinned[-1], path[-1])
    assert len(collapse_ends(rest, 0.5)) == 1


def test_attach_ends_replaces_the_jitter_at_the_rest_points():
    start, end = np.zeros(3), np.array([10.0, 0, 0])
    jitter = RNG.normal(0, 0.05, (30, 3))
    line = np.column_stack([np.linspace(0, 10, 101), np.zeros(101), np.zeros(101)])
    path = attach_ends(np.concatenate([start + jitter, line, end + jitter]), start, end, 0.3)
    np.testing.assert_array_equal(path[[0, -1]], [start, end])
    assert np.all(np.linalg.norm(path[1:-1] - start, axis=1) > 0.3)
    assert np.all(np.linalg.norm(path[1:-1] - end, axis=1) > 0.3)
    assert len(attach_ends(start + jitter, start, end + 0.1, 0.3)) == 2


def test_corners_keep_their_shape_and_smooth_paths_are_untouched():
    t = np.arange(0, 4, 1 / 120)
    # A right-angle corner at t = 2 s, taken at 30 mm/s without slowing down.
    corner = np.column_stack([30 * np.minimum(t, 2), 30 * np.maximum(t - 2, 0), np.zeros_like(t)])
    track = resample_uniform(t, corner, 0.5)
    cut = np.abs(smoothed_positions(track, 0.5, preserve_corners=False) - corner).max()
    kept = np.abs(smoothed_positions(track, 0.5) - corner).max()
    assert cut > 0.5 and kept < 0.05
    # On a smooth noisy path the one-sided fits hardly ever win, and change nothing much.
    noisy = circle(t) + RNG.normal(0, 0.1, corner.shape)
    track = resample_uniform(t, noisy, 0.5)
    plain = smoothed_positions(track, 0.5, preserve_corners=False)
    preserved = smoothed_positions(track, 0.5)
    assert np.mean(np.any(plain != preserved, axis=1)) < 0.05
    assert np.abs(preserved - circle(t))[60:-60].max() < 2 * np.abs(plain - circle(t))[60:-60].max()


def test_a_slow_corner_is_kept_when_the_depth_axis_is_ten_times_noisier():
    # The mocap's noise: 0.015 mm across, 0.15 mm along the camera's depth (here z). Summed in
    # millimetres the depth noise would hide a corner drawn slowly in x-y (0.33 mm cut before).
    t = np.arange(0, 4, 1 / 120)
    corner = np.column_stack([10 * np.minimum(t, 2), 10 * np.maximum(t - 2, 0), np.zeros_like(t)])
    gaps = []
    for seed in range(20):
        noise = np.random.default_rng(seed).normal(0, 1, corner.shape) * [0.015, 0.015, 0.15]
        smoothed = smoothed_positions(resample_uniform(t, corner + noise, 0.5), 0.5)
        gaps.append(np.linalg.norm(smoothed[:, :2] - [20, 0], axis=1).min())
    assert max(gaps) < 0.05, gaps


def test_fast_corners_with_mocap_noise_stay_within_a_few_hundredths():
    # Each sample takes the one-sided fit of its own side of the corner, found as the split
    # where both sides fit best; a corner misplaced by a sample or two cost up to 0.06 mm here.
    t = np.arange(0, 4, 1 / 120)
    for speed in (30.0, 50.0):
        corner = np.column_stack([speed * np.minimum(t, 2), speed * np.maximum(t - 2, 0), np.zeros_like(t)])
        worst = 0.0
        for seed in range(30):
            noise = np.random.default_rng(seed).normal(0, 1, corner.shape) * [0.015, 0.015, 0.15]
            smoothed = smoothed_positions(resample_uniform(t, corner + noise, 0.5), 0.5)
            worst = max(worst, np.linalg.norm((smoothed - corner)[200:-200, :2], axis=1).max())
        assert worst < 0.03, (speed, worst)


def test_a_corner_between_two_samples_keeps_its_tip():
    # The chord between the samples either side would cut it by up to half a sample's travel
    # (0.21 mm at 50 mm/s); the sample nearer to it moves onto where the two sides meet.
    t = np.arange(0, 4, 1 / 120)
    turn = 2.0 + 0.5 / 120
    for speed in (30.0, 50.0):
        corner = np.column_stack([speed * np.minimum(t, turn), speed * np.maximum(t - turn, 0), np.zeros_like(t)])
        smoothed = smoothed_positions(resample_uniform(t, corner, 0.5), 0.5)
        assert np.linalg.norm(smoothed - [speed * turn, 0, 0], axis=1).min() < 0.01, speed
