"""Verify a frame: trace a known edge again and measure how far it lies from where the frame puts it."""
from __future__ import annotations

import numpy as np

from .corner_model import FREE, y_edge_direction
from .edges import EdgeOptions, prepare_edge
from .errors import CalibrationError
from .result import UserFrameFit
from .frame_file import frame_to_json, load_frame
from .lines import fit_line


def _expected_ball_line(edge: str, edge_angle_deg: float, tip_radius_mm: float, cuboid_height_mm: float):
    """(point, direction, in-plane normal) of the ball-centre line along `edge`, user coordinates."""
    r, h = tip_radius_mm, cuboid_height_mm
    if edge == "x":
        return np.array([0.0, -r, -h + r]), np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])
    alpha = np.radians(edge_angle_deg)
    outward = np.array([-np.sin(alpha), np.cos(alpha), 0.0])
    return np.array([0.0, 0.0, -h + r]) + r * outward, y_edge_direction(alpha), outward


def verify_edge(
    trace,
    frame: dict | UserFrameFit,
    edge: str = "x",
    *,
    tip_radius: float | None = None,
    cuboid_height: float | None = None,
    edge_angle_deg: float | None = None,
    tolerance_mm: float = 1.0,
    options: EdgeOptions = EdgeOptions(),
) -> dict:
    """Deviation of a re-traced cuboid edge (N x 3 mocap mm, time-ordered) from the frame's prediction.

    `frame` is a frame document (or a fit); the ball radius, cuboid height and, for a frame
    fitted with the free edge model, the edge angle default to the frame's own. The line fitted
    to the trace is compared with the expected ball-centre line over the traced span:
    `line_deviation_max_mm` (worst distance between the two lines there) against `tolerance_mm`.
    Lateral offsets are split into "outward" (in the table plane, away from the cuboid) and "up".
    """
    if edge not in ("x", "y"):
        raise CalibrationError(f"edge must be 'x' or 'y', not {edge!r}")
    document = frame_to_json(frame) if isinstance(frame, UserFrameFit) else frame
    origin, rotation = load_frame(document)  # FrameFileError if the document is not a frame
    radius = float(document.get("tip_radius_mm", 0.0)) if tip_radius is None else tip_radius
    height = float(document.get("cuboid_height_mm", 0.0)) if cuboid_height is None else cuboid_height
    if edge_angle_deg is None:
        free = document.get("diagnostics", {}).get("edge_model") == FREE
        edge_angle_deg = float(document.get("edge_angle_deg", 90.0)) if free else 90.0

    prepared = prepare_edge(trace, f"{edge.upper()} verification trace", options)
    points_user = (prepared.points - origin) @ rotation
    anchor, direction, outward = _expected_ball_line(edge, edge_angle_deg, radius, height)
    up = np.array([0.0, 0.0, 1.0])

    offsets = points_user - anchor
    along = offsets @ direction
    lateral = np.column_stack([offsets @ outward, offsets @ up])
    distances = np.linalg.norm(lateral, axis=1)

    fitted = fit_line(points_user)
    fitted_direction = fitted.direction if fitted.direction @ direction >= 0 else -fitted.direction
    span = np.array([along.min(), along.max()])
    ends = fitted.centre + np.outer((anchor + np.outer(span, direction) - fitted.centre) @ fitted_direction, fitted_direction)
    end_offsets = ends - anchor
    end_lateral = np.column_stack([end_offsets @ outward, end_offsets @ up])
    line_deviation = np.linalg.norm(end_lateral, axis=1)
    angle = np.degrees(np.arccos(np.clip(fitted_direction @ direction, -1.0, 1.0)))
    return {
        "edge": edge,
        "points_used": int(len(points_user)),
        "rejected": list(prepared.rejected),
        "span_mm": span.tolist(),
        "mean_offset_mm": {"outward": float(lateral[:, 0].mean()), "up": float(lateral[:, 1].mean())},
        "deviation_rms_mm": float(np.sqrt(np.mean(distances**2))),
        "deviation_max_mm": float(distances.max()),
        "line_offset_at_span_ends_mm": end_lateral.tolist(),
        "line_deviation_max_mm": float(line_deviation.max()),
        "direction_error_deg": float(angle),
        "noise_sigma_mm": prepared.sigma_mm,
        "tolerance_mm": tolerance_mm,
        "within_tolerance": bool(line_deviation.max() <= tolerance_mm),
    }
