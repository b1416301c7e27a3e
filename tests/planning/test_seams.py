"""Seam geometry: the ground truth every form-error figure is measured against."""
import numpy as np
import pytest

from pbdcell.seams import Arc, Line, SeamError, SeamPath, s_seam, straight_seam


def test_line_length_points_and_distance():
    seam = straight_seam((0, 0, 0), (30, 40, 0))
    assert seam.length == pytest.approx(50)
    np.testing.assert_allclose(seam.point_at(25), [15, 20, 0])
    np.testing.assert_allclose(seam.tangent_at(10), [0.6, 0.8, 0])
    # beside the middle, beyond the end, above the start
    d = seam.distance_to([[15 - 8, 20 + 6, 0], [60, 80, 0], [0, 0, 7]])
    np.testing.assert_allclose(d, [10, 50, 7])


def test_arc_through_three_points_knows_its_circle():
    arc = Arc((10, 0, 5), (0, 10, 5), (-10, 0, 5))
    np.testing.assert_allclose(arc.centre, [0, 0, 5], atol=1e-12)
    assert arc.radius == pytest.approx(10)
    np.testing.assert_allclose(arc.normal, [0, 0, 1])
    assert arc.sweep_deg == pytest.approx(180)
    assert arc.length == pytest.approx(10 * np.pi)
    np.testing.assert_allclose(arc.points_at(np.array([arc.length / 2])), [[0, 10, 5]], atol=1e-12)
    np.testing.assert_allclose(arc.tangents_at(np.array([0.0])), [[0, 1, 0]], atol=1e-12)


def test_arc_running_clockwise_has_its_normal_flipped_and_sweep_through_via():
    arc = Arc((10, 0, 0), (0, -10, 0), (0, 10, 0))  # 270 deg clockwise in XY
    np.testing.assert_allclose(arc.normal, [0, 0, -1])
    assert arc.sweep_deg == pytest.approx(270)


def test_arc_distance_inside_wedge_is_radial_outside_is_to_nearest_end():
    arc = Arc((10, 0, 0), (0, 10, 0), (-10, 0, 0))
    d = arc.distance_to(np.array([[0, 13, 4], [0, 0, 0], [0, -10, 0], [12, -1, 0]]))
    np.testing.assert_allclose(d, [5, 10, np.hypot(10, 10), np.hypot(2, 1)])


def test_distance_matches_dense_sampling_on_the_s_seam():
    seam = s_seam(start=(5, -3, 0), direction_deg=30, z_mm=2)
    rng = np.random.default_rng(1)
    points = seam.sample(20.0)[:, :] + rng.normal(0, 15, (28, 3))
    dense = seam.sample(0.01)
    brute = np.min(np.linalg.norm(points[:, None, :] - dense[None], axis=2), axis=1)
    np.testing.assert_allclose(seam.distance_to(points), brute, atol=1e-4)


def test_s_seam_shape():
    seam = s_seam()
    assert [type(e).__name__ for e in seam.elements] == ["Line", "Arc", "Arc", "Line"]
    assert seam.length == pytest.approx(160 + 120 * np.pi)
    np.testing.assert_allclose(seam.end, [160, 240, 0], atol=1e-9)
    assert [e.normal[2] for e in seam.elements[1:3]] == pytest.approx([1, -1])
    assert all(e.sweep_deg == pytest.approx(180) and e.radius == pytest.approx(60) for e in seam.elements[1:3])
    np.testing.assert_allclose(seam.tangent_at(seam.length), [1, 0, 0], atol=1e-9)
    assert np.all(s_seam(z_mm=7).sample(5)[:, 2] == 7)


def test_points_are_continuous_and_sample_spacing_is_bounded():
    seam = s_seam()
    points = seam.sample(1.0)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert steps.max() <= 1.0 + 1e-9
    np.testing.assert_allclose(points[[0, -1]], [seam.start, seam.end], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(seam.tangents_at(np.linspace(0, seam.length, 50)), axis=1), 1)
    assert np.all(seam.distance_to(points) < 1e-9)


def test_broken_or_degenerate_geometry_is_refused():
    with pytest.raises(SeamError, match="join end to end"):
        SeamPath([Line((0, 0, 0), (1, 0, 0)), Line((1, 0.1, 0), (2, 0, 0))])
    with pytest.raises(SeamError, match="not on one line"):
        Arc((0, 0, 0), (1, 0, 0), (2, 0, 0))
    with pytest.raises(SeamError, match="distinct"):
        Line((1, 1, 1), (1, 1, 1))
    with pytest.raises(SeamError, match="at least one"):
        SeamPath([])
