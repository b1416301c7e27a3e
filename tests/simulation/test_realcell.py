"""Each error source of the real cell on its own, against its parameter (seeds fixed)."""
import numpy as np
import pytest
from scipy.stats import norm

from pbdcell.simulation.realcell import CellProfileError, cell_profile, cell_scenario, executed_path, ideal, paper
from pbdcell.simulation.realcell import mocap, operator, robot, scan, work
from pbdcell.simulation.realcell.pointer import true_pointer
from pbdcell.simulation.realcell.profile import (
    AbsoluteAccuracy, BarDrift, CentroidBias, CellProfile, EdgeForm, LatencyJitter, LiftOff, OcclusionMerging,
    PointerModelError, ScannerDistortion, SlackContact, SpeedChanges, SystematicField, TableFlatness, TipRadiusError,
    Tremor,
)
from pbdcell.simulation.realcell.signals import smooth_noise
from pbdcell.simulation.scenarios import make_scenario
from pbdcell.tracking.model import default_pointer_model

T = np.arange(0, 10, 1 / 120)  # a 10 s stroke at 120 fps


def test_smooth_noise_has_unit_variance_and_its_correlation_time():
    rng = np.random.default_rng(1)
    samples = np.array([smooth_noise(rng, np.array([0.0, 0.5, 5.0]), 0.5, modes=64) for _ in range(3000)])
    assert samples.var(axis=0) == pytest.approx([1, 1, 1], abs=0.08)
    corr = np.corrcoef(samples.T)
    assert corr[0, 1] == pytest.approx(np.exp(-0.5), abs=0.06)  # Gaussian correlation at one width
    assert abs(corr[0, 2]) < 0.08


def test_lift_off_bursts_come_at_their_rate_with_their_height_and_never_into_the_faces():
    p = LiftOff(rate_hz=0.5, mean_duration_s=0.3, mean_height_mm=1.2)
    rng = np.random.default_rng(2)
    counts, peaks = [], []
    for _ in range(400):
        out, up, count = operator.lift_off_dihedral(rng, T, p)
        assert (out >= 0).all() and (up >= 0).all()
        counts.append(count)
        if count == 1:
            peaks.append(np.hypot(out, up).max())
    assert np.mean(counts) == pytest.approx(p.rate_hz * T[-1], rel=0.05)
    # a bump peaks at its height (sampled at 120 fps, within a few per cent)
    assert np.mean(peaks) == pytest.approx(p.mean_height_mm, rel=0.1)


def test_lift_off_in_a_channel_moves_across_at_most_height_times_the_flank_slope():
    rng = np.random.default_rng(3)
    for _ in range(100):
        across, up, count = operator.lift_off_channel(rng, T, LiftOff(rate_hz=0.3), 45.0)
        if count == 1:
            assert (np.abs(across) <= up + 1e-12).all()


def test_slack_contact_opens_a_gap_as_often_as_the_lateral_force_is_negative():
    rng = np.random.default_rng(4)
    p = SlackContact(gap_mm=1.0, bias=0.8, bias_sd=0.0, trend_sd=0.0, correlation_s=0.3)
    gaps = np.concatenate([operator.slack_gap(rng, T, p)[0] for _ in range(200)])
    assert (gaps >= 0).all()
    assert np.mean(gaps > 0) == pytest.approx(norm.cdf(-0.8), abs=0.02)
    # E[max(0, -(b + u))] for u ~ N(0, 1)
    expected = norm.pdf(0.8) - 0.8 * norm.cdf(-0.8)
    assert gaps.mean() == pytest.approx(expected, rel=0.1)


def test_tremor_has_its_rms_and_its_8_to_12_hz_band():
    rng = np.random.default_rng(5)
    shake = np.concatenate([operator.tremor(rng, T, Tremor(rms_mm=0.07)) for _ in range(50)])
    assert np.sqrt((shake**2).mean(axis=0)) == pytest.approx([0.07] * 3, rel=0.08)
    one = operator.tremor(rng, T, Tremor(rms_mm=0.07))[:, 0]
    spectrum = np.abs(np.fft.rfft(one)) ** 2
    freq = np.fft.rfftfreq(len(one), 1 / 120)
    in_band = spectrum[(freq >= 7.9) & (freq <= 12.1)].sum() / spectrum.sum()
    assert in_band > 0.95


def test_hesitations_keep_the_stroke_ends_and_modulate_the_speed():
    rng = np.random.default_rng(6)
    warped = operator.hesitant_times(rng, T, T[-1], SpeedChanges(amplitude=0.4, correlation_s=0.8))
    assert warped[0] == pytest.approx(0) and warped[-1] == pytest.approx(T[-1])
    speed = np.diff(warped) / np.diff(T)
    assert (speed > 0).all()
    assert np.std(speed) / np.mean(speed) == pytest.approx(0.4, rel=0.35)
    calm = operator.hesitant_times(rng, T, T[-1], SpeedChanges(amplitude=0.0))
    assert calm == pytest.approx(T)


def test_a_chamfer_smaller_than_the_ball_never_moves_it_and_a_larger_one_lets_it_in():
    r = 3.0
    assert work.seat_offset_mm(r, 0.0) == 0.0 and work.seat_offset_mm(r, r) == 0.0
    # edge contact: the centre is r away from the edge line (0, c) where face meets chamfer
    c = 1.5 * r
    inward = -(work.seat_offset_mm(r, c) + r)
    assert np.hypot(inward, r - c) == pytest.approx(r)
    # facet contact: the centre is r away from the chamfer plane a + z = c
    c = 2.5 * r
    inward = -(work.seat_offset_mm(r, c) + r)
    assert abs(inward + r - c) / np.sqrt(2) == pytest.approx(r)
    values = [work.seat_offset_mm(r, c) for c in np.linspace(0, 3 * r, 301)]
    assert np.max(np.abs(np.diff(values))) < 0.1  # continuous


def test_face_form_and_table_flatness_have_their_rms_and_stay_put():
    along = np.linspace(0, 4000, 2000)
    p = EdgeForm(straightness_rms_mm=0.03, length_mm=100.0)
    rms = np.sqrt(np.mean([np.mean(work.face_form_mm(seed, 0, along, p) ** 2) for seed in range(40)]))
    assert rms == pytest.approx(0.03, rel=0.1)
    assert work.face_form_mm(7, 0, along, p) == pytest.approx(work.face_form_mm(7, 0, along, p))
    xy = np.random.default_rng(7).uniform(-2000, 2000, (2000, 2))
    table = np.sqrt(np.mean([np.mean(work.table_height_mm(s, xy, TableFlatness(0.05, 300.0)) ** 2) for s in range(40)]))
    assert table == pytest.approx(0.05, rel=0.1)


def test_the_systematic_field_is_anisotropic_like_the_bar_and_static():
    R = np.linalg.qr(np.random.default_rng(8).normal(size=(3, 3)))[0]
    points = np.random.default_rng(9).uniform(-3000, 3000, (3000, 3))
    p = SystematicField(lateral_rms_mm=0.1, depth_rms_mm=0.5, length_mm=400.0)
    camera = np.concatenate([mocap.systematic_error_mm(s, points, R, p) @ R for s in range(30)])
    assert np.sqrt((camera**2).mean(axis=0)) == pytest.approx([0.1, 0.1, 0.5], rel=0.1)
    near = mocap.systematic_error_mm(1, points[:1] + [[1.0, 0, 0]], R, p) - mocap.systematic_error_mm(1, points[:1], R, p)
    assert np.linalg.norm(near) < 0.01  # smooth: 1 mm away it has barely changed


def test_bar_drift_has_its_sigma_per_camera_axis():
    R = np.linalg.qr(np.random.default_rng(10).normal(size=(3, 3)))[0]
    rng = np.random.default_rng(11)
    shifts = np.array([mocap.drift_offset_mm(rng, R, BarDrift(0.05, 0.4)) @ R for _ in range(4000)])
    assert shifts.std(axis=0) == pytest.approx([0.05, 0.05, 0.4], rel=0.06)


def test_centroid_bias_is_bias_times_sine_of_the_view_angle_across_the_view():
    camera = np.zeros(3)
    markers = np.array([[[0.0, 0.0, 1000.0]]])  # seen straight along +z
    for angle in (0.0, 30.0, 60.0):
        a = np.radians(angle)
        normal = np.array([[np.sin(a), 0.0, -np.cos(a)]])  # the plate turned by `angle` from the bar
        offset = mocap.centroid_bias_mm(markers, normal, camera, CentroidBias(0.2))[0, 0]
        assert np.linalg.norm(offset) == pytest.approx(0.2 * np.sin(a), abs=1e-12)
        assert offset[2] == pytest.approx(0.0, abs=1e-12)


def test_markers_turned_away_are_lost_and_close_images_merge():
    camera = np.zeros(3)
    markers = np.array([[[0.0, 0.0, 1000.0]]] * 2).reshape(2, 1, 3)
    normals = np.array([[0.0, 0.0, -1.0], [np.sin(np.radians(80)), 0.0, -np.cos(np.radians(80))]])
    lost = mocap.turned_away(markers, normals, camera, OcclusionMerging(max_view_angle_deg=75.0))
    assert lost[:, 0].tolist() == [False, True]
    pair = np.array([[[0.0, 0.0, 1000.0], [5.0, 0.0, 1100.0]], [[0.0, 0.0, 1000.0], [40.0, 0.0, 1000.0]]])
    merged, count = mocap.merge_close_markers(pair, camera, OcclusionMerging(merge_distance_mm=11.0))
    assert count == 1
    assert np.isnan(merged[0, 1]).all() and merged[0, 0] == pytest.approx([2.5, 0.0, 1050.0])
    assert merged[1] == pytest.approx(pair[1])


def test_latency_shows_as_speed_times_delay_and_jitter_as_its_spread():
    t = np.arange(0, 5, 1 / 120)
    v = np.array([40.0, 0.0, 0.0])
    truth = np.outer(t, v)
    rng = np.random.default_rng(12)
    seen = mocap.resample_at(t, truth, mocap.exposure_times_s(rng, t, LatencyJitter(latency_s=0.01, jitter_s=0.001)))
    lag = (seen - truth)[100:-100, 0]
    assert lag.mean() == pytest.approx(-40.0 * 0.01, rel=0.05)
    assert lag.std() == pytest.approx(40.0 * 0.001, rel=0.1)


def test_the_real_pointer_differs_from_its_model_by_the_cmm_and_optical_errors():
    model = default_pointer_model()
    p = PointerModelError(cmm_sigma_mm=0.01, optical_centre_sigma_mm=0.03)
    marker_errors, radius_errors = [], []
    for seed in range(300):
        markers, tip, radius = true_pointer(model, seed, p, TipRadiusError(0.01))
        marker_errors.append(markers - model.markers_mm)
        radius_errors.append(radius - model.tip_radius_mm)
    assert np.std(marker_errors) == pytest.approx(np.hypot(0.01, 0.03), rel=0.08)
    assert np.std(radius_errors) == pytest.approx(0.01, rel=0.15)
    same = true_pointer(model, 5, None, None)
    assert same[0] == pytest.approx(model.markers_mm) and same[2] == model.tip_radius_mm


def _robot_only(**sources) -> CellProfile:
    return CellProfile("robot-test", paper().geometry, sources, seed=3)


def _square_path(speed_mm_s=50.0, dt=0.01):
    corners = np.array([[100.0, 100, 0], [300, 100, 0], [300, 300, 0], [100, 300, 0], [100, 100, 0]])
    points, t = [corners[0]], [0.0]
    for a, b in zip(corners[:-1], corners[1:]):
        n = int(np.linalg.norm(b - a) / (speed_mm_s * dt))
        for k in range(1, n + 1):
            points.append(a + (b - a) * k / n)
            t.append(t[-1] + dt)
    return np.array(t), np.array(points)


def test_robot_repeatability_meets_its_iso_9283_rp():
    from pbdcell.simulation.realcell.profile import Repeatability
    t, p = _square_path()
    profile = _robot_only(**{"robot.repeatability": Repeatability(rp_mm=0.05)})
    rng = np.random.default_rng(13)
    attained = np.array([executed_path(t, p, profile, rng)[400] for _ in range(300)])
    l = np.linalg.norm(attained - attained.mean(axis=0), axis=1)
    assert l.mean() + 3 * l.std(ddof=1) == pytest.approx(0.05, rel=0.12)


def test_three_touches_give_a_frame_error_of_the_touch_size():
    from pbdcell.simulation.realcell.profile import UserFrameTouches
    t, p = _square_path()
    origins = []
    for seed in range(200):
        profile = CellProfile("t", paper().geometry, {"robot.user_frame": UserFrameTouches(0.2)}, seed=seed)
        origins.append(executed_path(t[:1], np.zeros((1, 3)), profile, np.random.default_rng(0))[0])
    assert np.std(origins, axis=0) == pytest.approx([0.2, 0.2, 0.2], rel=0.15)


def test_a_tcp_error_cancels_at_the_teaching_heading_and_doubles_when_the_tool_turns_round():
    from pbdcell.simulation.realcell.profile import TcpError
    profile = _robot_only(**{"robot.tcp": TcpError(sigma_mm=0.3)})
    rng = np.random.default_rng(0)
    t = np.arange(0, 2, 0.01)
    forward = np.column_stack([100 + 20 * t, np.full_like(t, 100.0), np.zeros_like(t)])
    backward = forward[::-1].copy()
    assert np.abs(executed_path(t, forward, profile, rng) - forward).max() < 1e-9
    offset = work.cell_rng(3, 42).normal(0.0, 0.3, 3)
    error = (executed_path(t, backward, profile, rng) - backward)[50]
    assert error[:2] == pytest.approx(-2 * offset[:2])


def test_a_tcp_error_turns_with_the_tools_commanded_attitude_not_with_the_travel():
    """The planner's tools keep their heading along a seam: on an S curve the TCP error is one offset."""
    from pbdcell import seams
    from pbdcell.calibration.robot_session import parked_rotation
    from pbdcell.simulation.realcell.profile import TcpError
    profile = _robot_only(**{"robot.tcp": TcpError(sigma_mm=0.3)})
    path = seams.s_seam(start=(100.0, -300.0, 0.0))
    p = path.sample(0.5)
    t = np.arange(len(p)) * 0.05
    seam_tool = np.broadcast_to(parked_rotation(180.0), (len(p), 3, 3))
    held = executed_path(t, p, profile, np.random.default_rng(0), tool_rotations=seam_tool) - p
    assert np.ptp(held, axis=0).max() < 1e-9                     # one offset all along the curve
    offset = work.cell_rng(3, 42).normal(0.0, 0.3, 3)
    assert held[0, :2] == pytest.approx(-2 * offset[:2])         # turned round from the teaching attitude
    at_teaching = executed_path(t, p, profile, np.random.default_rng(0),
                                tool_rotations=np.broadcast_to(parked_rotation(0.0), (len(p), 3, 3))) - p
    assert np.abs(at_teaching).max() < 1e-9
    following = executed_path(t, p, profile, np.random.default_rng(0)) - p   # no attitudes: the travel's heading
    assert np.ptp(following[:, :2], axis=0).max() > 0.3


def test_the_controllers_trace_takes_each_moves_attitude():
    """pbdcell sim-robot's and the report's path (robot.executed): out and back with one attitude, one offset."""
    from pbdcell.robot.executed import executed_samples
    from pbdcell.simulation.realcell.profile import TcpError
    profile = _robot_only(**{"robot.tcp": TcpError(sigma_mm=0.3)})
    move = {"type": "linear", "speed_mm_s": 20.0, "blend_mm": 0.0, "process": True, "seam": "s",
            "orientation_zyz_deg": [0.0, 180.0, 0.0]}
    moves = [{**move, "to_mm": [200.0, 100.0, 0.0]}, {**move, "to_mm": [100.0, 100.0, 0.0]}]
    run = executed_samples([100.0, 100.0, 0.0], moves, dt_s=0.05, profile=profile)
    exact = executed_samples([100.0, 100.0, 0.0], moves, dt_s=0.05)
    error = run["p_mm"] - exact["p_mm"]
    assert np.ptp(error, axis=0).max() < 1e-9 and np.linalg.norm(error[0, :2]) > 0.05


def test_the_paper_cells_tcp_error_has_its_per_axis_sigma_over_many_cells():
    """The TCP calibration default: the 4-point method's typical +-0.5 mm read as 2 sigma per axis."""
    tcp = paper().on("robot.tcp")
    assert tcp.sigma_mm == 0.25
    offsets = np.array([robot.tcp_offset_mm(CellProfile("t", paper().geometry, {"robot.tcp": tcp}, seed=s))
                        for s in range(3000)])
    assert offsets.std(axis=0, ddof=1) == pytest.approx([0.25] * 3, rel=0.05)
    assert np.abs(offsets.mean(axis=0)).max() < 0.02
    # turned round from the teaching heading the error is twice the offset's horizontal part
    t_s = np.arange(0, 2, 0.01)
    backward = np.column_stack([140 - 20 * t_s, np.full_like(t_s, 100.0), np.zeros_like(t_s)])
    cell = _robot_only(**{"robot.tcp": tcp})
    error = (executed_path(t_s, backward, cell, np.random.default_rng(0)) - backward)[50, :2]
    assert np.linalg.norm(error) == pytest.approx(2 * np.linalg.norm(robot.tcp_offset_mm(cell)[:2]))


def test_absolute_accuracy_comes_from_joint_offsets_with_its_rms_over_the_work_area():
    from pbdcell.robot.joint_motion import CellKinematics
    from pbdcell.robot.safety import Limits

    p = AbsoluteAccuracy(rms_mm=0.5)
    points = np.random.default_rng(14).uniform([0.0, -500.0, -80.0], [600.0, 400.0, 100.0], (400, 3))
    errors = [robot.accuracy_error_mm(s, points, p) for s in range(3)]
    for e in errors:  # each cell: its RMS per axis (over the axes) is the parameter, the field smooth
        assert np.sqrt((e**2).mean()) == pytest.approx(0.5, rel=0.1)
    # the error is the real arm's forward kinematics (joint zeros off) minus the nominal one
    limits = Limits()
    cell = CellKinematics(limits.user_frame_in_base, limits.tool_in_flange, limits.joint_limits)
    offsets = robot.joint_offsets_rad(0, 0.5)
    assert 1e-5 < np.abs(offsets).max() < np.radians(0.2)  # hundredths of a degree, as uncalibrated arms
    for point, error in zip(points[:5], errors[0][:5]):
        q = cell.joints_for(point, robot.TOOL_DOWN_ZYZ_DEG)
        real = (cell.user_from_base @ robot._forward(q, offsets) @ cell.tool_in_flange)[:3, 3]
        assert error == pytest.approx(real - point, abs=0.02)  # the 100 mm grid interpolates it
    # taught on the cuboid's vertices the frame absorbs most of it: the arm's error varies on the arm's
    # scale, so at the plate, 300 mm away, a fraction of the absolute error remains (mean over cells)
    t, plate = np.array([0.0, 0.5]), np.array([[200.0, -300.0, -57.0]] * 2)
    remaining, absolute = [], []
    for seed in range(8):
        arm = CellProfile("arm", paper().geometry, {"robot.accuracy": p}, seed=seed)
        remaining.append(np.linalg.norm((executed_path(t, plate, arm, np.random.default_rng(0)) - plate)[0]))
        absolute.append(np.linalg.norm(robot.accuracy_error_mm(seed, plate[:1], p)))
    assert np.mean(remaining) < 0.3 * np.mean(absolute)
    assert np.mean(absolute) == pytest.approx(0.5 * np.sqrt(3) * 0.92, rel=0.35)  # a 3-D error of RMS 0.5 per axis


def test_the_servo_lag_cuts_corners_more_when_it_is_slower_and_the_pen_drags_behind():
    from pbdcell.simulation.realcell.profile import CornerDeviation, PenCompliance
    t, p = _square_path()
    corner = np.array([300.0, 100, 0])
    gaps = []
    for tau in (0.01, 0.04):
        run = executed_path(t, p, _robot_only(**{"robot.corner": CornerDeviation(tau)}), np.random.default_rng(0))
        gaps.append(np.linalg.norm(run - corner, axis=1).min())
    assert 0 < gaps[0] < gaps[1]
    pen = executed_path(t, p, _robot_only(**{"robot.pen": PenCompliance(drag_mm=0.2, line_noise_mm=0.0)}),
                        np.random.default_rng(0))
    assert (pen - p)[100] == pytest.approx([-0.2, 0.0, 0.0])  # on the first side, moving +X


def test_the_scanner_distortion_has_its_rms_per_axis_is_static_and_smooth():
    p = ScannerDistortion(rms_mm=0.08, length_mm=80.0)
    glass = np.random.default_rng(12).uniform(-1500, 1500, (2000, 2))
    errors = np.concatenate([scan.distortion_mm(s, glass, p) for s in range(40)])
    assert np.sqrt((errors**2).mean(axis=0)) == pytest.approx([0.08, 0.08], rel=0.1)
    assert scan.distortion_mm(3, glass, p) == pytest.approx(scan.distortion_mm(3, glass, p))  # the same scanner
    step = scan.distortion_mm(3, glass[:1] + [[1.0, 0.0]], p) - scan.distortion_mm(3, glass[:1], p)
    assert np.linalg.norm(step) < 0.01  # smooth: 1 mm away it has barely changed


def test_a_scan_moves_a_trace_by_the_distortion_where_the_sheet_lies_and_only_in_the_plane():
    p = ScannerDistortion(rms_mm=0.08, length_mm=100.0, placement_deg=2.0, placement_mm=10.0)
    trace = np.column_stack([np.linspace(-100, 100, 500), 30 * np.sin(np.linspace(0, 6, 500)), np.zeros(500)])
    rng = np.random.default_rng(13)
    moved = [scan.scanned_trace_mm(trace, s, rng, p) - trace for s in range(200)]
    assert all((m[:, 2] == 0).all() for m in moved)
    rms = np.sqrt(np.mean([(m[:, :2] ** 2).mean(axis=0) for m in moved], axis=0))
    assert rms == pytest.approx([0.08, 0.08], rel=0.1)
    # one scanner, two placements: different errors on the same sheet
    a = scan.scanned_trace_mm(trace, 5, np.random.default_rng(1), p)
    b = scan.scanned_trace_mm(trace, 5, np.random.default_rng(2), p)
    assert np.abs(a - b).max() > 1e-3
    angles = [np.degrees(scan.placement(rng, p)[0]) for _ in range(500)]
    assert max(np.abs(angles)) <= 2.0 and np.std(angles) == pytest.approx(2.0 / np.sqrt(3), rel=0.1)
    assert np.array_equal(scan.scanned(trace, paper().without("scan"), 7), trace)  # off: untouched


def test_the_ideal_profile_leaves_a_scenario_as_it_was():
    plain = make_scenario("calibration", 5)
    ideal_one = cell_scenario("calibration", 5, ideal())
    assert np.array_equal(np.isnan(plain.pointer_markers_mm), np.isnan(ideal_one.pointer_markers_mm))
    assert np.nanmax(np.abs(plain.pointer_markers_mm - ideal_one.pointer_markers_mm)) == 0.0


def test_on_the_paper_cell_the_ball_never_enters_the_cuboid_or_the_table():
    profile = paper().only("operator")
    scenario = cell_scenario("calibration", 6, profile)
    r, h = scenario.model.tip_radius_mm, scenario.world.cuboid_height_mm
    x_line = scenario.tip_user_mm[scenario.phase == "x_line"]
    y_line = scenario.tip_user_mm[scenario.phase == "y_line"]
    assert (x_line[:, 1] <= -r + 1e-9).all() and (y_line[:, 0] <= -r + 1e-9).all()
    assert (x_line[:, 2] >= -h + r - 1e-9).all() and (y_line[:, 2] >= -h + r - 1e-9).all()
    assert scenario.world.cuboid_mm[:2] == (400.0, 400.0)


def test_profiles_switch_sources_by_name_or_group():
    p = paper()
    assert set(p.only("robot").sources) == {n for n in p.sources if n.startswith("robot.")}
    assert set(p.only("scan").sources) == {"scan.scanner"}
    assert "operator.slack" not in p.without("operator.slack").sources
    assert cell_profile("ideal").name == "ideal"
    with pytest.raises(CellProfileError):
        cell_profile("perfect")
    with pytest.raises(CellProfileError):
        CellProfile("x", sources={"operator.nerves": None})
