import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pbdcell.tracking import TrackingError, pivot_calibrate, poses_from_markers

TIP = np.array([-3.2, -172.5, -12.0])
PIVOT = np.array([250.0, -40.0, 1300.0])


def poses_about_pivot(seed, count=200, spread_deg=35.0, axes="xy"):
    rng = np.random.default_rng(seed)
    angles = np.zeros((count, 3))
    for axis in axes:
        angles[:, "xyz".index(axis)] = rng.uniform(-spread_deg, spread_deg, count)
    base = Rotation.from_euler("x", -60, degrees=True)
    rotations = (base * Rotation.from_euler("xyz", angles, degrees=True)).as_matrix()
    translations = PIVOT - rotations @ TIP
    return rotations, translations


def test_exact_poses_give_the_exact_offset():
    rotations, translations = poses_about_pivot(1)
    result = pivot_calibrate(rotations, translations)
    np.testing.assert_allclose(result.tip_offset_mm, TIP, atol=1e-9)
    np.testing.assert_allclose(result.pivot_mm, PIVOT, atol=1e-9)
    assert result.residual_rms_mm < 1e-9
    assert result.warning is None


def test_noisy_poses_recover_the_offset():
    rng = np.random.default_rng(2)
    rotations, translations = poses_about_pivot(2, count=400)
    noisy = translations + rng.normal(0, 0.1, translations.shape)
    result = pivot_calibrate(rotations, noisy)
    # sigma / sqrt(N) * condition number is the expected scale of the error
    assert np.linalg.norm(result.tip_offset_mm - TIP) < 0.1
    assert result.residual_rms_mm == pytest.approx(0.1 * np.sqrt(3), rel=0.15)


def test_noisy_markers_recover_the_offset_through_poses_from_markers():
    rng = np.random.default_rng(3)
    markers_pointer = np.array([[-40.113, -11.824, 0.0], [47.887, -11.824, 0.0], [-7.773, 23.647, 0.0]])
    rotations, translations = poses_about_pivot(3, count=300)
    frames = np.einsum("nij,mj->nmi", rotations, markers_pointer) + translations[:, None, :]
    frames += rng.normal(0, 0.05, frames.shape)
    shuffled = np.array([frame[rng.permutation(3)] for frame in frames])
    r, t, markers = poses_from_markers(shuffled)
    result = pivot_calibrate(r, t)
    # the data-built marker frame differs from the CMM frame; compare frame-invariant facts
    assert np.linalg.norm(result.pivot_mm - PIVOT) < 0.2
    assert np.linalg.norm(result.tip_offset_mm) == pytest.approx(
        np.linalg.norm(TIP - markers_pointer.mean(axis=0)), abs=0.2
    )
    np.testing.assert_allclose(markers.mean(axis=0), 0, atol=1e-9)


def test_rotation_about_one_axis_only_warns():
    rotations, translations = poses_about_pivot(4, axes="x", spread_deg=40)
    rotations2, translations2 = poses_about_pivot(5, axes="xy", spread_deg=5)
    rotations = np.concatenate([rotations, rotations2])
    translations = np.concatenate([translations, translations2])
    result = pivot_calibrate(rotations, translations)
    assert result.warning is not None and "two axes" in result.warning


def test_degenerate_and_malformed_input_raise():
    rotations = np.repeat(np.eye(3)[None], 10, axis=0)
    with pytest.raises(TrackingError, match="do not determine"):
        pivot_calibrate(rotations, np.zeros((10, 3)))
    with pytest.raises(TrackingError, match="at least 3 poses"):
        pivot_calibrate(rotations[:2], np.zeros((2, 3)))
    with pytest.raises(TrackingError, match=r"\(N, 3, 3\)"):
        pivot_calibrate(np.zeros((4, 3)), np.zeros((4, 3)))
