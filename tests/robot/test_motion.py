import numpy as np
import pytest

from pbdcell.robot import motion
from pbdcell.robot.motion import MotionError
from robot_plans import s_seam_path, s_seam_plan, transfer


def test_s_seam_samples_lie_on_the_seam_at_the_commanded_speed():
    plan = s_seam_plan()
    start = [0.0, 0.0, 300.0]
    path = motion.segments(start, plan["moves"])
    samples = motion.sample(path, dt_s=0.01)
    on = samples["process"]
    assert s_seam_path().distance_to(samples["p_mm"][on]).max() < 1e-9
    # Speed: 20 mm/s on the seam, so steps of at most 0.2 mm there.
    seam_steps = np.linalg.norm(np.diff(samples["p_mm"][on], axis=0), axis=1)
    assert seam_steps.max() <= 20.0 * 0.01 + 1e-9
    seam_time = samples["t_s"][on][-1] - samples["t_s"][on][0]
    assert seam_time == pytest.approx(s_seam_path().length / 20.0, rel=1e-3)


def test_duration_is_length_over_speed():
    moves = [transfer([100.0, 0.0, 0.0], speed=50.0), transfer([100.0, 100.0, 0.0], speed=25.0)]
    assert motion.duration_s(motion.segments([0.0, 0.0, 0.0], moves)) == pytest.approx(2.0 + 4.0)


def test_blend_rounds_a_corner_within_the_blend_distance():
    moves = [transfer([100.0, 0.0, 0.0], blend=5.0), transfer([100.0, 100.0, 0.0])]
    path = motion.segments([0.0, 0.0, 0.0], moves)
    assert len(path) == 3 and isinstance(path[1].element, motion.Bezier)
    points = motion.sample(path, dt_s=0.001)["p_mm"]
    corner = np.array([100.0, 0.0, 0.0])
    nearest = np.linalg.norm(points - corner, axis=1).min()
    # A quadratic Bezier with legs of 5 mm at a right angle passes 5/(2*sqrt(2)) mm from the corner.
    assert nearest == pytest.approx(5.0 / (2 * np.sqrt(2)), abs=0.01)
    assert np.all(points[:, 0] <= 100.0 + 1e-9)


def test_no_blend_where_the_torch_switches_or_the_join_is_tangent():
    switching = [transfer([100.0, 0.0, 0.0], blend=5.0),
                 {**transfer([100.0, 100.0, 0.0]), "process": True, "seam": "A"}]
    assert len(motion.segments([0.0, 0.0, 0.0], switching)) == 2
    tangent = s_seam_plan(blend=1.0)["moves"]
    assert not any(isinstance(s.element, motion.Bezier) for s in motion.segments([0.0, 0.0, 300.0], tangent))


def test_degenerate_moves_are_refused():
    with pytest.raises(MotionError, match="move 0"):
        motion.segments([0.0, 0.0, 0.0], [transfer([0.0, 0.0, 0.0])])
    with pytest.raises(MotionError, match="speed"):
        motion.segments([0.0, 0.0, 0.0], [transfer([1.0, 0.0, 0.0], speed=0.0)])
    with pytest.raises(MotionError, match="time step"):
        motion.sample([], dt_s=0.0)
