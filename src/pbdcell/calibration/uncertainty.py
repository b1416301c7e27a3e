"""From the corner fit's covariance to what a user needs: origin, axes, error 1 m away.

The fit estimates where the *ball-centre* lines meet; the user-frame origin (the cuboid's
top vertex) is that point minus the ball/cuboid offset, so rotation errors reach the origin
through the offset's lever arm.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .corner_model import FREE


def ball_corner_user(edge_angle_rad: float, tip_radius_mm: float, cuboid_height_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Where the two ball-centre lines meet, in user coordinates, and its derivative by the edge angle.

    The ball runs outside the cuboid along the table: (t, -r, -h + r) on the X line and r
    outwards of the Y edge on the Y line; for a square cuboid the lines meet at (-r, -r, -h + r).
    """
    r, h, a = tip_radius_mm, cuboid_height_mm, edge_angle_rad
    half = a / 2.0
    corner = np.array([-r / np.tan(half), -r, -h + r])
    d_corner = np.array([r / (2.0 * np.sin(half) ** 2), 0.0, 0.0])
    return corner, d_corner


def _cross_matrix(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def point_jacobian(p_user_mm: np.ndarray, ball_corner: np.ndarray, d_ball_corner: np.ndarray, model: str) -> np.ndarray:
    """d(position error of user point p, user coordinates) / d(corner-fit parameters).

    p_mocap = corner - R ball_corner + R p; with R <- R exp([th]x) the error is
    dc + th x (p - ball_corner) - d(ball_corner)/da * da.
    """
    lever = np.asarray(p_user_mm, float) - ball_corner
    blocks = [np.eye(3), -_cross_matrix(lever)]
    if model == FREE:
        blocks.append(-d_ball_corner[:, None])
    return np.hstack(blocks)


@dataclass(frozen=True)
class FrameUncertainty:
    """Predicted (1-sigma) uncertainty of a fitted user frame, from the fit's own residuals."""

    origin_covariance_mocap_mm2: np.ndarray  # 3x3
    origin_sigma_user_mm: np.ndarray  # along user X, Y, Z
    rotation_sigma_deg: np.ndarray  # small rotations about user X, Y, Z
    axis_angle_sigma_deg: np.ndarray  # RMS angle of the X, Y, Z axes
    transverse_at_1m_mm: np.ndarray  # RMS error across the axis at 1 m along user X and along user Y
    edge_angle_sigma_deg: float
    noise_sigma_mm: np.ndarray  # per-axis noise of the X line and the Y line

    def __post_init__(self):
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    def to_json(self) -> dict:
        return {
            "origin_covariance_mocap_mm2": self.origin_covariance_mocap_mm2.tolist(),
            "origin_sigma_user_mm": self.origin_sigma_user_mm.tolist(),
            "rotation_sigma_deg": self.rotation_sigma_deg.tolist(),
            "axis_angle_sigma_deg": dict(zip("xyz", self.axis_angle_sigma_deg.tolist())),
            "transverse_at_1m_mm": dict(zip("xy", self.transverse_at_1m_mm.tolist())),
            "edge_angle_sigma_deg": self.edge_angle_sigma_deg,
            "noise_sigma_mm": dict(zip("xy", self.noise_sigma_mm.tolist())),
        }


def frame_uncertainty(
    covariance: np.ndarray,
    *,
    R_mocap_from_user: np.ndarray,
    edge_angle_rad: float,
    edge_angle_sigma_rad: float,
    tip_radius_mm: float,
    cuboid_height_mm: float,
    model: str,
    noise_sigma_mm: tuple[float, float],
) -> FrameUncertainty:
    ball_corner, d_ball_corner = ball_corner_user(edge_angle_rad, tip_radius_mm, cuboid_height_mm)

    def point_covariance(p_user):
        g = point_jacobian(p_user, ball_corner, d_ball_corner, model)
        return g @ covariance @ g.T

    origin_cov_user = point_covariance(np.zeros(3))
    rotation_var = np.diag(covariance)[3:6]
    axis_var = np.array([rotation_var[1] + rotation_var[2], rotation_var[0] + rotation_var[2], rotation_var[0] + rotation_var[1]])
    at_1m_x = point_covariance([1000.0, 0.0, 0.0])
    at_1m_y = point_covariance([0.0, 1000.0, 0.0])
    transverse = np.sqrt([at_1m_x[1, 1] + at_1m_x[2, 2], at_1m_y[0, 0] + at_1m_y[2, 2]])
    return FrameUncertainty(
        origin_covariance_mocap_mm2=R_mocap_from_user @ origin_cov_user @ R_mocap_from_user.T,
        origin_sigma_user_mm=np.sqrt(np.diag(origin_cov_user)),
        rotation_sigma_deg=np.degrees(np.sqrt(rotation_var)),
        axis_angle_sigma_deg=np.degrees(np.sqrt(axis_var)),
        transverse_at_1m_mm=transverse,
        edge_angle_sigma_deg=float(np.degrees(edge_angle_sigma_rad)),
        noise_sigma_mm=np.asarray(noise_sigma_mm, float),
    )
