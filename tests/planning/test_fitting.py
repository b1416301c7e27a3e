"""Line + arc fitting within a tolerance, bounded everywhere; the RDP baseline."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from pbdcell.planning.fitting import (FittingError, distance_to_polyline, fit_arc_through_ends,
                                      fit_lines_and_arcs, max_deviation, rdp_indices, rdp_lines,
                                      sample_primitives)
from pbdcell.seams import Arc, Line, SeamPath, s_seam, straight_seam


def brute_force_deviation(primitives, polyline):
    """Both directions, by dense sampling and all-pairs distances (slow, independent of the fitter)."""
    dense_polyline = np.concatenate([np.linspace(a, b, 20, endpoint=False) for a, b in zip(polyline, polyline[1:])]
                                    + [polyline[-1:]])
    from_polyline = SeamPath(primitives).distance_to(dense_polyline).max()
    along = sample_primitives(primitives, 0.01)
    a, ab = polyline[:-1], np.diff(polyline, axis=0)
    t = np.clip(np.einsum("nsd,sd->ns", along[:, None] - a, ab) / np.sum(ab * ab, axis=1), 0, 1)
    to_polyline = np.linalg.norm(along[:, None] - a - t[..., None] * ab, axis=2).min(axis=1).max()
    return max(from_polyline, to_polyline)


def assert_continuous(primitives, points):
    np.testing.assert_allclose(primitives[0].start, points[0])
    np.testing.assert_allclose(primitives[-1].end, points[-1])
    for before, after in zip(primitives, primitives[1:]):
        np.testing.assert_array_equal(before.end, after.start)


def test_exact_s_seam_is_two_lines_and_two_arcs():
    points = s_seam().sample(0.3)
    primitives = fit_lines_and_arcs(points, 0.2)
    assert [type(p) for p in primitives] == [Line, Arc, Arc, Line]
    assert all(abs(p.radius - 60) < 0.5 for p in primitives[1:3])
    assert_continuous(primitives, points)


def test_noisy_circle_gives_arcs_with_the_right_radius():
    rng = np.random.default_rng(3)
    angle = np.linspace(0, np.radians(200), 800)
    points = np.column_stack([40 * np.cos(angle), 40 * np.sin(angle), np.zeros_like(angle)])
    points += rng.normal(0, 0.01, points.shape)
    primitives = fit_lines_and_arcs(points, 0.1)
    assert len(primitives) == 1 and isinstance(primitives[0], Arc)
    assert primitives[0].radius == pytest.approx(40, abs=0.05)
    assert primitives[0].sweep_deg == pytest.approx(200, abs=0.5)


def test_arc_sweep_is_capped():
    points = Arc((40, 0, 0), (-40, 0.001, 0), (0, -40, 0)).points_at(np.linspace(0, 210, 700))  # 300 deg
    primitives = fit_lines_and_arcs(points, 0.1, max_arc_sweep_deg=180)
    assert len(primitives) == 2 and all(p.sweep_deg <= 180 for p in primitives)


def test_a_tilted_arc_in_3d_is_found():
    normal = np.array([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81])
    e1 = np.cross(normal, [1, 0, 0]); e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    angle = np.linspace(0, 2.0, 300)
    points = 25 * (np.outer(np.cos(angle), e1) + np.outer(np.sin(angle), e2)) + [5, 6, 7]
    arc, = fit_lines_and_arcs(points, 0.05)
    assert abs(abs(arc.normal @ normal) - 1) < 1e-9 and arc.radius == pytest.approx(25)
    assert fit_arc_through_ends(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]])) is None


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), tolerance=st.sampled_from([0.05, 0.2, 1.0]))
def test_deviation_is_bounded_everywhere_not_only_at_vertices(seed, tolerance):
    """A wandering random path: every primitive stays within tolerance along its whole length."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(0, 1, (200, 3)).cumsum(axis=0)
    heading = np.cumsum(steps * 0.02, axis=0)
    points = np.cumsum(heading / np.linalg.norm(heading, axis=1, keepdims=True) * 0.25, axis=0)
    primitives = fit_lines_and_arcs(points, tolerance)
    assert_continuous(primitives, points)
    assert brute_force_deviation(primitives, points) <= tolerance * (1 + 1e-6)
    assert max_deviation(primitives, points) <= tolerance * (1 + 1e-6)


def test_max_deviation_measures_between_vertices():
    # A line from (0,0,0) to (10,0,0) against a polyline bulging 0.5 mm between its vertices.
    polyline = np.array([[0, 0, 0], [5, 0.5, 0], [10, 0, 0.0]])
    assert max_deviation([Line(polyline[0], polyline[-1])], polyline) == pytest.approx(0.5)
    # Against the chord's own points the arc bulges out between them: caught by sampling the arc.
    arc = Arc((0, 0, 0), (5, 2, 0), (10, 0, 0))
    chord = np.array([[0, 0, 0], [10, 0, 0.0]])
    assert max_deviation([arc], chord) == pytest.approx(2.0, abs=1e-3)


def test_distance_to_polyline_matches_brute_force():
    rng = np.random.default_rng(5)
    polyline = np.cumsum(rng.normal(0, 0.3, (300, 3)), axis=0)
    points = polyline[::7] + rng.normal(0, 0.2, (43, 3))
    dense = np.concatenate([np.linspace(a, b, 200) for a, b in zip(polyline, polyline[1:])])
    brute = np.min(np.linalg.norm(points[:, None] - dense[None], axis=2), axis=1)
    np.testing.assert_allclose(distance_to_polyline(points, polyline, neighbours=8), brute, atol=2e-3)
    # With fewer neighbours on this rough polyline it may miss the nearest edge: never below the truth.
    assert np.all(distance_to_polyline(points, polyline) >= brute - 2e-3)


def test_rdp_keeps_every_point_within_tolerance_and_needs_many_more_lines_than_arcs():
    rng = np.random.default_rng(0)
    points = s_seam().sample(0.4) + rng.normal(0, 0.01, (1344, 3))
    indices = rdp_indices(points, 0.2)
    assert indices[0] == 0 and indices[-1] == len(points) - 1
    lines = rdp_lines(points, 0.2)
    assert SeamPath(lines).distance_to(points).max() <= 0.2
    assert len(lines) > 5 * len(fit_lines_and_arcs(points, 0.2))


def test_lines_only_mode_and_a_straight_path():
    points = straight_seam((0, 0, 0), (100, 20, 3)).sample(0.5)
    assert [type(p) for p in fit_lines_and_arcs(points, 0.01)] == [Line]
    assert all(isinstance(p, Line) for p in fit_lines_and_arcs(s_seam().sample(1.0), 0.2, arcs=False))


def test_bad_input_is_refused():
    with pytest.raises(FittingError, match="at least two"):
        fit_lines_and_arcs(np.zeros((1, 3)), 0.2)
    with pytest.raises(FittingError, match="positive"):
        fit_lines_and_arcs(np.eye(3), 0)
    with pytest.raises(FittingError, match="must move"):
        fit_lines_and_arcs(np.zeros((5, 3)), 0.2)
    with pytest.raises(FittingError, match="finite"):
        rdp_indices(np.array([[0, 0, 0], [np.nan, 0, 0]]), 0.2)
