"""The pointer clamped in the robot's tool (realcell.held): what the bar sees at a parked pose."""
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as ScipyRotation

from pbdcell.simulation.messages import frame_message
from pbdcell.simulation.noise import marker_noise_mm
from pbdcell.simulation.pose import hand_attitude
from pbdcell.simulation.realcell import cell_noise, cell_profile, cell_world, executed_path, mocap
from pbdcell.simulation.realcell.held import (
    HELD, OUT_OF_VIEW, fixture_markers_mm, held_frames, held_scenario, out_of_view_scenario, pose_seed,
    session_drift_mm, session_seed, tool_heading_rad,
)
from pbdcell.simulation.realcell.measure import PARK_S, robot_held_tips_mm
from pbdcell.simulation.realcell.pointer import plate_normal_pointer, true_pointer
from pbdcell.simulation.scenario import Scenario
from pbdcell.simulation.scenarios import DWELL_ATTITUDE
from pbdcell.simulation.truth import scenario_truth, truth_arrays
from pbdcell.tracking.model import default_pointer_model
from pbdcell.tracking.tracker import track

POSE_USER_MM = np.array([200.0, -300.0, 3.0])
OTHER_POSE_USER_MM = np.array([360.0, -140.0, -57.0])
MODEL = default_pointer_model()
# paper's bar without its systematic errors: what is left between the tracked and the true tip is noise
PAPER_NOISE_ONLY = cell_profile("paper").without("mocap.field", "mocap.centroid_bias", "mocap.drift", "pointer")


def tracked_mm(pointer_markers_mm: np.ndarray) -> np.ndarray:
    return np.array([track(MODEL, frame).tip_mm for frame in pointer_markers_mm])


def held(profile, point=POSE_USER_MM, heading=0.3, seed=1, drift=None, frames=600, others=False):
    return held_frames(profile, point, heading, np.random.default_rng(seed), drift_mm=drift, frames=frames,
                       others_rng=np.random.default_rng([seed, 9]) if others else None)


@pytest.mark.parametrize("profile", [cell_profile("ideal"), PAPER_NOISE_ONLY], ids=["ideal", "paper-noise-only"])
def test_the_tracked_tip_is_the_true_tip_within_the_noise(profile):
    frames = held(profile)
    error = tracked_mm(frames.pointer_markers_mm) - frames.tip_mocap_mm
    assert np.abs(error.mean(axis=0)).max() < 0.03  # 600 frames: the mean's sigma is 0.006 mm along depth
    assert 0.02 < np.linalg.norm(error.std(axis=0)) < 0.3  # the published tip noise, not none


def test_the_drift_moves_everything_the_bar_measures_by_itself():
    profile = cell_profile("paper")
    drift = np.array([0.1, -0.4, 0.25])
    still, moved = held(profile, others=True), held(profile, drift=drift, others=True)
    np.testing.assert_array_equal(moved.tip_mocap_mm, still.tip_mocap_mm)
    np.testing.assert_allclose(tracked_mm(moved.pointer_markers_mm) - tracked_mm(still.pointer_markers_mm),
                               np.broadcast_to(drift, (600, 3)), atol=1e-9)
    np.testing.assert_allclose(moved.other_markers_mm - still.other_markers_mm, np.broadcast_to(drift, (600, 4, 3)),
                               atol=1e-9)


def test_the_fixture_draws_from_its_own_generator():
    profile = cell_profile("paper")
    alone, beside = held(profile), held(profile, others=True)
    np.testing.assert_array_equal(alone.pointer_markers_mm, beside.pointer_markers_mm)
    assert alone.other_markers_mm.shape == (600, 0, 3) and beside.other_markers_mm.shape == (600, 4, 3)


def test_the_fixture_has_the_field_and_the_noise_of_a_realised_scenario():
    profile = cell_profile("paper")
    world = cell_world(profile)
    noise = cell_noise(profile, world, MODEL)
    fixture = fixture_markers_mm(profile, 2000, np.random.default_rng(4))
    field = mocap.systematic_error_mm(profile.seed, world.other_markers_mm, world.R_mocap_from_camera,
                                      profile.on("mocap.field"))
    assert np.linalg.norm(field, axis=1).min() > 0.05  # the field is there to be found
    np.testing.assert_allclose(fixture.mean(axis=0), world.other_markers_mm + field, atol=0.02)
    expected = marker_noise_mm(np.random.default_rng(5), np.broadcast_to(world.other_markers_mm, (2000, 4, 3)),
                               noise, world).std(axis=0)
    np.testing.assert_allclose(fixture.std(axis=0), expected, rtol=0.1, atol=1e-3)


def test_on_paper_the_true_tip_is_off_the_command_by_the_robots_static_errors():
    profile = cell_profile("paper")
    world = cell_world(profile)
    t = np.arange(600) / 120.0
    static = executed_path(t, np.broadcast_to(POSE_USER_MM, (600, 3)),
                           profile.without("robot.repeatability", "robot.pen", "robot.corner"),
                           np.random.default_rng(0), heading_rad=0.3)[0]
    first, second = held(profile, seed=1), held(profile, seed=2)  # the same pose, parked twice
    assert np.linalg.norm(static - POSE_USER_MM) > 0.05
    for park in (first, second):
        assert np.linalg.norm(park.tip_user_mm.mean(axis=0) - static) < 0.05  # repeatability: 0.014 mm per axis
    assert np.linalg.norm(first.tip_mocap_mm.mean(axis=0) - second.tip_mocap_mm.mean(axis=0)) < 0.06
    commanded_mocap = world.user_to_mocap(POSE_USER_MM)
    assert 0.05 < np.linalg.norm(first.tip_mocap_mm.mean(axis=0) - commanded_mocap) < 3.0


def test_on_the_ideal_cell_the_robot_is_exact():
    frames = held(cell_profile("ideal"))
    world = cell_world(cell_profile("ideal"))
    np.testing.assert_allclose(frames.tip_mocap_mm, np.broadcast_to(world.user_to_mocap(POSE_USER_MM), (600, 3)),
                               atol=1e-9)


def test_a_session_has_one_drift_at_every_pose_and_the_next_session_another():
    profile = cell_profile("paper").without("mocap.field", "mocap.centroid_bias", "pointer")
    first, second = session_seed(0, 1), session_seed(0, 2)
    drift = session_drift_mm(profile, first)
    np.testing.assert_array_equal(drift, session_drift_mm(profile, first))
    assert np.linalg.norm(session_drift_mm(profile, second) - drift) > 0.1
    assert session_drift_mm(cell_profile("ideal"), first) is None

    def offset(session, pose, point):  # what the bar gets wrong at a pose: the session's drift and noise
        scenario = held_scenario(profile, point, 0.0, seed=pose_seed(session, pose),
                                 drift_mm=session_drift_mm(profile, session), duration_s=5.0, rate_hz=120.0)
        return (tracked_mm(scenario.pointer_markers_mm) - scenario.tip_mocap_mm).mean(axis=0)

    np.testing.assert_allclose(offset(first, 1, POSE_USER_MM), drift, atol=0.03)
    np.testing.assert_allclose(offset(first, 2, OTHER_POSE_USER_MM), drift, atol=0.03)
    np.testing.assert_allclose(offset(second, 1, POSE_USER_MM), session_drift_mm(profile, second), atol=0.03)


@pytest.mark.parametrize("name", ["paper", "ideal"])
def test_a_held_scenario_plays_like_any_scenario(name):
    profile = cell_profile(name)
    scenario = held_scenario(profile, POSE_USER_MM, 0.3, seed=3, drift_mm=session_drift_mm(profile, 3),
                             duration_s=2.0, rate_hz=120.0)
    assert isinstance(scenario, Scenario) and scenario.name == HELD and scenario.frame_count == 240
    assert [p.label for p in scenario.phases] == [HELD] and set(scenario.phase) == {HELD}
    assert not scenario.dropped.any() and np.isnan(scenario.ghost_markers_mm).all()
    frame = scenario.frame_at(17)
    assert len(frame.markers_mm) == MODEL.marker_count + 4 and None not in frame.pointer_rows
    assert frame.rigid_body.ok and np.linalg.norm(frame.rigid_body.tip_mm - frame.tip_mocap_mm) < 2.0
    message = frame_message(frame, 17, frame.time_s)
    assert message["rigid_bodies"][0]["tracking_valid"] and len(message["unlabeled_markers"]) == len(frame.markers_mm)
    truth = scenario_truth(scenario)
    json.dumps(truth, allow_nan=False)
    assert truth["scenario"] == HELD and truth["seams"] == {} and truth["frames"]["dropped"] == 0
    assert truth_arrays(scenario)["orientation_xyzw"].shape == (240, 4)


def test_out_of_view_the_bar_sees_the_fixture_only():
    profile = cell_profile("paper")
    scenario = out_of_view_scenario(profile, seed=3, drift_mm=None, duration_s=1.0, rate_hz=120.0)
    frame = scenario.frame_at(0)
    assert frame.pointer_rows == (None,) * MODEL.marker_count and len(frame.markers_mm) == 4
    assert not frame.rigid_body.ok and np.isnan(frame.tip_mocap_mm).all() and frame.phase == OUT_OF_VIEW
    assert not frame_message(frame, 0, 0.0)["rigid_bodies"][0]["tracking_valid"]
    json.dumps(scenario_truth(scenario), allow_nan=False)


def same_angle(a_rad: float, b_rad: float) -> bool:
    return abs(np.angle(np.exp(1j * (a_rad - b_rad)))) < 1e-9


@pytest.mark.parametrize("heading_deg", [0.0, 30.0, 90.0, -135.0, 180.0])
def test_the_tool_pointing_down_has_the_heading_of_its_first_angle(heading_deg):
    assert same_angle(tool_heading_rad([heading_deg, 180.0, 180.0]), np.radians(heading_deg))


def test_the_tools_heading_for_any_attitude_and_none():
    for zyz in np.random.default_rng(3).uniform([-180, 5, -180], [180, 175, 180], (20, 3)):
        x_axis = ScipyRotation.from_euler("ZYZ", zyz, degrees=True).as_matrix()[:, 0]
        assert same_angle(tool_heading_rad(zyz), np.arctan2(x_axis[1], x_axis[0]))
    assert same_angle(tool_heading_rad([0.0, 180.0, 0.0]), np.pi)  # pointing down, x along -X
    assert tool_heading_rad(None) == 0.0


# --- robot_held_tips_mm, bit for bit what it was before it used held_frames ----------------------
def reference_robot_held_tips_mm(profile, commanded_user_mm, rng, *, headings_rad=None,
                                 tcp_correction_mm=(0.0, 0.0, 0.0), rate_hz=120.0, drift_mm=None):
    """The loop robot_held_tips_mm had before held_frames existed (kept as the reference)."""
    world, model = cell_world(profile), default_pointer_model()
    noise = cell_noise(profile, world, model)
    commanded = np.atleast_2d(np.asarray(commanded_user_mm, dtype=float))
    headings = np.zeros(len(commanded)) if headings_rad is None else np.asarray(headings_rad, dtype=float)
    parked = profile.without("robot.pen", "robot.corner")
    markers_p, tip_p, _ = true_pointer(model, profile.seed, profile.on("pointer.model"), profile.on("pointer.radius"))
    R = world.R_mocap_from_user @ hand_attitude(model, world, **DWELL_ATTITUDE).as_matrix()
    normal = R @ plate_normal_pointer(model)
    frames = max(3, int(PARK_S * rate_hz))
    t = np.arange(frames) / rate_hz
    measured, truth = [], []
    for point, heading in zip(commanded, headings):
        actual = executed_path(t, np.broadcast_to(point, (frames, 3)), parked, rng,
                               tcp_correction_mm=tcp_correction_mm, heading_rad=float(heading))
        markers = world.user_to_mocap(actual)[:, None, :] + (markers_p - tip_p) @ R.T
        seen = markers + marker_noise_mm(rng, markers, noise, world)
        if (p := profile.on("mocap.field")) is not None:
            seen = seen + mocap.systematic_error_mm(profile.seed, markers, world.R_mocap_from_camera, p)
        if (p := profile.on("mocap.centroid_bias")) is not None:
            seen = seen + mocap.centroid_bias_mm(markers, np.broadcast_to(normal, (frames, 3)),
                                                 world.camera_position_mm, p)
        if drift_mm is not None:
            seen = seen + drift_mm
        measured.append(np.mean([r.tip_mm for r in (track(model, f) for f in seen) if r.ok], axis=0))
        truth.append(actual.mean(axis=0))
    return np.array(measured), np.array(truth)


@pytest.mark.parametrize("name", ["paper", "ideal"])
@pytest.mark.parametrize("seed", [0, 7])
def test_robot_held_tips_are_bit_for_bit_what_they_were(name, seed):
    profile = cell_profile(name)
    points = np.array([POSE_USER_MM, OTHER_POSE_USER_MM, [40.0, -460.0, -57.0]])
    options = [{"headings_rad": np.radians([0.0, 90.0, 270.0]), "drift_mm": np.array([0.02, -0.3, 0.1])},
               {"tcp_correction_mm": (0.1, -0.2, 0.05), "rate_hz": 240.0}]
    for kwargs in options:
        now = robot_held_tips_mm(profile, points, np.random.default_rng(seed), **kwargs)
        before = reference_robot_held_tips_mm(profile, points, np.random.default_rng(seed), **kwargs)
        assert all(np.array_equal(a, b) for a, b in zip(now, before))
