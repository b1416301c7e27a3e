"""Each qualification figure on data with a known answer."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pbdcell.qualify import figures as fig
from pbdcell.seams import Line, SeamPath, s_seam, straight_seam


def test_repeatability_recovers_known_sigmas_and_limit():
    rng = np.random.default_rng(3)
    sigma = np.array([0.014, 0.015, 0.15])
    out = fig.repeatability(rng.normal(size=(20000, 3)) * sigma + [5.0, -2.0, 1.0], ("x", "y", "depth"))
    for axis, s in zip(("x", "y", "depth"), sigma):
        assert out[f"sigma_{axis}"]["value"] == pytest.approx(s, rel=0.02)
        assert out[f"r_{axis}"]["value"] == pytest.approx(2.8 * out[f"sigma_{axis}"]["value"])
        assert out[f"sigma_{axis}"]["samples"] == 20000
        assert "ISO 5725" in out[f"sigma_{axis}"]["iso"]


def test_repeatability_ignores_rows_with_nan_and_refuses_too_few():
    data = np.array([[0.0, 0, 0], [np.nan, 0, 0], [2.0, 0, 0]])
    assert fig.repeatability(data)["sigma_x"]["samples"] == 2
    assert fig.repeatability(data)["sigma_x"]["value"] == pytest.approx(np.sqrt(2.0))
    with pytest.raises(fig.FigureError, match="at least 2"):
        fig.repeatability(data[:2])


def test_trueness_is_the_bias_of_the_mean():
    rng = np.random.default_rng(4)
    out = fig.trueness(rng.normal(size=(40000, 3)) * 0.1 + [1.3, 0.0, -0.2], [1.0, 0.0, 0.0])
    assert out["bias_x"]["value"] == pytest.approx(0.3, abs=0.003)
    assert out["bias_z"]["value"] == pytest.approx(-0.2, abs=0.003)
    assert out["bias_length"]["value"] == pytest.approx(np.hypot(0.3, 0.2), abs=0.003)
    assert out["bias_x"]["ci95"] == pytest.approx(1.96 * 0.1 / 200, rel=0.05)


def test_error_distribution_of_a_uniform_grid():
    out = fig.error_distribution(np.arange(101.0), "mm", "test")
    assert out["median"]["value"] == 50.0
    assert out["iqr"]["value"] == 50.0
    assert out["max"]["value"] == 100.0
    assert out["median"]["samples"] == 101


def _frames(n, angle_sigma_deg, origin_sigma, rng):
    rotvecs = rng.normal(size=(n, 3)) * np.radians(angle_sigma_deg)
    base = Rotation.from_euler("z", 23.7, degrees=True)
    rotations = (Rotation.from_rotvec(rotvecs) * base).as_matrix()
    origins = np.array([-112.0, 81.0, 62.0]) + rng.normal(size=(n, 3)) * origin_sigma
    return origins, rotations


def test_frame_repeatability_recovers_origin_sigma_and_angle():
    rng = np.random.default_rng(5)
    origins, rotations = _frames(4000, 0.05, [0.8, 0.3, 0.9], rng)
    out = fig.frame_repeatability(origins, rotations)
    assert out["origin_sigma_x"]["value"] == pytest.approx(0.8, rel=0.05)
    assert out["origin_sigma_y"]["value"] == pytest.approx(0.3, rel=0.05)
    assert out["origin_sigma_z"]["value"] == pytest.approx(0.9, rel=0.05)
    # the X axis tilts by the rotation components across it: a Rayleigh angle of sigma 0.05 deg
    assert out["x_angle_mean"]["value"] == pytest.approx(0.05 * np.sqrt(np.pi / 2), rel=0.05)
    assert out["transverse_at_lever_from_mean_angle"]["value"] == pytest.approx(
        1000 * np.tan(np.radians(out["x_angle_mean"]["value"])))
    # across X at 1 m: the angle (1000 mm * 0.05 deg per direction) and the origin's across-X parts
    across_x = np.array([0.8, 0.3, 0.9]) ** 2
    x_axis = rotations.mean(axis=0)[:, 0]
    x_axis /= np.linalg.norm(x_axis)
    origin_across = across_x.sum() - across_x @ x_axis**2
    expected = np.sqrt(2 * (1000 * np.radians(0.05)) ** 2 + origin_across)
    assert out["transverse_at_lever_rms"]["value"] == pytest.approx(expected, rel=0.05)


def test_frame_trueness_of_a_known_offset():
    origins = np.array([[1.0, 0, 0], [0, 2.0, 0], [0, 0, 3.0]])
    rotations = np.stack([np.eye(3)] * 3)
    out = fig.frame_trueness(origins, rotations, np.zeros(3), np.eye(3))
    assert out["origin_displacement"]["median"]["value"] == 2.0
    assert out["x_axis_angle"]["max"]["value"] == 0.0


def test_pose_accuracy_and_repeatability():
    rng = np.random.default_rng(6)
    points = rng.normal(size=(30000, 3)) * 0.01 + [0.05, 0, 0]
    out = fig.pose_accuracy_repeatability(points, [0.0, 0.0, 0.0])
    assert out["AP"]["value"] == pytest.approx(0.05, abs=0.001)
    # l = |chi_3| * 0.01: mean 1.596 sigma, S 0.673 sigma
    assert out["RP"]["value"] == pytest.approx((1.5958 + 3 * 0.6734) * 0.01, rel=0.02)


def test_normal_plane_crossings_of_an_offset_line():
    reference = straight_seam([0.0, 0, 0], [100.0, 0, 0])
    centres, tangents = fig.stations(reference, spacing_mm=10.0)
    path = np.column_stack([np.linspace(-5, 105, 23), np.full(23, 0.3), np.zeros(23)])
    crossings = fig.normal_plane_crossings(centres, tangents, path)
    np.testing.assert_allclose(crossings[:, 0], centres[:, 0], atol=1e-9)
    np.testing.assert_allclose(crossings[:, 1], 0.3)
    far = fig.normal_plane_crossings(centres, tangents, path + [0, 20.0, 0], max_offset_mm=10.0)
    assert np.all(np.isnan(far))


def test_path_accuracy_and_repeatability_of_runs_with_known_offsets():
    reference = s_seam((0.0, 0.0, 0.0))
    normal = np.array([0.0, 0.0, 1.0])
    dense = reference.sample(0.2)
    # runs lifted 0.1 mm, 0.2 mm, 0.3 mm: barycentre 0.2 mm off, l = 0.1, 0, 0.1 about it
    runs = [dense + h * normal for h in (0.1, 0.2, 0.3)]
    out = fig.path_accuracy_repeatability(reference, runs)
    assert out["AT"]["value"] == pytest.approx(0.2, abs=1e-6)
    spread = np.array([0.1, 0.0, 0.1])
    assert out["RT"]["value"] == pytest.approx(spread.mean() + 3 * spread.std(ddof=1), abs=1e-6)
    assert out["AT"]["runs"] == 3
    assert out["AT"]["samples"] == 3 * out["AT"]["planes"]


def test_path_figures_need_two_runs():
    reference = straight_seam([0.0, 0, 0], [10.0, 0, 0])
    with pytest.raises(fig.FigureError, match="at least 2"):
        fig.path_accuracy_repeatability(reference, [reference.sample(0.5)])


def test_demonstration_precision_recovers_bias_and_sigma():
    rng = np.random.default_rng(7)
    reference = straight_seam([0.0, 0, 0], [200.0, 0, 0])
    base = reference.sample(0.5)
    # each demonstration: a 0.05 mm lateral bias plus independent noise of 0.02 mm per direction
    demos = [base + [0.0, 0.05, 0.0] + np.column_stack([np.zeros(len(base)), rng.normal(size=(len(base), 2)) * 0.02])
             for _ in range(12)]
    out = fig.demonstration_precision(reference, demos)
    assert out["sigma_r"]["value"] == pytest.approx(0.02, rel=0.05)
    assert out["bias_mean"]["value"] == pytest.approx(0.05, abs=0.005)
    assert out["r"]["value"] == pytest.approx(2.8 * out["sigma_r"]["value"])


def test_reproducibility_separates_within_and_between_groups():
    rng = np.random.default_rng(8)
    groups = [rng.normal(loc, 0.1, size=400) for loc in rng.normal(0.0, 0.3, size=40)]
    out = fig.reproducibility(groups)
    assert out["s_r"]["value"] == pytest.approx(0.1, rel=0.05)
    assert out["s_L"]["value"] == pytest.approx(0.3, rel=0.25)
    assert out["s_R"]["value"] == pytest.approx(np.hypot(out["s_r"]["value"], out["s_L"]["value"]))
    assert out["R"]["value"] == pytest.approx(2.8 * out["s_R"]["value"])


def test_two_sided_deviation_of_an_offset_polyline():
    path = SeamPath([Line([0.0, 0, 0], [50.0, 0, 0])])
    polyline = np.column_stack([np.linspace(0, 50, 11), np.full(11, 0.1), np.zeros(11)])
    out = fig.two_sided_deviation(path, polyline)
    assert out["max"]["value"] == pytest.approx(0.1)
    assert out["rms"]["value"] == pytest.approx(0.1)
    # a program shorter than the demonstration: the uncovered end counts
    short = SeamPath([Line([0.0, 0, 0], [40.0, 0, 0])])
    assert fig.two_sided_deviation(short, polyline)["max"]["value"] == pytest.approx(np.hypot(10.0, 0.1))


def test_rss_with_unknowns():
    assert fig.rss([0.3, 0.4]) == pytest.approx(0.5)
    assert fig.rss([0.3, None]) is None


def test_pen_points_start_where_the_torch_switches_on():
    from pbdcell.qualify.stages import pen_points

    p = np.arange(7.0)[:, None] * [1.0, 0.0, 0.0]
    process = np.array([0, 0, 1, 1, 0, 1, 1], dtype=bool)
    np.testing.assert_array_equal(pen_points(p, process)[:, 0], [1, 2, 3, 4, 5, 6])
    assert len(pen_points(p, np.zeros(7, bool))) == 0
