"""The cuboid-corner model: maximum-likelihood fit and Cramer-Rao bound.

Model (user frame, algorithms.md section 6): the X-line ball centres lie on c + t*X, the
Y-line ones on c + t*(cos a X + sin a Y), both in the plane normal to Z; a = pi/2 for a
square cuboid ("perpendicular" model, 6 parameters) or free ("free" model, 7 parameters).
For isotropic Gaussian noise only the two residual components perpendicular to each line
carry information, so the along-line positions drop out and the ML fit minimises the
weighted orthogonal distances.

Parameters are small corrections (dc_x, dc_y, dc_z, th_x, th_y, th_z[, da]) in user
coordinates: c <- c + R dc, R <- R exp([th]x), a <- a + da.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PERPENDICULAR = "perpendicular"
FREE = "free"
MODELS = (PERPENDICULAR, FREE)

_E2 = np.array([0.0, 1.0, 0.0])
_E3 = np.array([0.0, 0.0, 1.0])


def y_edge_direction(alpha_rad: float) -> np.ndarray:
    """Direction of the Y edge in user coordinates when it makes angle alpha with X."""
    return np.array([np.cos(alpha_rad), np.sin(alpha_rad), 0.0])


def rotation_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues' formula; cheaper than building a scipy Rotation for every Gauss-Newton step."""
    angle = float(np.linalg.norm(rotvec))
    k = np.array([[0.0, -rotvec[2], rotvec[1]], [rotvec[2], 0.0, -rotvec[0]], [-rotvec[1], rotvec[0], 0.0]])
    if angle < 1e-12:
        return np.eye(3) + k
    k /= angle
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def _edge_rows(u: np.ndarray, normals, d_normals_d_alpha, model: str) -> tuple[np.ndarray, np.ndarray]:
    """Residuals and Jacobian rows of one edge's points `u` (user coordinates, N x 3)."""
    residuals, rows = [], []
    for normal, d_normal in zip(normals, d_normals_d_alpha):
        residuals.append(u @ normal)
        block = [np.broadcast_to(-normal, u.shape), np.cross(normal, u)]
        if model == FREE:
            block.append((u @ d_normal)[:, None])
        rows.append(np.hstack(block))
    return np.concatenate(residuals), np.vstack(rows)


def residuals_and_jacobian(u_x: np.ndarray, u_y: np.ndarray, alpha_rad: float, model: str):
    """Stacked (X-line rows, then Y-line rows) residuals and Jacobian, unweighted."""
    zero = np.zeros(3)
    m = np.array([-np.sin(alpha_rad), np.cos(alpha_rad), 0.0])  # in-plane normal of the Y edge
    r_x, j_x = _edge_rows(u_x, (_E2, _E3), (zero, zero), model)
    r_y, j_y = _edge_rows(u_y, (m, _E3), (-y_edge_direction(alpha_rad), zero), model)
    return r_x, j_x, r_y, j_y


@dataclass(frozen=True)
class CornerFit:
    corner_mocap_mm: np.ndarray  # where the two ball-centre lines meet
    R_mocap_from_user: np.ndarray
    edge_angle_rad: float
    model: str
    covariance: np.ndarray  # of the parameter corrections, scaled by the fit's own chi2/dof
    chi2_per_dof: float
    iterations: int


def fit_corner(
    points_x: np.ndarray,
    points_y: np.ndarray,
    *,
    sigma_x_mm: float,
    sigma_y_mm: float,
    corner0: np.ndarray,
    R0: np.ndarray,
    alpha0_rad: float,
    model: str,
    max_iterations: int = 30,
) -> CornerFit:
    """Weighted Gauss-Newton from a starting frame; each edge weighted by its own noise variance."""
    corner, R, alpha = np.array(corner0, float), np.array(R0, float), float(alpha0_rad)
    if model == PERPENDICULAR:
        alpha = np.pi / 2
    w_x, w_y = 1.0 / sigma_x_mm, 1.0 / sigma_y_mm
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        r_x, j_x, r_y, j_y = residuals_and_jacobian((points_x - corner) @ R, (points_y - corner) @ R, alpha, model)
        jacobian = np.vstack([w_x * j_x, w_y * j_y])
        residuals = np.concatenate([w_x * r_x, w_y * r_y])
        step = -np.linalg.solve(jacobian.T @ jacobian, jacobian.T @ residuals)
        corner = corner + R @ step[:3]
        R = R @ rotation_from_rotvec(step[3:6])
        if model == FREE:
            alpha += step[6]
        if np.linalg.norm(step[:3]) < 1e-9 and np.linalg.norm(step[3:]) < 1e-12:
            break
    u, _, vt = np.linalg.svd(R)  # strip the rounding drift of many small rotations
    fit = evaluate_corner(points_x, points_y, sigma_x_mm=sigma_x_mm, sigma_y_mm=sigma_y_mm, corner=corner,
                          R=u @ vt, alpha_rad=alpha, model=model)
    return CornerFit(fit.corner_mocap_mm, fit.R_mocap_from_user, fit.edge_angle_rad, model, fit.covariance,
                     fit.chi2_per_dof, iterations)


def evaluate_corner(
    points_x: np.ndarray,
    points_y: np.ndarray,
    *,
    sigma_x_mm: float,
    sigma_y_mm: float,
    corner: np.ndarray,
    R: np.ndarray,
    alpha_rad: float,
    model: str,
) -> CornerFit:
    """Covariance and goodness of fit of a given corner frame (no fitting)."""
    w_x, w_y = 1.0 / sigma_x_mm, 1.0 / sigma_y_mm
    r_x, j_x, r_y, j_y = residuals_and_jacobian((points_x - corner) @ R, (points_y - corner) @ R, alpha_rad, model)
    jacobian = np.vstack([w_x * j_x, w_y * j_y])
    chi2 = float(np.sum((w_x * r_x) ** 2) + np.sum((w_y * r_y) ** 2))
    chi2_per_dof = chi2 / max(jacobian.shape[0] - jacobian.shape[1], 1)
    # the weights come from per-line noise estimates; a corner that fits worse than its lines
    # (edges not meeting, not coplanar) shows as chi2/dof > 1 and widens the covariance
    covariance = np.linalg.inv(jacobian.T @ jacobian) * max(1.0, chi2_per_dof)
    return CornerFit(np.asarray(corner, float), np.asarray(R, float), float(alpha_rad), model, covariance,
                     chi2_per_dof, 0)


def fisher_information(
    t_x_mm: np.ndarray,
    t_y_mm: np.ndarray,
    *,
    sigma_mm: float = 1.0,
    sigma_y_mm: float | None = None,
    edge_angle_deg: float = 90.0,
    model: str = PERPENDICULAR,
) -> np.ndarray:
    """Fisher information of the corner parameters for points at along-edge positions t (mm from the corner)."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}")
    alpha = np.radians(edge_angle_deg)
    u_x = np.outer(np.asarray(t_x_mm, float), [1.0, 0.0, 0.0])
    u_y = np.outer(np.asarray(t_y_mm, float), y_edge_direction(alpha))
    _, j_x, _, j_y = residuals_and_jacobian(u_x, u_y, alpha, model)
    sigma_y = sigma_mm if sigma_y_mm is None else sigma_y_mm
    return j_x.T @ j_x / sigma_mm**2 + j_y.T @ j_y / sigma_y**2


def cramer_rao_bound(
    t_x_mm: np.ndarray,
    t_y_mm: np.ndarray,
    *,
    sigma_mm: float = 1.0,
    sigma_y_mm: float | None = None,
    edge_angle_deg: float = 90.0,
    model: str = PERPENDICULAR,
) -> np.ndarray:
    """Cramer-Rao bound (covariance) of (corner_user[3], rotation_user[3][, edge_angle]) in mm and rad.

    `sigma_mm` is the per-axis noise (of the X line; `sigma_y_mm` of the Y line if different).
    The corner is where the ball-centre lines meet; see `origin_covariance` for the offsets.
    """
    return np.linalg.inv(
        fisher_information(
            t_x_mm, t_y_mm, sigma_mm=sigma_mm, sigma_y_mm=sigma_y_mm, edge_angle_deg=edge_angle_deg, model=model
        )
    )
