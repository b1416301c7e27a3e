"""The issue's figures on the published synthetic test, as correctness tests (fixed seeds).

Two 400 mm edges, 100 points each, dense at both ends, random poses. Our estimator must
reach the bound; the published algorithm is reproduced at about 0.138 mm.
"""
import numpy as np
import pytest

from pbdcell.calibration.montecarlo import BOUND, SyntheticTest, simulate, summarize

TRIALS = 1000


@pytest.fixture(scope="module")
def rms3d():
    return summarize(simulate(SyntheticTest(noise_reading="rms3d"), TRIALS, np.random.default_rng(1),
                              bound_models=("perpendicular",)))


def test_ours_reaches_the_bound_under_the_3d_rms_reading(rms3d):
    ours, bound = rms3d["optimal"], rms3d[BOUND]
    assert ours["origin_mm"]["median"] <= 0.12
    assert ours["x_axis_deg"]["median"] <= 0.021
    assert bound["origin_mm"]["median"] == pytest.approx(0.114, rel=0.04)
    assert bound["x_axis_deg"]["median"] == pytest.approx(0.0199, rel=0.05)
    assert ours["origin_mm"]["median"] <= 1.04 * bound["origin_mm"]["median"]
    assert ours["origin_mm"]["p9545"] <= 1.08 * bound["origin_mm"]["p9545"]


def test_the_published_algorithm_is_reproduced_and_beaten(rms3d):
    paper, ours = rms3d["paper"], rms3d["optimal"]
    assert paper["origin_mm"]["median"] == pytest.approx(0.138, rel=0.06)
    assert paper["x_axis_deg"]["median"] == pytest.approx(0.0199, rel=0.06)
    assert ours["origin_mm"]["median"] < 0.9 * paper["origin_mm"]["median"]
    assert ours["x_axis_deg"]["median"] <= 1.02 * paper["x_axis_deg"]["median"]  # the paper's axis is efficient


def test_per_axis_reading_is_sqrt3_larger():
    per_axis = summarize(simulate(SyntheticTest(noise_reading="per_axis"), 300, np.random.default_rng(1),
                                  methods=("optimal",), bound_models=()))
    rms3d = summarize(simulate(SyntheticTest(noise_reading="rms3d"), 300, np.random.default_rng(1),
                               methods=("optimal",), bound_models=()))
    for metric in ("origin_mm", "x_axis_deg"):
        ratio = per_axis["optimal"][metric]["median"] / rms3d["optimal"][metric]["median"]
        assert ratio == pytest.approx(np.sqrt(3.0), rel=0.02)
    assert per_axis["optimal"]["origin_mm"]["median"] == pytest.approx(0.201, rel=0.08)
