"""Comau Smart NS-16 (NS 16-1.65): forward and inverse kinematics, joint limits, reach.

The model is the modified (Craig) DH table of /work/shared/reference/pdl2.md section 4
(model 1), with Comau's axis signs: theta_dh = sign * q + offset. Lengths in mm,
joint values in degrees (Comau convention), poses as 4x4 homogeneous matrices in the
robot base frame. Nothing here knows about plans; `safety` and the simulator use it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from pbdcell.errors import PbdError

# Rows [alpha_{i-1} (rad), a_{i-1} (mm), d_i (mm), theta offset (rad)].
DH_ROWS = np.array([
    [0.0, 0.0, 600.0, 0.0],
    [-np.pi / 2, 300.0, 0.0, -np.pi / 2],
    [0.0, 700.0, 0.0, -np.pi / 2],
    [-np.pi / 2, 185.0, 624.0, 0.0],
    [np.pi / 2, 0.0, 0.0, 0.0],
    [-np.pi / 2, 0.0, 120.0, np.pi],
])
AXIS_SIGNS = np.array([-1.0, 1.0, -1.0, -1.0, 1.0, -1.0])
JOINT_MIN_DEG = np.array([-180.0, -60.0, -170.0, -720.0, -120.0, -720.0])
JOINT_MAX_DEG = np.array([180.0, 155.0, 110.0, 720.0, 120.0, 720.0])

SHOULDER_HEIGHT_MM = 600.0
SHOULDER_OFFSET_MM = 300.0
UPPER_ARM_MM = 700.0
FOREARM_OFFSET_MM = 185.0
FOREARM_MM = 624.0
WRIST_TO_FLANGE_MM = 120.0   # 135 mm in the URDF model; unresolved (pdl2.md section 5)
FOREARM_EFFECTIVE_MM = float(np.hypot(FOREARM_OFFSET_MM, FOREARM_MM))
# Largest distance of the wrist centre from the shoulder axis: the published 1650 mm reach.
WRIST_REACH_MM = UPPER_ARM_MM + FOREARM_EFFECTIVE_MM


class KinematicsError(PbdError):
    """A pose or joint vector the NS-16 model cannot take."""


@dataclass(frozen=True)
class JointLimits:
    """Per-axis joint ranges in degrees (Comau sign convention)."""

    min_deg: tuple[float, ...] = tuple(JOINT_MIN_DEG)
    max_deg: tuple[float, ...] = tuple(JOINT_MAX_DEG)

    def violations(self, joints_deg) -> list[str]:
        """One message per axis outside its range; empty when all are within."""
        out = []
        for axis, (value, low, high) in enumerate(zip(joints_deg, self.min_deg, self.max_deg), start=1):
            if not low <= value <= high:
                out.append(f"axis {axis} at {value:.2f} deg is outside [{low:g}, {high:g}] deg")
        return out


def _dh_transform(alpha: float, a: float, d: float, theta: float) -> np.ndarray:
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0.0, a],
                     [st * ca, ct * ca, -sa, -sa * d],
                     [st * sa, ct * sa, ca, ca * d],
                     [0.0, 0.0, 0.0, 1.0]])


def _theta_dh(joints_deg) -> np.ndarray:
    return AXIS_SIGNS * np.radians(np.asarray(joints_deg, dtype=float)) + DH_ROWS[:, 3]


def forward(joints_deg) -> np.ndarray:
    """Flange pose (4x4, mm) in the robot base for Comau joint values (deg)."""
    joints = np.asarray(joints_deg, dtype=float)
    if joints.shape != (6,) or not np.all(np.isfinite(joints)):
        raise KinematicsError(f"need six finite joint values in degrees, got {joints_deg!r}")
    pose = np.eye(4)
    for (alpha, a, d, _), theta in zip(DH_ROWS, _theta_dh(joints)):
        pose = pose @ _dh_transform(alpha, a, d, theta)
    return pose


def wrist_centre(flange_pose: np.ndarray) -> np.ndarray:
    """Wrist centre (mm): the flange origin moved back along the flange z axis."""
    return flange_pose[:3, 3] - WRIST_TO_FLANGE_MM * flange_pose[:3, 2]


def wrist_distance_from_shoulder(wrist_mm) -> float:
    """Distance (mm) of the wrist centre from the axis-2 centre turned towards it (front reach)."""
    wx, wy, wz = (float(v) for v in wrist_mm)
    return float(np.hypot(np.hypot(wx, wy) - SHOULDER_OFFSET_MM, wz - SHOULDER_HEIGHT_MM))


def _wrap_deg(angle_deg: np.ndarray) -> np.ndarray:
    return (np.asarray(angle_deg) + 180.0) % 360.0 - 180.0


def _arm_solutions(wrist_mm: np.ndarray) -> list[np.ndarray]:
    """DH theta1..3 (rad) placing the wrist centre at `wrist_mm`: up to four."""
    wx, wy, wz = wrist_mm
    azimuth = np.arctan2(wy, wx)
    radial = np.hypot(wx, wy)
    height = wz - SHOULDER_HEIGHT_MM
    forearm = complex(FOREARM_OFFSET_MM, FOREARM_MM)
    gamma = np.angle(forearm)
    solutions = []
    # Front (arm towards the wrist) and back (over the top) solutions of axis 1.
    for theta1, reach in ((azimuth, radial - SHOULDER_OFFSET_MM), (azimuth + np.pi, -radial - SHOULDER_OFFSET_MM)):
        # In frame 2 the arm plane has its vertical axis flipped: P = (reach, -height).
        target = complex(reach, -height)
        cos_elbow = (abs(target) ** 2 - UPPER_ARM_MM ** 2 - abs(forearm) ** 2) / (2 * UPPER_ARM_MM * abs(forearm))
        if abs(cos_elbow) > 1.0 + 1e-12:
            continue
        elbow = np.arccos(np.clip(cos_elbow, -1.0, 1.0))
        for theta3 in (elbow - gamma, -elbow - gamma):
            link = UPPER_ARM_MM + np.exp(1j * theta3) * forearm
            theta2 = np.angle(target) - np.angle(link)
            solutions.append(np.array([theta1, theta2, theta3]))
    return solutions


def inverse(flange_pose: np.ndarray) -> list[np.ndarray]:
    """All joint solutions (deg, Comau convention, axes wrapped to (-180, 180]) for a flange pose.

    Up to eight (front/back, elbow up/down, wrist flip); empty when the pose is out of
    reach. Joint limits are not applied here: see `JointLimits` and `reachable`.
    """
    pose = np.asarray(flange_pose, dtype=float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise KinematicsError("a flange pose must be a finite 4x4 matrix")
    solutions = []
    for theta123 in _arm_solutions(wrist_centre(pose)):
        partial = np.eye(4)
        for (alpha, a, d, _), theta in zip(DH_ROWS[:3], theta123):
            partial = partial @ _dh_transform(alpha, a, d, theta)
        partial = partial @ _dh_transform(DH_ROWS[3, 0], DH_ROWS[3, 1], DH_ROWS[3, 2], 0.0)
        # The remaining rotation is Rz(t4) Ry(-t5) Rz(t6): a ZYZ decomposition.
        wrist_rotation = partial[:3, :3].T @ pose[:3, :3]
        a, b, c = Rotation.from_matrix(wrist_rotation).as_euler("ZYZ")
        for theta456 in ((a, -b, c), (a + np.pi, b, c + np.pi)):
            theta = np.concatenate([theta123, theta456])
            joints = np.degrees((theta - DH_ROWS[:, 3]) / AXIS_SIGNS)
            solutions.append(_wrap_deg(joints))
    return solutions


def solutions_within(flange_pose: np.ndarray, limits: JointLimits = JointLimits()) -> list[np.ndarray]:
    """The inverse solutions that respect the joint limits."""
    return [q for q in inverse(flange_pose) if not limits.violations(q)]


def _unwrapped_towards(joints: np.ndarray, previous: np.ndarray, limits: JointLimits) -> np.ndarray:
    """Axes 4 and 6 (multi-turn) moved by whole turns towards `previous`, staying within limits."""
    out = joints.copy()
    for axis in (3, 5):
        turned = out[axis] + 360.0 * np.round((previous[axis] - out[axis]) / 360.0)
        if limits.min_deg[axis] <= turned <= limits.max_deg[axis]:
            out[axis] = turned
    return out


def nearest_solution(flange_pose: np.ndarray, previous_deg, limits: JointLimits = JointLimits()) -> np.ndarray:
    """The solution within limits closest (max axis change) to `previous_deg`.

    Axes 4 and 6 turn more than once (+-720 deg), so each solution is first taken the
    number of whole turns that brings it nearest the previous joints.
    """
    previous = np.asarray(previous_deg, dtype=float)
    candidates = [_unwrapped_towards(q, previous, limits) for q in inverse(flange_pose)]
    candidates = [q for q in candidates if not limits.violations(q)]
    if not candidates:
        raise KinematicsError("pose is outside the NS-16 reach or joint limits")
    return min(candidates, key=lambda q: float(np.max(np.abs(q - previous))))
