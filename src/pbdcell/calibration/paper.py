"""The published sequential fit (method.md steps 3-6, algorithms.md 5.1), kept exact for comparison."""
from __future__ import annotations

import numpy as np

from .corner_model import rotation_from_rotvec
from .lines import Line, closest_approach, fit_line, fit_plane_normal


def orient_away_from(line: Line, points: np.ndarray, corner: np.ndarray) -> Line:
    """The same line, its direction flipped if needed so the points lie at positive abscissa from `corner`."""
    sign = 1.0 if np.mean((points - corner) @ line.direction) >= 0 else -1.0
    return Line(line.centre, sign * line.direction)


def sequential_fit(points_x: np.ndarray, points_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corner (where the ball-centre lines meet) and R_mocap_from_user, by the paper's steps.

    Lines separately, their closest approach as provisional origin, a plane through all
    points for Z, the Y line rotated by -90 deg about Z onto X, one line through everything
    for X.
    """
    line_x, line_y = fit_line(points_x), fit_line(points_y)
    corner, _ = closest_approach(line_x, line_y)
    line_x = orient_away_from(line_x, points_x, corner)
    line_y = orient_away_from(line_y, points_y, corner)
    normal = fit_plane_normal(np.vstack([points_x, points_y]))
    if normal @ np.cross(line_x.direction, line_y.direction) < 0:
        normal = -normal
    quarter_turn_back = rotation_from_rotvec(-np.pi / 2 * normal)
    y_onto_x = corner + (points_y - corner) @ quarter_turn_back.T
    pooled = fit_line(np.vstack([points_x, y_onto_x]))
    x_axis = pooled.direction - (pooled.direction @ normal) * normal
    x_axis /= np.linalg.norm(x_axis)
    if np.mean((points_x - corner) @ x_axis) < 0:
        x_axis = -x_axis
    R = np.column_stack([x_axis, np.cross(normal, x_axis), normal])
    return corner, R
