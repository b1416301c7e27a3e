"""The real-cell validation's pieces on a small paper-cell campaign: the ablation reads the same
published procedure as the report, and a scenario is tracked once however many stages use it."""
from dataclasses import replace

import numpy as np
import pytest

from pbdcell.qualify import campaign as cp
from pbdcell.qualify.stages import shared_calibration_section
from pbdcell.qualify.validation import FORM_READING, campaign_figures
from pbdcell.seams import straight_seam

SMALL = replace(cp.QUICK, calibrations=2, demonstrations=2)


@pytest.fixture(scope="module")
def small():
    cp.forget_scenarios()
    _, fitted = cp._calibration_stage(SMALL, lambda _: None)
    _, demo = cp._demonstration_stage(SMALL, fitted, lambda _: None)
    return fitted, demo


def test_the_ablation_runs_the_reports_published_procedure(small):
    fitted, demo = small
    reference, runs, world = cp.true_frame_runs(SMALL)
    assert len(runs) == len(demo["runs"]["arcs_true_frame"]) == 2
    for run, reported in zip(runs, demo["runs"]["arcs_true_frame"]):
        assert np.array_equal(cp.sheet_trace(SMALL, run.sheet, run.pen_user_mm), reported)
    figures = campaign_figures(SMALL)
    section = demo["execution"][FORM_READING]
    assert [c["runs"] for c in section["campaigns"]] == [2, 2]  # each calibration a campaign of every run
    assert figures["form_median"] == pytest.approx(section["figures"]["median"]["value"])


def test_a_campaign_is_the_true_frame_runs_moved_by_its_calibrations_error_as_executed(small):
    fitted, demo = small
    reference, runs, world = cp.true_frame_runs(SMALL)
    executed = demo["runs"]["arcs_published_method"]  # planned with the first calibration and executed
    moved = cp.calibrated_sheets(SMALL, runs, fitted["paper"][0], world)
    for ours, theirs in zip(moved, executed):
        d_ours, d_theirs = reference.distance_to(ours), reference.distance_to(theirs)
        assert np.median(d_theirs) > 0.05  # the calibration's error is there to be reproduced
        assert abs(np.median(d_ours) - np.median(d_theirs)) < 0.01
        assert abs(d_ours.max() - d_theirs.max()) < 0.05
    check = demo["execution"][FORM_READING]["calibrated_check"]
    assert check["runs"] == 2 and check["median_difference_mm"] < 0.01
    # the true frame's own error moves nothing
    truth = type("Frame", (), {"origin": world.user_origin_mm, "rotation": world.R_mocap_from_user})
    A, b = cp.frame_error(truth, world)
    assert np.allclose(A, np.eye(3)) and np.allclose(b, 0.0)


def test_the_published_runs_are_read_off_the_scanned_sheet(small):
    _, runs, _ = cp.true_frame_runs(SMALL)
    drawn_campaign = replace(SMALL, ablate=("without", "scan"))
    p = SMALL.profile.on("scan.scanner")
    for run in runs:
        ours, pen = cp.sheet_trace(SMALL, run.sheet, run.pen_user_mm), cp.sheet_trace(drawn_campaign, run.sheet, run.pen_user_mm)
        moved = np.linalg.norm(ours - pen, axis=1)
        assert 0 < moved.mean() and moved.max() < 5 * p.rms_mm  # the scanner's distortion, nothing else
        assert (ours[:, 2] == pen[:, 2]).all()


def test_robot_sources_do_not_change_the_scenarios_so_they_are_tracked_once(small):
    key = cp._scenario_key("calibration", SMALL.seed * 1000, SMALL.profile)
    assert key == cp._scenario_key("calibration", SMALL.seed * 1000, SMALL.profile.without("robot", "scan"))
    assert key != cp._scenario_key("calibration", SMALL.seed * 1000, SMALL.profile.without("mocap.drift"))
    first = cp.tracked_scenario("calibration", SMALL.seed * 1000, SMALL.profile)
    assert cp.tracked_scenario("calibration", SMALL.seed * 1000, SMALL.profile.without("robot")) is first
    every = campaign_figures(replace(SMALL, demonstrations=0))
    without_robot = campaign_figures(replace(SMALL, demonstrations=0, ablate=("without", "robot")))
    assert every == without_robot  # the frame does not see the robot
    robot_only = campaign_figures(replace(SMALL, demonstrations=0, ablate=("only", "robot")))
    assert robot_only["origin_sigma_x"] < 1e-6  # no mocap, operator or work error: the frames agree


def grouped(traces, groups):
    """(group, its traces) for each group label, in label order."""
    return [(g, [t for t, label in zip(traces, groups) if label == g]) for g in sorted(set(groups))]


def test_one_calibration_per_campaign_reads_each_campaigns_own_figures_and_their_median():
    seam = straight_seam((0.0, 0.0, 0.0), (100.0, 0.0, 0.0))
    x = np.linspace(0.0, 100.0, 101)

    def off(d):  # a run drawn d mm beside the seam
        return np.column_stack([x, np.full_like(x, d), np.zeros_like(x)])

    section = shared_calibration_section(seam, grouped([off(0.1), off(1.0), off(0.3), off(2.0)], [0, 1, 0, 2]))
    medians = [c["median"] for c in section["campaigns"]]
    assert medians == pytest.approx([0.2, 1.0, 2.0])  # campaign 0 pools its two runs
    assert [c["runs"] for c in section["campaigns"]] == [2, 1, 1]
    assert section["campaigns"][0]["iqr"] == pytest.approx(0.2) and section["campaigns"][0]["max"] == pytest.approx(0.3)
    median = section["figures"]["median"]
    assert (median["value"], median["low"], median["high"], median["samples"]) == pytest.approx((1.0, 0.2, 2.0, 3))


def test_campaigns_within_counts_each_form_figure_and_all_three_against_the_published():
    from pbdcell.qualify.validation import campaigns_within
    campaigns = [{"median": 0.45, "iqr": 0.65, "max": 2.5},   # all three within 30 %
                 {"median": 0.60, "iqr": 0.70, "max": 2.0},   # median 1.5x
                 {"median": 0.30, "iqr": 0.20, "max": 4.0}]   # IQR and max out
    assert campaigns_within(campaigns) == {"median": 2, "iqr": 2, "max": 2, "all_three": 1, "campaigns": 3}


def test_the_interval_of_the_campaigns_median_holds_the_median_and_narrows_with_more_campaigns():
    from pbdcell.qualify.validation import campaigns_interval
    rng = np.random.default_rng(3)

    def campaigns(n):
        return [{"median": m, "iqr": m, "max": 4 * m} for m in rng.lognormal(np.log(0.6), 0.5, n)]

    few, many = campaigns(10), campaigns(200)
    for drawn in (few, many):
        low, high = campaigns_interval(drawn)["median"]
        assert low < np.median([c["median"] for c in drawn]) < high
    assert np.diff(campaigns_interval(many)["median"]) < np.diff(campaigns_interval(few)["median"])
    assert campaigns_interval(few[:1]) == {}


def test_another_cell_of_the_profile_draws_its_own_static_errors_whatever_is_ablated():
    from pbdcell.qualify.simulated import _parser
    from pbdcell.simulation.realcell.robot import tcp_offset_mm
    args = _parser().parse_args(["--cell-seed", "3"])
    other = replace(cp.Campaign(), cell_seed=args.cell_seed)
    assert other.profile.seed == 3 and replace(other, ablate=("without", "scan")).profile.seed == 3
    assert cp.Campaign().profile.seed == 0  # the report's cell unless asked
    assert not np.allclose(tcp_offset_mm(other.profile), tcp_offset_mm(cp.Campaign().profile))
    # a scenario of another cell is another scenario: never one tracked on the first
    assert cp._scenario_key("s_seam", 1, other.profile) != cp._scenario_key("s_seam", 1, cp.Campaign().profile)
