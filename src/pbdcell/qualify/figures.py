"""Qualification figures: each a pure function from arrays to plain dicts.

Every figure is `{"value", "unit", "samples", "iso"}` (plus a few named extras): the
number, what it is measured in, how many observations it rests on, and its name in
ISO 5725 (measurement methods: trueness, precision, repeatability limit r = 2.8 s_r) or
ISO 9283 (robots: pose accuracy AP and repeatability RP, path accuracy AT and path
repeatability RT). algorithms.md §11 has the definitions.
"""
from __future__ import annotations

import numpy as np

from pbdcell.errors import PbdError
from pbdcell.seams import SeamPath

# ISO 5725-1: two results under repeatability conditions differ by at most r = 2.8 s_r
# with 95 % probability (2.8 ~ 1.96 * sqrt(2)).
REPEATABILITY_LIMIT_FACTOR = 2.8
COVERAGE_PERCENTILE = 95.45  # the 2-sigma coverage the published cell reports


class FigureError(PbdError):
    """Data a figure cannot be computed from: too few samples, wrong shapes."""


def figure(value, unit: str, samples: int, iso: str, **extra) -> dict:
    """One reported number with its unit, sample count and standard name (None = unknown)."""
    return {"value": None if value is None else float(value), "unit": unit, "samples": int(samples), "iso": iso,
            **extra}


def _points(values, name: str, min_rows: int = 2) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3:
        raise FigureError(f"{name} must be an (N, 3) array, got shape {array.shape}")
    array = array[np.all(np.isfinite(array), axis=1)]
    if len(array) < min_rows:
        raise FigureError(f"{name}: need at least {min_rows} finite rows, got {len(array)}")
    return array


def repeatability(values, axes=("x", "y", "z"), unit: str = "mm") -> dict:
    """ISO 5725 precision of repeated results (N, 3): s_r and r per axis, and the P95.45 radius."""
    points = _points(values, "repeated results")
    n = len(points)
    sigma = points.std(axis=0, ddof=1)
    radius = np.percentile(np.linalg.norm(points - points.mean(axis=0), axis=1), COVERAGE_PERCENTILE)
    out = {}
    for axis, s in zip(axes, sigma):
        out[f"sigma_{axis}"] = figure(s, unit, n, "ISO 5725 repeatability standard deviation s_r")
        out[f"r_{axis}"] = figure(REPEATABILITY_LIMIT_FACTOR * s, unit, n, "ISO 5725 repeatability limit r = 2.8 s_r")
    out["radius_p9545"] = figure(radius, unit, n, "P95.45 of the distance from the mean (2-sigma coverage)")
    return out


def trueness(values, reference, axes=("x", "y", "z"), unit: str = "mm") -> dict:
    """ISO 5725 trueness: bias of the mean from the reference value, per axis and as a length,
    with the half-width of its 95 % interval (1.96 s / sqrt(n))."""
    points = _points(values, "results")
    n = len(points)
    bias = points.mean(axis=0) - np.asarray(reference, dtype=float)
    half_width = 1.96 * points.std(axis=0, ddof=1) / np.sqrt(n)
    out = {f"bias_{axis}": figure(b, unit, n, "ISO 5725 trueness: bias (mean - reference)", ci95=float(h))
           for axis, b, h in zip(axes, bias, half_width)}
    out["bias_length"] = figure(np.linalg.norm(bias), unit, n, "ISO 5725 trueness: |bias|")
    return out


def error_distribution(errors, unit: str, iso: str) -> dict:
    """Median, IQR, P95.45 and max of non-negative errors (displacements, angles)."""
    e = np.asarray(errors, dtype=float).ravel()
    e = e[np.isfinite(e)]
    if len(e) == 0:
        raise FigureError("no finite errors to summarise")
    q1, median, q3, p9545 = np.percentile(e, [25, 50, 75, COVERAGE_PERCENTILE])
    n = len(e)
    return {"median": figure(median, unit, n, f"{iso}: median"),
            "iqr": figure(q3 - q1, unit, n, f"{iso}: interquartile range"),
            "p9545": figure(p9545, unit, n, f"{iso}: P95.45"),
            "max": figure(e.max(), unit, n, f"{iso}: max"),
            "rms": figure(np.sqrt(np.mean(e * e)), unit, n, f"{iso}: RMS")}


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between rows of a and the vector b, degrees."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), a @ b))


def frame_repeatability(origins_mm, rotations, axes=("x", "y", "z"), lever_mm: float = 1000.0) -> dict:
    """Scatter of N user frames fitted to repeated acquisitions (as the published 50).

    Origin s_r per axis of the frame the origins are expressed in; the angle of each X axis
    from the mean X axis (mean, s, max); the transverse error `lever_mm` along X: as the
    published figure, lever * tan(mean angle), and directly, the RMS scatter across the mean
    axis of the point `lever_mm` along each frame's X axis.
    """
    origins = _points(origins_mm, "frame origins")
    rotations = np.asarray(rotations, dtype=float)
    if rotations.shape != (len(origins), 3, 3):
        raise FigureError(f"need one 3 x 3 rotation per origin, got shape {rotations.shape}")
    n = len(origins)
    x_axes = rotations[:, :, 0]
    mean_x = x_axes.mean(axis=0)
    mean_x /= np.linalg.norm(mean_x)
    angles = _angle_deg(x_axes, mean_x)
    far = origins + lever_mm * x_axes
    across = (far - far.mean(axis=0)) - np.outer((far - far.mean(axis=0)) @ mean_x, mean_x)
    out = {f"origin_sigma_{axis}": figure(s, "mm", n, "ISO 5725 repeatability standard deviation s_r")
           for axis, s in zip(axes, origins.std(axis=0, ddof=1))}
    out["x_angle_mean"] = figure(angles.mean(), "deg", n, "mean angle of the X axis from the mean X axis")
    out["x_angle_sigma"] = figure(angles.std(ddof=1), "deg", n, "standard deviation of that angle")
    out["x_angle_max"] = figure(angles.max(), "deg", n, "largest angle of an X axis from the mean")
    out["transverse_at_lever_from_mean_angle"] = figure(
        lever_mm * np.tan(np.radians(angles.mean())), "mm", n,
        f"transverse error {lever_mm:g} mm along X at the mean angle (the published figure's reading)")
    out["transverse_at_lever_rms"] = figure(
        np.sqrt(np.mean(np.sum(across**2, axis=1)) * n / (n - 1)), "mm", n,
        f"RMS scatter across X of the point {lever_mm:g} mm along X (origin and angle together)")
    return out


def frame_trueness(origins_mm, rotations, true_origin_mm, true_rotation) -> dict:
    """Error of each frame against the true one: origin displacement and X-axis angle."""
    origins = _points(origins_mm, "frame origins", min_rows=1)
    rotations = np.asarray(rotations, dtype=float)
    true_rotation = np.asarray(true_rotation, dtype=float)
    displacement = np.linalg.norm(origins - np.asarray(true_origin_mm, dtype=float), axis=1)
    angle = _angle_deg(rotations[:, :, 0], true_rotation[:, 0])
    return {"origin_displacement": error_distribution(displacement, "mm", "origin displacement from the true frame"),
            "x_axis_angle": error_distribution(angle, "deg", "X-axis angle from the true frame")}


def pose_accuracy_repeatability(attained_mm, commanded_mm) -> dict:
    """ISO 9283 position accuracy AP_P = |mean - commanded| and repeatability RP_l = l + 3 S_l."""
    points = _points(attained_mm, "attained positions")
    n = len(points)
    barycentre = points.mean(axis=0)
    distances = np.linalg.norm(points - barycentre, axis=1)
    return {"AP": figure(np.linalg.norm(barycentre - np.asarray(commanded_mm, float)), "mm", n,
                         "ISO 9283 position accuracy AP_P"),
            "RP": figure(distances.mean() + 3.0 * distances.std(ddof=1), "mm", n,
                         "ISO 9283 position repeatability RP_l = mean l + 3 S_l")}


def stations(reference: SeamPath, spacing_mm: float = 1.0, margin_mm: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Points and unit tangents along the reference path: the centres of the ISO 9283 normal planes."""
    if reference.length <= 2 * margin_mm:
        raise FigureError(f"reference path of {reference.length:.3g} mm is too short for normal planes")
    count = max(int(np.ceil((reference.length - 2 * margin_mm) / spacing_mm)), 1) + 1
    s = np.linspace(margin_mm, reference.length - margin_mm, count)
    return reference.points_at(s), reference.tangents_at(s)


def normal_plane_crossings(centres, tangents, path_mm, max_offset_mm: float = 10.0) -> np.ndarray:
    """Where a polyline crosses each normal plane (M, 3); NaN where it does not within `max_offset_mm`.

    Among several crossings of one plane (a path that comes back) the one nearest the
    plane's centre counts.
    """
    path = _points(path_mm, "path")
    centres, tangents = np.asarray(centres, float), np.asarray(tangents, float)
    signed = path @ tangents.T - np.einsum("md,md->m", centres, tangents)  # (N, M) distance to each plane
    a, b = signed[:-1], signed[1:]
    crosses = (a <= 0) & (b > 0) | (a >= 0) & (b < 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = np.where(crosses, a / (a - b), 0.0)
    out = np.full((len(centres), 3), np.nan)
    for m in range(len(centres)):
        segments = np.flatnonzero(crosses[:, m])
        if len(segments) == 0:
            continue
        f = fraction[segments, m][:, None]
        points = path[segments] + f * (path[segments + 1] - path[segments])
        offsets = np.linalg.norm(points - centres[m], axis=1)
        best = int(np.argmin(offsets))
        if offsets[best] <= max_offset_mm:
            out[m] = points[best]
    return out


def path_accuracy_repeatability(reference: SeamPath, runs, spacing_mm: float = 1.0,
                                max_offset_mm: float = 10.0) -> dict:
    """ISO 9283 path accuracy AT_P and path repeatability RT_P of repeated runs along a reference.

    At each normal plane of the reference the runs' crossings have a barycentre;
    AT_P = max |barycentre - reference point|, RT_P = max (mean l + 3 S_l) with l the
    crossings' distances from their barycentre. Planes not crossed by every run are left
    out (the count says how many were used).
    """
    runs = [np.asarray(run, dtype=float) for run in runs]
    if len(runs) < 2:
        raise FigureError(f"path repeatability needs at least 2 runs, got {len(runs)}")
    crossings, centres, complete = _crossed_by_all(reference, runs, spacing_mm, max_offset_mm, "reference", "run")
    barycentres = crossings.mean(axis=0)
    accuracy = np.linalg.norm(barycentres - centres, axis=1)
    spread = np.linalg.norm(crossings - barycentres, axis=2)  # (runs, planes)
    repeat = spread.mean(axis=0) + 3.0 * spread.std(axis=0, ddof=1)
    n = len(runs) * int(complete.sum())
    return {"AT": figure(accuracy.max(), "mm", n, "ISO 9283 path accuracy AT_P", runs=len(runs),
                         planes=int(complete.sum())),
            "RT": figure(repeat.max(), "mm", n, "ISO 9283 path repeatability RT_P", runs=len(runs),
                         planes=int(complete.sum())),
            "AT_mean": figure(accuracy.mean(), "mm", n, "mean over the normal planes of |barycentre - reference|"),
            "profile": {"s_index": np.flatnonzero(complete).tolist(), "accuracy_mm": accuracy.tolist(),
                        "repeatability_mm": repeat.tolist()}}


def _crossed_by_all(reference: SeamPath, paths: list, spacing_mm: float, max_offset_mm: float, reference_name: str,
                    path_name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each path's crossings (paths, planes, 3) of the reference's normal planes that every path crosses,
    those planes' centres, and which of the reference's stations they are (a boolean mask)."""
    centres, tangents = stations(reference, spacing_mm)
    crossings = np.stack([normal_plane_crossings(centres, tangents, path, max_offset_mm) for path in paths])
    complete = np.all(np.isfinite(crossings[..., 0]), axis=0)
    if not complete.any():
        raise FigureError(f"no normal plane of the {reference_name} is crossed by every {path_name}")
    return crossings[:, complete], centres[complete], complete


def demonstration_precision(reference: SeamPath, demonstrations, spacing_mm: float = 1.0,
                            max_offset_mm: float = 10.0) -> dict:
    """ISO 5725 trueness and precision of repeated demonstrations of one known seam.

    Per normal plane of the reference, the demonstrations' crossings: their barycentre's
    offset from the seam (bias) and their scatter about it. s_r is pooled over the planes,
    per direction within the normal plane (two directions), so it compares with a per-axis
    sigma.
    """
    demonstrations = [np.asarray(d, dtype=float) for d in demonstrations]
    if len(demonstrations) < 2:
        raise FigureError(f"precision needs at least 2 demonstrations, got {len(demonstrations)}")
    crossings, centres, complete = _crossed_by_all(reference, demonstrations, spacing_mm, max_offset_mm, "seam",
                                                   "demonstration")
    k, planes = len(demonstrations), int(complete.sum())
    barycentres = crossings.mean(axis=0)
    bias = np.linalg.norm(barycentres - centres, axis=1)
    squares = np.sum((crossings - barycentres) ** 2)  # each crossing has 2 degrees of freedom in its plane
    sigma_r = np.sqrt(squares / (2 * planes * (k - 1)))
    n = k * planes
    return {"bias_mean": figure(bias.mean(), "mm", n, "ISO 5725 trueness: mean |bias| over the seam",
                                demonstrations=k, planes=planes),
            "bias_max": figure(bias.max(), "mm", n, "ISO 5725 trueness: largest |bias| along the seam"),
            "sigma_r": figure(sigma_r, "mm", n, "ISO 5725 repeatability standard deviation s_r "
                              "(pooled, per direction across the seam)", demonstrations=k, planes=planes),
            "r": figure(REPEATABILITY_LIMIT_FACTOR * sigma_r, "mm", n, "ISO 5725 repeatability limit r = 2.8 s_r")}


def reproducibility(groups) -> dict:
    """ISO 5725-2 one-way analysis of groups of scalar results (e.g. form error per recalibration).

    s_r from the within-group variance, s_L^2 = (MS_between - MS_within) / n_mean (floored
    at 0), s_R^2 = s_r^2 + s_L^2, and the limits r = 2.8 s_r, R = 2.8 s_R.
    """
    groups = [np.asarray(g, dtype=float).ravel() for g in groups]
    groups = [g[np.isfinite(g)] for g in groups]
    if len(groups) < 2 or any(len(g) < 2 for g in groups):
        raise FigureError("reproducibility needs at least 2 groups of at least 2 results")
    sizes = np.array([len(g) for g in groups])
    total, p = int(sizes.sum()), len(groups)
    grand = np.concatenate(groups).mean()
    within = sum(((g - g.mean()) ** 2).sum() for g in groups) / (total - p)
    between = sum(len(g) * (g.mean() - grand) ** 2 for g in groups) / (p - 1)
    n_mean = (total - (sizes**2).sum() / total) / (p - 1)
    s_l2 = max((between - within) / n_mean, 0.0)
    s_r, s_big_r = np.sqrt(within), np.sqrt(within + s_l2)
    return {"s_r": figure(s_r, "mm", total, "ISO 5725 repeatability standard deviation s_r", groups=p),
            "s_L": figure(np.sqrt(s_l2), "mm", total, "ISO 5725 between-group standard deviation s_L", groups=p),
            "s_R": figure(s_big_r, "mm", total, "ISO 5725 reproducibility standard deviation s_R", groups=p),
            "r": figure(REPEATABILITY_LIMIT_FACTOR * s_r, "mm", total, "ISO 5725 repeatability limit r"),
            "R": figure(REPEATABILITY_LIMIT_FACTOR * s_big_r, "mm", total, "ISO 5725 reproducibility limit R")}


def two_sided_deviation(path: SeamPath, polyline_mm, spacing_mm: float = 0.05) -> dict:
    """Deviation between a programmed path and the polyline it approximates, both directions:
    max (Hausdorff) and RMS of the polyline's vertices from the path."""
    from pbdcell.planning.fitting import distance_to_polyline

    polyline = _points(polyline_mm, "smoothed path")
    from_polyline = path.distance_to(polyline)
    from_path = distance_to_polyline(path.sample(spacing_mm), polyline)
    n = len(polyline)
    return {"max": figure(max(from_polyline.max(), from_path.max()), "mm", n,
                          "two-sided (Hausdorff) deviation, program vs smoothed demonstration"),
            "rms": figure(np.sqrt(np.mean(from_polyline**2)), "mm", n,
                          "RMS distance of the smoothed demonstration from the program")}


def rss(values) -> float | None:
    """Root sum of squares of independent contributions; None if any is unknown."""
    values = list(values)
    if any(v is None for v in values):
        return None
    return float(np.sqrt(np.sum(np.square(values))))
