"""Form error of a trace: displacement from the nearest path, and the simulator's true seams."""
import numpy as np
import pytest

from pbdcell.form_error import form_error_against_scenarios, trace_form_error, true_seam_paths
from pbdcell.seams import straight_seam


def test_each_point_counts_its_distance_to_the_nearest_path():
    along_x = straight_seam((0.0, 0.0, 0.0), (100.0, 0.0, 0.0))
    along_y = straight_seam((0.0, 50.0, 0.0), (0.0, 150.0, 0.0))
    points = [(10.0, 0.1, 0.0), (50.0, 0.0, 0.3), (0.0, 100.0, 0.2), (-0.4, 120.0, 0.0)]
    stats = trace_form_error(points, [along_x, along_y])
    assert stats["samples"] == 4
    assert stats["median_mm"] == pytest.approx(0.25)     # of 0.1, 0.3, 0.2, 0.4
    assert stats["max_mm"] == pytest.approx(0.4)
    assert stats["iqr_mm"] == pytest.approx(0.325 - 0.175)


def test_a_form_error_needs_points_and_a_path():
    line = straight_seam((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        trace_form_error([], [line])
    with pytest.raises(ValueError):
        trace_form_error([(0.0, 0.0, 0.0)], [])


def test_true_seams_come_from_the_scenario_truth():
    truth = {"seams": {"seam-1": {"kind": "straight_seam", "params": {"start": [0, 0, 0], "end": [0, 0, 80]}}}}
    (path,) = true_seam_paths(truth).values()
    assert path.distance_to(np.array([[1.0, 0.0, 40.0]]))[0] == pytest.approx(1.0)
    assert true_seam_paths({"seams": {}}) == {} and true_seam_paths({}) == {}


def test_a_trace_is_judged_against_the_scenario_it_was_taught_on():
    seam = lambda start, end: {"seams": {"seam-1": {"kind": "straight_seam", "params": {"start": start, "end": end}}}}
    # The same scenario name comes back in the next lap with another seam.
    truths = [("line", seam([0, 200, 0], [100, 200, 0])), ("idle", {"seams": {}}), ("line", seam([0, 0, 0], [100, 0, 0]))]
    trace = [(x, 0.05, 0.0) for x in range(0, 100, 5)]
    name, stats = form_error_against_scenarios(trace, truths)
    assert name == "line" and stats["max_mm"] == pytest.approx(0.05)
    assert form_error_against_scenarios(trace, [("idle", {"seams": {}})]) is None
