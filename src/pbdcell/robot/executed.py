"""Where the pen really goes when the controller runs a path: the one code path for the
simulated controller's pen trace (`pbdcell sim-robot`) and the qualification's robot figures.

`executed_samples` samples the interpolated path (`motion`) and, when the cell profile has
robot error sources (`pbdcell.simulation.realcell`: repeatability, absolute accuracy, taught
user frame, TCP calibration, corner lag, pen compliance), moves every sample where the real
arm and pen put it. Without a profile (or on `ideal`) the samples are the exact path.
Pure: the run's seed and the profile's seed decide everything.
"""
from __future__ import annotations

import numpy as np

from pbdcell.robot import motion

RUN_STREAM = 4242  # the per-run random stream of the robot's errors: default_rng([run_seed, RUN_STREAM])


def has_robot_errors(profile) -> bool:
    return profile is not None and bool(profile.only("robot").sources)


def executed_samples(start_mm, moves: list[dict], elements: list | None = None, *, dt_s: float = 0.01,
                     t0_s: float = 0.0, profile=None, run_seed: int = 0,
                     tcp_correction_mm=(0.0, 0.0, 0.0)) -> dict:
    """`motion.sample` of the run's path (t_s, p_mm, process, move_index), with p_mm the real
    pen's position (true user frame, mm) when `profile` has robot errors.

    run_seed: one program run's seed (repeatability, pen line noise); tcp_correction_mm: a
    correction of the controller's tool definition (tool frame), as a TCP check measures it."""
    samples = motion.sample(motion.segments(start_mm, moves, elements), dt_s, t0_s)
    if has_robot_errors(profile) and len(samples["t_s"]):
        from pbdcell.simulation.realcell import executed_path  # the simulation's model of the arm

        attitudes = tool_attitudes(moves)
        samples["p_mm"] = executed_path(samples["t_s"], samples["p_mm"], profile,
                                        np.random.default_rng([int(run_seed), RUN_STREAM]),
                                        tcp_correction_mm=tcp_correction_mm,
                                        tool_rotations=None if attitudes is None else attitudes[samples["move_index"]])
    return samples


def tool_attitudes(moves: list[dict]) -> np.ndarray | None:
    """(moves, 3, 3) R_user_from_tool at each move's end, as commanded (the controller's ZYZ, or a
    format-3 plan's quaternion); None when a move has neither. Each move's samples take its end's
    attitude: the planner's tools keep their heading, so a move turns the tool by its tilt at most."""
    from pbdcell.planning.orientation import matrix_from_zyz
    from pbdcell.planning.plan_schema_v3 import QUAT
    from scipy.spatial.transform import Rotation

    out = []
    for move in moves:
        if move.get("orientation_zyz_deg") is not None:
            out.append(matrix_from_zyz(move["orientation_zyz_deg"]))
        elif move.get(QUAT) is not None:
            out.append(Rotation.from_quat(move[QUAT]).as_matrix())
        else:
            return None
    return np.array(out) if out else None
