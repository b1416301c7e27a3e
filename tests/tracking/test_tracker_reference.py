"""The tracker's fit against an independent reference computed here: Kabsch by numpy SVD, written out.

The tracker fits three-marker pointers in closed form and other models with its own plain-float
Kabsch; on random noisy poses (mirrored ones too, and among ghosts) both must give the
least-squares rotation, translation, tip, residual and quality of the textbook algorithm.
"""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pbdcell.tracking import TrackingError, default_pointer_model, fit_rigid, load_pointer_model, track
from pbdcell.tracking.tracker import FEW_MARKERS, _visible_points

POINTER = default_pointer_model()
TETRA = load_pointer_model({"name": "tetra", "markers_mm": [[0, 0, 0], [45, 47, -1], [-5, -30, 33], [58, 55, -15]],
                            "tip_mm": [30, -150, 0], "tip_radius_mm": 3})


def reference_kabsch(model_points, measured):
    """Least-squares proper rotation and translation, measured ~ R @ model + t."""
    model_centre, measured_centre = model_points.mean(axis=0), measured.mean(axis=0)
    h = (model_points - model_centre).T @ (measured - measured_centre)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rotation, measured_centre - rotation @ model_centre


def reference_answer(model, measured, tolerance_mm):
    rotation, translation = reference_kabsch(model.markers_mm, measured)
    misfit = measured - (model.markers_mm @ rotation.T + translation)
    measured_d = np.linalg.norm(measured[:, None, :] - measured[None, :, :], axis=2)
    worst = np.max(np.abs(measured_d - model.distances_mm))
    return {"R": rotation, "t": translation, "tip": rotation @ model.tip_mm + translation,
            "residual": math.sqrt(np.sum(misfit**2) / len(measured)), "quality": max(0.0, 1.0 - worst / tolerance_mm)}


def noisy_pose(model, rng, sigma, mirrored=False):
    rotation = Rotation.random(random_state=rng).as_matrix()
    measured = model.markers_mm @ rotation.T + rng.uniform(-900, 900, 3) + rng.normal(0, sigma, model.markers_mm.shape)
    return measured @ np.diag([1.0, 1.0, -1.0]) if mirrored else measured


def assert_matches_reference(result, expected):
    assert result.ok, result.reason
    assert np.max(np.abs(result.R_mocap_from_pointer - expected["R"])) < 1e-9
    assert np.max(np.abs(result.t_mocap_mm - expected["t"])) < 1e-9
    assert np.max(np.abs(result.tip_mm - expected["tip"])) < 1e-9
    assert abs(result.residual_rms_mm - expected["residual"]) < 1e-9
    assert abs(result.quality - expected["quality"]) < 1e-9
    assert np.linalg.det(result.R_mocap_from_pointer) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("model", [POINTER, TETRA], ids=["three markers", "four markers"])
def test_fit_matches_the_svd_reference_on_random_noisy_poses(model):
    rng = np.random.default_rng(20261213)
    for trial in range(300):
        sigma = [0.0, 0.02, 0.1, 0.2][trial % 4]
        # mirrored triangles still fit (flipped over); a mirrored tetrahedron would be rejected
        mirrored = model is POINTER and trial % 3 == 0
        measured = noisy_pose(model, rng, sigma, mirrored)
        result = track(model, measured.tolist(), tolerance_mm=2.0)
        assert result.marker_indices == tuple(range(model.marker_count))
        assert_matches_reference(result, reference_answer(model, measured, 2.0))


def test_fit_among_ghosts_and_other_markers_matches_the_reference():
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(100):
        measured = noisy_pose(POINTER, rng, 0.1)
        ghosts = measured[rng.integers(0, 3, 2)] + rng.normal(0, 20, (2, 3))
        cloud = np.vstack([measured, rng.uniform(-900, 900, (4, 3)), ghosts])
        order = rng.permutation(len(cloud))
        result = track(POINTER, cloud[order].tolist())
        if not result.ok:  # a ghost may spoil the frame; then the reference has nothing to compare
            continue
        assert [int(order[i]) for i in result.marker_indices] == [0, 1, 2]
        assert_matches_reference(result, reference_answer(POINTER, measured, 1.0))
        compared += 1
    assert compared > 80


def test_fit_agrees_with_scipy_align_vectors():
    rng = np.random.default_rng(3)
    for _ in range(50):
        measured = noisy_pose(POINTER, rng, 0.1)
        result = track(POINTER, measured)
        centred_model = POINTER.markers_mm - POINTER.markers_mm.mean(axis=0)
        rotation, _ = Rotation.align_vectors(measured - measured.mean(axis=0), centred_model)
        assert np.max(np.abs(result.R_mocap_from_pointer - rotation.as_matrix())) < 1e-9


def test_fit_rigid_matches_the_reference():
    rng = np.random.default_rng(5)
    for model in (POINTER, TETRA):
        for trial in range(60):
            # a mirrored tetrahedron's best orthogonal fit is a reflection: the fit must still be a rotation
            measured = noisy_pose(model, rng, 0.3, mirrored=trial % 2 == 1)
            rotation, translation = fit_rigid(model.markers_mm, measured)
            expected_r, expected_t = reference_kabsch(model.markers_mm, measured)
            assert np.max(np.abs(rotation - expected_r)) < 1e-9
            assert np.max(np.abs(translation - expected_t)) < 1e-9
            assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(TrackingError, match=r"\(M, 3\)"):
        fit_rigid(POINTER.markers_mm, POINTER.markers_mm[:2])


def test_bus_lists_and_arrays_are_read_alike():
    rows = [[1.5, 2.0, 3.0], [math.nan, 0.0, 0.0], [4.0, 5.0, 6.5], [7.0, math.inf, 1.0], [0.0, 0.0, 0.0]]
    assert _visible_points(rows) == ([[1.5, 2.0, 3.0], [4.0, 5.0, 6.5], [0.0, 0.0, 0.0]], [0, 2, 4])
    points, indices = _visible_points(np.array(rows))
    assert [list(p) for p in points] == [[1.5, 2.0, 3.0], [4.0, 5.0, 6.5], [0.0, 0.0, 0.0]] and indices == [0, 2, 4]
    # a frame of a few markers is tested in Python, a scene of many with numpy: the same answer
    many = np.array(rows * 5)
    assert len(many) > FEW_MARKERS
    points, indices = _visible_points(many)
    assert indices == [i for i in range(len(many)) if i % 5 in (0, 2, 4)]
    assert [list(p) for p in points] == [list(many[i]) for i in indices]
    for count in (FEW_MARKERS, FEW_MARKERS + 1):
        scene = np.arange(count * 3, dtype=float).reshape(count, 3)
        scene[count // 2, 1] = np.nan
        points, indices = _visible_points(scene)
        assert indices == [i for i in range(count) if i != count // 2]
        assert [list(p) for p in points] == scene[indices].tolist()
    # not plain floats (ints, numpy scalars, strings numpy reads): the numpy path decides, as before
    assert _visible_points([[1, 2, 3]])[0] == [(1.0, 2.0, 3.0)]
    assert _visible_points([[np.float32(1), 2.0, 3.0]])[0] == [(1.0, 2.0, 3.0)]
    assert _visible_points([]) == ([], [])
    with pytest.raises(TrackingError, match=r"\(N, 3\)"):
        _visible_points([[1.0, 2.0], [3.0, 4.0]])
    with pytest.raises(TrackingError, match=r"\(N, 3\)"):
        _visible_points([1.0, 2.0, 3.0])


def test_triangle_search_finds_what_the_general_search_finds_in_the_same_order():
    from pbdcell.tracking.tracker import _assignments, _distance_matrix, _triangles

    rng = np.random.default_rng(11)
    model_d = POINTER.distances_mm.tolist()
    for trial in range(40):
        pointer = noisy_pose(POINTER, rng, 0.2)
        near_copies = pointer[rng.integers(0, 3, 4)] + rng.normal(0, 1.5, (4, 3))  # many candidates at 3 mm
        cloud = np.vstack([near_copies[:2], pointer, near_copies[2:], rng.uniform(-300, 300, (3, 3))])
        dist = _distance_matrix(cloud[rng.permutation(len(cloud))].tolist())
        for tolerance in (0.5, 3.0):
            fast, general = _triangles(model_d, dist, tolerance), list(_assignments(model_d, dist, tolerance))
            assert [a for a, _, _ in fast] == [a for a, _, _ in general]  # same order: same winner on a tie
            for (_, sq_fast, worst_fast), (_, sq_general, worst_general) in zip(fast, general):
                assert sq_fast == pytest.approx(sq_general, rel=1e-12) and worst_fast == worst_general
