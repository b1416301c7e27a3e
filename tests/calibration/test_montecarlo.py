"""The Monte Carlo engine reproduces the published test's design (algorithms.md 6.2, 7.1)."""
import numpy as np
import pytest

from pbdcell.calibration.montecarlo import SyntheticTest, end_dense_fractions, simulate, synthetic_trial


def test_sampling_is_uniform_by_arc_length_hence_dense_at_both_ends():
    fractions = end_dense_fractions(200_000, np.random.default_rng(90))
    assert fractions.std() == pytest.approx(0.374, rel=0.01)
    ends = np.mean((fractions < 0.1) | (fractions > 0.9))
    assert ends > 0.45  # half the points in the outer fifth of the edge


def test_lateral_sigma_of_a_line_at_the_corner_is_0167_sigma():
    rng = np.random.default_rng(91)
    values = []
    for _ in range(2000):
        t = 400.0 * end_dense_fractions(100, rng)
        values.append(1 / 100 + t.mean() ** 2 / np.sum((t - t.mean()) ** 2))
    assert np.sqrt(np.mean(values)) == pytest.approx(0.167, rel=0.02)


def test_noise_readings():
    assert SyntheticTest(noise_reading="rms3d").noise_per_axis_mm == pytest.approx(1 / np.sqrt(3))
    assert SyntheticTest(noise_reading="per_axis").noise_per_axis_mm == 1.0
    trial = synthetic_trial(SyntheticTest(noise_mm=0.0, rest_points=5), np.random.default_rng(0))
    assert trial.x_line.shape == (110, 3) and trial.y_line.shape == (110, 3)


def test_the_engine_is_deterministic_for_a_seed():
    first = simulate(SyntheticTest(), 5, np.random.default_rng(92))
    second = simulate(SyntheticTest(), 5, np.random.default_rng(92))
    for name in first:
        for metric in first[name]:
            assert np.array_equal(first[name][metric], second[name][metric])
    assert set(first) == {"paper", "optimal", "bound", "bound_free"}
