import numpy as np
import pytest

from pbdcell.simulation import PUBLISHED_TIP_SIGMA_MM, calibrate_noise, default_noise, default_world, dwell
from pbdcell.simulation.noise import predicted_tip_sigma_mm
from pbdcell.simulation.scenarios import dwell_R_camera_from_pointer
from pbdcell.tracking import default_pointer_model, track

MODEL = default_pointer_model()
WORLD = default_world()


def tracked_tip_errors_camera(scenario):
    errors = []
    for i in range(scenario.frame_count):
        frame = scenario.frame_at(i)
        if frame.dropped:
            continue
        result = track(MODEL, frame.markers_mm)
        if result.ok:
            errors.append(result.tip_mm - frame.tip_mocap_mm)
    return np.array(errors) @ scenario.world.R_mocap_from_camera  # rows in camera x, y, depth


def test_noise_calibration_reaches_the_published_sigmas_in_the_dwell_pose():
    rotation = dwell_R_camera_from_pointer(WORLD, MODEL)
    marker, common = calibrate_noise(MODEL, rotation)
    np.testing.assert_allclose(predicted_tip_sigma_mm(MODEL, rotation, marker, common), PUBLISHED_TIP_SIGMA_MM, rtol=1e-6)
    # the per-marker part is anisotropic like the camera: depth ten times the lateral
    assert marker[2] == pytest.approx(10 * marker[0])
    assert min(marker) > 0 and min(common) >= 0


def test_tracked_tip_on_the_support_scatters_like_the_published_cell():
    scenario = dwell(0, duration_s=20.0)
    errors = tracked_tip_errors_camera(scenario)
    assert len(errors) > 0.9 * scenario.frame_count
    sigma = errors.std(axis=0)
    # 2200+ samples: the sigma estimate is good to ~1.5 %; allow 8 %
    np.testing.assert_allclose(sigma, PUBLISHED_TIP_SIGMA_MM, rtol=0.08)
    assert np.abs(errors.mean(axis=0)).max() < 4 * sigma.max() / np.sqrt(len(errors))
    # the big axis is the depth axis: in mocap it is not along any coordinate axis
    assert sigma[2] > 8 * max(sigma[0], sigma[1])


def test_without_the_common_part_lateral_tip_noise_is_anisotropic():
    # why the model has a common part: per-marker noise alone is amplified across the shaft
    rotation = dwell_R_camera_from_pointer(WORLD, MODEL)
    tip = predicted_tip_sigma_mm(MODEL, rotation, (0.01, 0.01, 0.01))
    assert max(tip[:2]) > 2.5 * min(tip[:2])


def test_default_noise_uses_the_calibration_and_realistic_event_rates():
    noise = default_noise()
    marker, common = calibrate_noise(MODEL, dwell_R_camera_from_pointer(WORLD, MODEL))
    assert noise.marker_sigma_camera_mm == marker and noise.common_sigma_camera_mm == common
    assert 0 < noise.dropout_probability < 0.01
    assert noise.occlusion_rate_hz > 0 and noise.ghost_rate_hz > 0
    assert noise.noise_free().marker_sigma_camera_mm == (0.0, 0.0, 0.0)


def test_noise_grows_with_the_distance_from_the_bar():
    far = default_world(camera_distance_mm=2 * 1400.0)
    noise = default_noise()  # sigmas that hold at ~1.4 m
    scenario = dwell(0, duration_s=10.0, world=far, noise=noise)
    sigma = tracked_tip_errors_camera(scenario).std(axis=0)
    # lateral sigmas ~ distance, depth sigma ~ distance squared
    ratio = 2800.0 / noise.reference_distance_mm * np.array([1.0, 1.0, 2800.0 / noise.reference_distance_mm])
    rotation = dwell_R_camera_from_pointer(far, MODEL)
    expected = predicted_tip_sigma_mm(MODEL, rotation, np.multiply(noise.marker_sigma_camera_mm, ratio),
                                      np.multiply(noise.common_sigma_camera_mm, ratio))
    np.testing.assert_allclose(sigma, expected, rtol=0.08)
    assert sigma[2] > 3.5 * PUBLISHED_TIP_SIGMA_MM[2]
