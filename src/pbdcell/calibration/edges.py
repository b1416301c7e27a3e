"""One edge trace made ready for fitting: validated, resting ends trimmed, lift-offs rejected."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import rest
from .errors import CalibrationError
from .lines import Line, RobustLineFit, fit_line, fit_line_robust, noise_sigma_from_line


@dataclass(frozen=True)
class EdgeOptions:
    """How a trace is cleaned before fitting (see fit_user_frame for the meaning of each)."""

    min_points: int = 10
    min_edge_length_mm: float = 20.0
    trim_rest: bool = True
    rest_radius_mm: float = 1.0
    min_rest_points: int = 10
    reject_outliers: bool = True
    outlier_k: float = 4.5
    arc_length_bin_mm: float | None = None


@dataclass(frozen=True)
class PreparedEdge:
    points: np.ndarray  # kept points
    line: Line
    sigma_mm: float
    points_in: int
    trimmed_start: int
    trimmed_end: int
    rejected: tuple[int, ...]


def _validated(trace, name: str, min_points: int) -> np.ndarray:
    try:
        points = np.asarray(trace, dtype=float)
    except (TypeError, ValueError) as error:
        raise CalibrationError(f"{name}: not an array of numbers ({error})") from None
    if points.ndim != 2 or points.shape[1] != 3:
        raise CalibrationError(f"{name}: expected an N x 3 array of tip positions (mm), got shape {points.shape}")
    if len(points) < min_points:
        raise CalibrationError(f"{name}: {len(points)} points, at least {min_points} are needed")
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise CalibrationError(
            f"{name}: {int(bad.sum())} points are NaN or infinite (first at index {int(np.argmax(bad))}); "
            "drop the frames where the pointer was not tracked"
        )
    return points


def _extent(line: Line, points: np.ndarray) -> float:
    abscissa = line.abscissa(points)
    return float(abscissa.max() - abscissa.min())


def prepare_edge(trace, name: str, options: EdgeOptions) -> PreparedEdge:
    """Validate a time-ordered N x 3 trace, drop its resting ends and (optionally) its lift-offs.

    `name` ("X line") prefixes every error message.
    """
    o = options
    min_points, min_edge_length_mm, reject_k = o.min_points, o.min_edge_length_mm, o.outlier_k
    points = _validated(trace, name, min_points)
    overall = fit_line_robust(points, reject_k=reject_k)
    if _extent(overall.line, points[overall.inliers]) < min_edge_length_mm:
        raise CalibrationError(
            f"{name}: the trace spans less than {min_edge_length_mm:g} mm (a resting cloud?); "
            "slide the tip along the edge"
        )
    start, stop = 0, len(points)
    if o.trim_rest:
        radius = rest.rest_radius_mm(overall.sigma_mm, o.rest_radius_mm)
        start, stop = rest.moving_span(points, radius_mm=radius, min_rest_points=o.min_rest_points)
        if stop - start < min_points:
            raise CalibrationError(
                f"{name}: only {max(stop - start, 0)} points move between the resting ends "
                f"(at least {min_points} needed); slide the tip along the whole edge"
            )
    moving = points[start:stop]
    if o.reject_outliers:
        robust: RobustLineFit = fit_line_robust(moving, reject_k=reject_k)
    else:
        line = fit_line(moving)
        robust = RobustLineFit(line, np.ones(len(moving), bool), noise_sigma_from_line(line.distances(moving)))
    kept = moving[robust.inliers]
    rejected = tuple(int(i) + start for i in np.flatnonzero(~robust.inliers))
    line, sigma = robust.line, robust.sigma_mm
    if o.arc_length_bin_mm:
        kept = rest.bin_by_abscissa(kept, line.abscissa(kept), o.arc_length_bin_mm)
        line = fit_line(kept)
        sigma = noise_sigma_from_line(line.distances(kept))
    if len(kept) < min_points:
        raise CalibrationError(f"{name}: only {len(kept)} usable points (at least {min_points} needed)")
    if _extent(line, kept) < min_edge_length_mm:
        raise CalibrationError(f"{name}: the moving part spans less than {min_edge_length_mm:g} mm")
    return PreparedEdge(kept, line, max(sigma, 1e-9), len(points), start, len(points) - stop, rejected)


def pooled_strokes(strokes, name: str, options: EdgeOptions = EdgeOptions()) -> np.ndarray:
    """Several strokes of one edge as one trace for the fit, which then keeps every point
    (`trim_rest=False`): each stroke (a time-ordered N x 3 trace, mm) without its resting ends,
    stacked. Each stroke rests at both ends, so pooled untrimmed the inner rests would weigh as
    much as the whole edge. A stroke that cannot be used raises CalibrationError naming it
    ("X line, stroke 2: ...")."""
    pooled = []
    for number, stroke in enumerate(strokes, 1):
        edge = prepare_edge(stroke, f"{name}, stroke {number}", options)
        points = np.asarray(stroke, dtype=float)
        pooled.append(points[edge.trimmed_start:len(points) - edge.trimmed_end])
    if not pooled:
        raise CalibrationError(f"{name}: no stroke")
    return np.vstack(pooled)
