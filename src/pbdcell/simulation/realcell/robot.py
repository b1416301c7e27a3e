"""The real robot's errors on an executed tool path, as a pure function of the commanded path.

The simulated controller (`pbdcell sim-robot`) moves exactly; a real NS-16 with a felt pen
does not. `executed_path` takes the path the controller interpolates (user frame, mm, with
its time stamps) and returns where the pen tip really goes, in the true user frame of the
cuboid, from: the user frame taught by three touches, the arm's absolute accuracy, its
repeatability, the TCP calibration error turning with the tool, the servo lag and the pen's
drag. Static errors come from the cell's seed, per-run ones from `rng`.

The simulated controller and the qualification both call it through `pbdcell.robot.executed`
(`pbdcell sim-robot --cell-profile paper`: its pen trace carries these errors).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.interpolate import NearestNDInterpolator, RegularGridInterpolator

from pbdcell.robot import kinematics
from pbdcell.robot.joint_motion import CellKinematics
from pbdcell.robot.kinematics import KinematicsError
from pbdcell.robot.safety import Limits

from .profile import AbsoluteAccuracy, CellProfile
from .signals import smooth_noise
from .work import cell_rng


TOOL_DOWN_ZYZ_DEG = (0.0, 180.0, 0.0)  # the tool's attitude for the arm's error (the TCP source turns it)
WORK_AREA_USER_MM = np.array([[x, y, z] for x in (0.0, 200.0, 400.0, 600.0) for y in (-500.0, -200.0, 100.0, 400.0)
                              for z in (-80.0, 100.0)])  # the cuboid, the plate and the parked poses
# The error varies on the arm's scale (a joint offset moves the tool by offset x lever, the lever
# about a metre): a 100 mm grid over the work area, interpolated, is exact to micrometres.
GRID_USER_MM = (np.arange(-100.0, 701.0, 100.0), np.arange(-600.0, 501.0, 100.0), np.arange(-100.0, 201.0, 100.0))


def _forward(joints_deg: np.ndarray, offsets_rad: np.ndarray) -> np.ndarray:
    """The flange pose of the arm whose joint zeros are off by `offsets_rad` (Comau joint values)."""
    pose = np.eye(4)
    theta = kinematics._theta_dh(joints_deg) + offsets_rad
    for (alpha, a, d, _), angle in zip(kinematics.DH_ROWS, theta):
        pose = pose @ kinematics._dh_transform(alpha, a, d, angle)
    return pose


def _raw_errors_mm(points_user_mm: np.ndarray, offsets_rad: np.ndarray) -> np.ndarray:
    """The error at each point (NaN where the arm cannot reach it)."""
    limits = Limits()
    cell = CellKinematics(limits.user_frame_in_base, limits.tool_in_flange, limits.joint_limits)
    out = np.full((len(points_user_mm), 3), np.nan)
    for i, p in enumerate(points_user_mm):
        try:
            q = cell.joints_for(p, TOOL_DOWN_ZYZ_DEG)
        except KinematicsError:
            continue
        real = cell.user_from_base @ _forward(q, offsets_rad) @ cell.tool_in_flange
        out[i] = real[:3, 3] - p
    return out


def joint_offsets_rad(seed: int, rms_mm: float) -> np.ndarray:
    """The cell's joint zero offsets, scaled so the error over the work area is `rms_mm` per axis."""
    unit = cell_rng(seed, 41).normal(0.0, 1e-3, 6)  # rescaled below
    errors = _raw_errors_mm(WORK_AREA_USER_MM, unit)
    return unit * rms_mm / max(float(np.sqrt(np.nanmean(errors**2))), 1e-12)


@lru_cache(maxsize=32)
def _error_grid(seed: int, rms_mm: float) -> RegularGridInterpolator:
    grid = np.stack(np.meshgrid(*GRID_USER_MM, indexing="ij"), axis=-1)
    nodes = grid.reshape(-1, 3)
    errors = _raw_errors_mm(nodes, joint_offsets_rad(seed, rms_mm))
    reached = np.isfinite(errors[:, 0])
    # beyond the reach the nearest reachable node's error (no move goes there: the safety check refuses it)
    errors[~reached] = NearestNDInterpolator(nodes[reached], errors[reached])(nodes[~reached])
    return RegularGridInterpolator(GRID_USER_MM, errors.reshape(*grid.shape), bounds_error=False, fill_value=None)


def accuracy_error_mm(seed: int, points_mm: np.ndarray, p: AbsoluteAccuracy) -> np.ndarray:
    """The arm's position error at the user-frame points `points_mm` (n, 3), from the cell's joint
    zero offsets (interpolated on a 100 mm grid of the work area)."""
    points = np.atleast_2d(np.asarray(points_mm, dtype=float))
    return _error_grid(int(seed), float(p.rms_mm))(points)


def heading_rotations(p_mm: np.ndarray) -> np.ndarray:
    """(n, 3, 3) tool rotations about user Z following the path's direction of travel (the
    planner's torch follows the seam); the heading is held where the tool stands still."""
    p = np.asarray(p_mm, dtype=float)
    d = np.gradient(p[:, :2], axis=0) if len(p) > 1 else np.zeros((len(p), 2))
    moving = np.linalg.norm(d, axis=1) > 1e-9
    heading = np.zeros(len(p))
    if moving.any():
        raw = np.arctan2(d[:, 1], d[:, 0])
        index = np.maximum.accumulate(np.where(moving, np.arange(len(p)), 0))
        heading = np.unwrap(raw[index])
        first = int(np.argmax(moving))
        heading[:first] = heading[first]
    c, s = np.cos(heading), np.sin(heading)
    R = np.zeros((len(p), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def taught_frame(believed_vertices_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, origin) of the user frame the controller builds from the three touched vertices
    Orig, Xpos, XYpos (as the controller believes it touched them)."""
    orig, xpos, xypos = np.asarray(believed_vertices_mm, dtype=float)
    x = (xpos - orig) / np.linalg.norm(xpos - orig)
    y = (xypos - orig) - ((xypos - orig) @ x) * x
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)]), orig


def lagged(t_s: np.ndarray, p_mm: np.ndarray, tau_s: float) -> np.ndarray:
    """The path through a critically damped second-order lag of time constant `tau_s`."""
    t, out = np.asarray(t_s, dtype=float), np.array(p_mm, dtype=float, copy=True)
    for _ in range(2):
        state = out[0].copy()
        for k in range(1, len(out)):
            alpha = 1.0 - np.exp(-(t[k] - t[k - 1]) / (tau_s / 2))
            state = state + alpha * (out[k] - state)
            out[k] = state
    return out


def tcp_offset_mm(profile: CellProfile) -> np.ndarray:
    """The TCP calibration error of the cell's tool (tool frame, mm): zero when the source is off."""
    tcp = profile.on("robot.tcp")
    return cell_rng(profile.seed, 42).normal(0.0, tcp.sigma_mm, 3) if tcp else np.zeros(3)


# The TCP error is drawn in the user frame of the tool at its reference attitude: pointing down,
# its x along user +X (Comau ZYZ 0, 180, 180). At another attitude R_user_from_tool it is turned by
# R_user_from_tool @ TOOL_REFERENCE.T (about user Z by h for the tool down at heading h).
TOOL_REFERENCE = np.diag([1.0, -1.0, -1.0])


def executed_path(t_s: np.ndarray, p_user_mm: np.ndarray, profile: CellProfile, rng: np.random.Generator,
                  cuboid_mm: tuple[float, float, float] | None = None,
                  tcp_correction_mm=(0.0, 0.0, 0.0), heading_rad: float | None = None,
                  tool_rotations=None) -> np.ndarray:
    """Where the pen tip really goes (true user frame, mm) when the controller runs the commanded
    path `p_user_mm` (n, 3) at times `t_s` (n,) in its taught user frame.

    tcp_correction_mm: a correction of the controller's tool definition (tool frame), as a TCP
    check measures it; heading_rad: hold the tool down at this heading (the robot parked at a
    measuring pose); tool_rotations (n, 3, 3): the tool's attitude R_user_from_tool at each sample,
    as the program commands it (the TCP error turns with it). With neither, the tool's heading
    follows the path's direction of travel (a path given without attitudes)."""
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(p_user_mm, dtype=float)
    seed = profile.seed
    lx, ly, _ = cuboid_mm or profile.geometry.cuboid_mm
    vertices = np.array([[0.0, 0.0, 0.0], [lx, 0.0, 0.0], [lx, ly, 0.0]])
    accuracy = profile.on("robot.accuracy")
    touches, repeat = profile.on("robot.user_frame"), profile.on("robot.repeatability")
    corner, pen = profile.on("robot.corner"), profile.on("robot.pen")

    def arm_error(points):
        return accuracy_error_mm(seed, points, accuracy) if accuracy else np.zeros_like(points)

    tcp_offset = tcp_offset_mm(profile) - np.asarray(tcp_correction_mm, dtype=float)
    # Teaching: the pen tip really touches each vertex (within the operator's eye); the
    # controller records where it believes the TCP is.
    actual_touch = vertices + (cell_rng(seed, 43).normal(0.0, touches.touch_sigma_mm, (3, 3)) if touches else 0.0)
    believed = actual_touch - arm_error(actual_touch) - tcp_offset  # tool held in its reference heading
    R_taught, o_taught = taught_frame(believed)
    target = p @ R_taught.T + o_taught  # where the controller sends the TCP
    if tool_rotations is not None:
        turns = np.asarray(tool_rotations, dtype=float) @ TOOL_REFERENCE.T
    elif heading_rad is None:
        turns = heading_rotations(p)
    else:
        turns = heading_rotations(np.array([[0.0, 0.0, 0.0], [np.cos(heading_rad), np.sin(heading_rad), 0.0]]))[:1]
        turns = np.broadcast_to(turns, (len(p), 3, 3))
    actual = target + arm_error(target) + turns @ tcp_offset
    if repeat:
        sigma = repeat.rp_mm / 3.6  # RP = mean + 3 S of the distance = 3.6 sigma for a 3-D Gaussian
        actual = actual + sigma * np.column_stack([smooth_noise(rng, t, 0.5) for _ in range(3)])
    if corner:
        actual = lagged(t, actual, corner.tau_s)
    if pen:
        velocity = np.gradient(actual, t, axis=0) if len(t) > 1 else np.zeros_like(actual)
        speed = np.linalg.norm(velocity, axis=1, keepdims=True)
        drag = np.where(speed > 1e-6, velocity / np.maximum(speed, 1e-9), 0.0)
        actual = actual - pen.drag_mm * drag
        actual[:, :2] += rng.normal(0.0, pen.line_noise_mm, (len(t), 2))
    return actual
