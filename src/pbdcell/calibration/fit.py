"""`fit_user_frame`: the two edge traces in, the robot user frame and how good it is out.

Pipeline per edge: validate, trim the resting ends, reject lift-offs (robust line), then one
joint maximum-likelihood fit of the corner (corner_model). The corner model is first fitted
with a free edge angle; unless the angle differs significantly from 90 deg the frame is then
refitted with perpendicularity enforced, which pools both edges for the X axis and reaches
the smaller bound. `method="paper"` runs the published sequential steps instead.
"""
from __future__ import annotations

import numpy as np

from . import corner_model
from .corner_model import FREE, PERPENDICULAR
from .errors import CalibrationError
from .edges import EdgeOptions, PreparedEdge, prepare_edge
from .lines import closest_approach
from .paper import orient_away_from, sequential_fit
from .result import EdgeDiagnostics, FitDiagnostics, UserFrameFit
from .uncertainty import ball_corner_user, frame_uncertainty

METHODS = ("optimal", "paper")
EDGE_MODELS = ("auto", PERPENDICULAR, FREE)

# thresholds of the warnings (not errors): the fit still works, but the user should know
SHORT_EDGE_MM = 100.0
FEW_POINTS = 30
UNEQUAL_LENGTH_RATIO = 3.0
LARGE_CORNER_GAP_MM = 50.0
MIN_EDGE_ANGLE_DEG = 20.0  # closer to parallel than this there is no usable corner


def _edge_diagnostics(edge: PreparedEdge, abscissa: np.ndarray) -> EdgeDiagnostics:
    distances = edge.line.distances(edge.points)
    return EdgeDiagnostics(
        points_in=edge.points_in,
        points_kept=len(edge.points),
        trimmed_start=edge.trimmed_start,
        trimmed_end=edge.trimmed_end,
        rejected=edge.rejected,
        length_mm=float(abscissa.max() - abscissa.min()),
        corner_gap_mm=float(max(abscissa.min(), 0.0)),
        straightness_rms_mm=float(np.sqrt(np.mean(distances**2))),
        straightness_max_mm=float(distances.max()),
        noise_sigma_mm=edge.sigma_mm,
    )


def _warnings(diag_x: EdgeDiagnostics, diag_y: EdgeDiagnostics, *, model, angle_deg, angle_sigma_deg,
              z, perpendicular_z, chi2_per_dof) -> list[str]:
    found = []
    for name, d in (("X", diag_x), ("Y", diag_y)):
        if d.length_mm < SHORT_EDGE_MM:
            found.append(f"{name} edge is short ({d.length_mm:.0f} mm < {SHORT_EDGE_MM:.0f} mm): the axes are less certain")
        if d.points_kept < FEW_POINTS:
            found.append(f"{name} line has few points ({d.points_kept} < {FEW_POINTS})")
        if d.rejected:
            found.append(f"{name} line: {len(d.rejected)} points rejected as lift-offs (input indices {list(d.rejected)})")
        if d.corner_gap_mm > LARGE_CORNER_GAP_MM:
            found.append(f"{name} trace starts {d.corner_gap_mm:.0f} mm from the corner: the origin is extrapolated")
    lengths = sorted([diag_x.length_mm, diag_y.length_mm])
    if lengths[1] > UNEQUAL_LENGTH_RATIO * lengths[0]:
        found.append(f"edge lengths very unequal ({diag_x.length_mm:.0f} mm X, {diag_y.length_mm:.0f} mm Y)")
    if abs(z) > perpendicular_z:
        handling = (
            "X follows the X edge, Y is orthogonalised in the fitted plane"
            if model == FREE
            else "the frame assumes a square corner anyway"
        )
        found.append(f"edges are not perpendicular: {angle_deg:.3f} +/- {angle_sigma_deg:.3f} deg; {handling}")
    if chi2_per_dof > 2.0:
        found.append(
            f"the two traces do not fit one corner (chi2/dof {chi2_per_dof:.1f}): "
            "check that they follow the two edges that meet at the origin"
        )
    return found


def _starting_frame(edge_x: PreparedEdge, edge_y: PreparedEdge):
    """(corner, skew_mm, R, edge angle) from the two separate lines: where Gauss-Newton starts."""
    cos_angle = abs(float(edge_x.line.direction @ edge_y.line.direction))
    if cos_angle > np.cos(np.radians(MIN_EDGE_ANGLE_DEG)):
        raise CalibrationError(
            f"the X and Y traces are parallel or collinear (within {np.degrees(np.arccos(min(cos_angle, 1.0))):.1f} deg); "
            "trace the two edges that meet at the corner"
        )
    corner, skew_mm = closest_approach(edge_x.line, edge_y.line)
    x_direction = orient_away_from(edge_x.line, edge_x.points, corner).direction
    y_direction = orient_away_from(edge_y.line, edge_y.points, corner).direction
    z_axis = np.cross(x_direction, y_direction)
    z_axis /= np.linalg.norm(z_axis)
    R = np.column_stack([x_direction, np.cross(z_axis, x_direction), z_axis])
    return corner, skew_mm, R, float(np.arccos(np.clip(x_direction @ y_direction, -1.0, 1.0)))


def fit_user_frame(
    x_line,
    y_line,
    *,
    tip_radius: float = 0.0,
    cuboid_height: float = 0.0,
    method: str = "optimal",
    edge_model: str = "auto",
    perpendicular_z: float = 3.0,
    trim_rest: bool = True,
    rest_radius_mm: float = 1.0,
    min_rest_points: int = 10,
    reject_outliers: bool | None = None,
    outlier_k: float = 4.5,
    arc_length_bin_mm: float | None = None,
    min_points: int = 10,
    min_edge_length_mm: float = 20.0,
) -> UserFrameFit:
    """Fit the robot user frame from the X-line and Y-line tip traces (time-ordered N x 3, mm, mocap).

    tip_radius, cuboid_height: mm; the ball runs along (t, -r, -h + r) and (-r, t, -h + r).
    method: "optimal" (joint ML corner fit) or "paper" (the published sequential steps).
    edge_model: "auto" (perpendicular unless the measured edge angle differs from 90 deg by more
        than `perpendicular_z` sigmas), "perpendicular", or "free" (X follows the X edge).
    rest_radius_mm: smallest radius of a resting cloud (it grows to 5 noise sigmas); a rest needs
        at least `min_rest_points` points.
    reject_outliers: robust line fits dropping points > `outlier_k` sigmas off (default: on for
        "optimal", off for "paper", which the published steps do not include).
    arc_length_bin_mm: if set, average the points in bins of that length along each edge first.
    Raises CalibrationError for unusable input.
    """
    if method not in METHODS:
        raise CalibrationError(f"method must be one of {METHODS}, not {method!r}")
    if edge_model not in EDGE_MODELS:
        raise CalibrationError(f"edge_model must be one of {EDGE_MODELS}, not {edge_model!r}")
    if not (np.isfinite(tip_radius) and tip_radius >= 0 and np.isfinite(cuboid_height) and cuboid_height >= 0):
        raise CalibrationError("tip_radius and cuboid_height must be finite and >= 0 (mm)")
    reject = method == "optimal" if reject_outliers is None else reject_outliers
    options = EdgeOptions(min_points, min_edge_length_mm, trim_rest, rest_radius_mm, min_rest_points, reject,
                          outlier_k, arc_length_bin_mm)
    edge_x = prepare_edge(x_line, "X line", options)
    edge_y = prepare_edge(y_line, "Y line", options)

    corner0, skew_mm, R0, alpha0 = _starting_frame(edge_x, edge_y)
    sigmas = dict(sigma_x_mm=edge_x.sigma_mm, sigma_y_mm=edge_y.sigma_mm)

    free_fit = corner_model.fit_corner(edge_x.points, edge_y.points, corner0=corner0, R0=R0, alpha0_rad=alpha0,
                                       model=FREE, **sigmas)
    angle_sigma = float(np.sqrt(free_fit.covariance[6, 6]))
    z = (free_fit.edge_angle_rad - np.pi / 2) / angle_sigma

    if method == "paper":
        corner, R = sequential_fit(edge_x.points, edge_y.points)
        frame_fit = corner_model.evaluate_corner(edge_x.points, edge_y.points, corner=corner, R=R,
                                                 alpha_rad=np.pi / 2, model=PERPENDICULAR, **sigmas)
    else:
        model = edge_model if edge_model != "auto" else (FREE if abs(z) > perpendicular_z else PERPENDICULAR)
        if model == FREE:
            frame_fit = free_fit
        else:
            frame_fit = corner_model.fit_corner(edge_x.points, edge_y.points, corner0=free_fit.corner_mocap_mm,
                                                R0=free_fit.R_mocap_from_user, alpha0_rad=np.pi / 2,
                                                model=PERPENDICULAR, **sigmas)

    R = frame_fit.R_mocap_from_user
    ball_corner, _ = ball_corner_user(frame_fit.edge_angle_rad, tip_radius, cuboid_height)
    origin = frame_fit.corner_mocap_mm - R @ ball_corner
    uncertainty = frame_uncertainty(
        frame_fit.covariance, R_mocap_from_user=R, edge_angle_rad=frame_fit.edge_angle_rad,
        edge_angle_sigma_rad=angle_sigma, tip_radius_mm=tip_radius, cuboid_height_mm=cuboid_height,
        model=frame_fit.model, noise_sigma_mm=(edge_x.sigma_mm, edge_y.sigma_mm),
    )
    y_direction = R @ corner_model.y_edge_direction(frame_fit.edge_angle_rad)
    diag_x = _edge_diagnostics(edge_x, (edge_x.points - frame_fit.corner_mocap_mm) @ R[:, 0])
    diag_y = _edge_diagnostics(edge_y, (edge_y.points - frame_fit.corner_mocap_mm) @ y_direction)
    angle_deg, angle_sigma_deg = float(np.degrees(free_fit.edge_angle_rad)), float(np.degrees(angle_sigma))
    warnings = _warnings(diag_x, diag_y, model=frame_fit.model, angle_deg=angle_deg,
                         angle_sigma_deg=angle_sigma_deg, z=z, perpendicular_z=perpendicular_z,
                         chi2_per_dof=free_fit.chi2_per_dof)
    diagnostics = FitDiagnostics(diag_x, diag_y, frame_fit.model, float(z), skew_mm, frame_fit.chi2_per_dof,
                                 tuple(warnings))
    return UserFrameFit(origin, R, angle_deg, angle_sigma_deg, method, float(tip_radius), float(cuboid_height),
                        uncertainty, diagnostics)
