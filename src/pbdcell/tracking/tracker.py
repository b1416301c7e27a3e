"""Per-frame pointer tracking: find the pointer's markers, fit its pose, locate the tip.

The markers are labelled from pairwise distances alone (the model is scalene), so the
input may hold them in any order among ghosts and other objects' markers. The pose is
the least-squares rigid fit (Kabsch, rotations only). Frames that do not fit come back
with `ok=False` and a reason instead of an exception: at 120 Hz..1 kHz a bad frame is
normal, not an error.

Labelling runs in plain Python because numpy's per-call overhead dominates on arrays of
3-10 points; only the 3x3 SVD uses numpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pbdcell.tracking.errors import TrackingError
from pbdcell.tracking.model import PointerModel

DEFAULT_TOLERANCE_MM = 1.0


@dataclass(frozen=True)
class TipResult:
    """One frame's answer. Poses map pointer coordinates to mocap: p = R @ q + t (mm)."""

    ok: bool
    reason: str  # empty when ok
    tip_mm: np.ndarray | None = None  # (3,) tip-ball centre, mocap frame
    R_mocap_from_pointer: np.ndarray | None = None  # (3, 3), det +1
    t_mocap_mm: np.ndarray | None = None  # (3,) pointer origin in mocap
    residual_rms_mm: float = math.nan  # RMS marker misfit after the rigid fit
    max_distance_error_mm: float = math.nan  # worst |measured - model| pair distance
    quality: float = 0.0  # 1 = perfect, 0 = at the tolerance
    marker_indices: tuple[int, ...] = ()  # input row of each model marker
    candidates: int = 0  # marker assignments consistent with the model

    def orientation_xyzw(self) -> np.ndarray:
        """The pointer's orientation as a scalar-last quaternion."""
        from scipy.spatial.transform import Rotation

        if self.R_mocap_from_pointer is None:
            raise TrackingError("no orientation: the frame was rejected")
        return Rotation.from_matrix(self.R_mocap_from_pointer).as_quat()


def _rejected(reason: str, **fields) -> TipResult:
    return TipResult(ok=False, reason=reason, **fields)


def _visible_points(markers_mm) -> tuple[list[tuple[float, float, float]], list[int]]:
    array = np.asarray(markers_mm, dtype=float)
    if array.size == 0:
        return [], []
    if array.ndim != 2 or array.shape[1] != 3:
        raise TrackingError(f"markers must be an (N, 3) array of mm, got shape {array.shape}")
    points, rows = [], []
    for row, (x, y, z) in enumerate(array.tolist()):
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            points.append((x, y, z))
            rows.append(row)
    return points, rows


def _assignments(model_d: list[list[float]], dist: list[list[float]], tolerance: float):
    """Yield (assignment, sum of squared distance errors, worst error), one per way of
    mapping the model's markers onto distinct points with every pair distance in tolerance.
    """
    m, n = len(model_d), len(dist)
    chosen: list[int] = []

    def extend(sq_sum: float, worst: float):
        depth = len(chosen)
        if depth == m:
            yield tuple(chosen), sq_sum, worst
            return
        for k in range(n):
            if k in chosen:
                continue
            add_sq, add_worst, fits = 0.0, worst, True
            for a, j in enumerate(chosen):
                error = abs(dist[j][k] - model_d[a][depth])
                if error > tolerance:
                    fits = False
                    break
                add_sq += error * error
                add_worst = max(add_worst, error)
            if fits:
                chosen.append(k)
                yield from extend(sq_sum + add_sq, add_worst)
                chosen.pop()

    return extend(0.0, 0.0)


def _triangles(model_d: list[list[float]], dist: list[list[float]], tolerance: float) -> list:
    """`_assignments` for a three-marker model, unrolled (the common case, 120 Hz..1 kHz)."""
    d01, d02, d12 = model_d[0][1], model_d[0][2], model_d[1][2]
    n = len(dist)
    found = []
    for i in range(n):
        row_i = dist[i]
        for j in range(n):
            e01 = abs(row_i[j] - d01)
            if j == i or e01 > tolerance:
                continue
            row_j = dist[j]
            for k in range(n):
                if k == i or k == j:
                    continue
                e02, e12 = abs(row_i[k] - d02), abs(row_j[k] - d12)
                if e02 <= tolerance and e12 <= tolerance:
                    found.append(((i, j, k), e01 * e01 + e02 * e02 + e12 * e12, max(e01, e02, e12)))
    return found


def _distance_matrix(points: list[tuple[float, float, float]]) -> list[list[float]]:
    n = len(points)
    dist = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            dist[i][j] = dist[j][i] = math.dist(points[i], points[j])
    return dist


def label_markers(
    model: PointerModel, points: list[tuple[float, float, float]], tolerance_mm: float
) -> tuple[tuple[int, ...] | None, float, int]:
    """Best assignment of model markers to `points` by pair distances.

    Returns (indices into points, or None; worst distance error; number of consistent
    assignments). Among several, the one with the least squared distance error wins.
    """
    dist = _distance_matrix(points)
    model_d = model.distances_mm.tolist()
    candidates = _triangles(model_d, dist, tolerance_mm) if len(model_d) == 3 else None
    if candidates is None:
        candidates = _assignments(model_d, dist, tolerance_mm)
    best, best_sq, best_worst, count = None, math.inf, math.nan, 0
    for assignment, sq_sum, worst in candidates:
        count += 1
        if sq_sum < best_sq:
            best, best_sq, best_worst = assignment, sq_sum, worst
    return best, best_worst, count


def model_distances_seen(model: PointerModel, points, tolerance_mm: float) -> int:
    """How many of the model's pair distances occur among `points` (for diagnostics)."""
    dist = _distance_matrix(points)
    n, m = len(points), model.marker_count
    measured = [dist[i][j] for i in range(n) for j in range(i + 1, n)]
    wanted = [model.distances_mm[a, b] for a in range(m) for b in range(a + 1, m)]
    return sum(any(abs(d - w) <= tolerance_mm for d in measured) for w in wanted)


def fit_rigid(model_points: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rotation and translation with measured ~ R @ model + t (Kabsch, det +1)."""
    model_centre = model_points.mean(axis=0)
    return _kabsch((model_points - model_centre).T, model_centre, measured)


def _kabsch(centred_model_T: np.ndarray, model_centre: np.ndarray, measured: np.ndarray):
    measured_centre = measured.mean(axis=0)
    # the model is centred, so centring the measured points too would add nothing to H
    u, _, vt = np.linalg.svd(centred_model_T @ measured)
    rotation = vt.T @ u.T
    (a, b, c), (d, e, f), (g, h, i) = rotation.tolist()
    if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0:
        vt[2] = -vt[2]  # the best orthogonal fit is a reflection: flip to a rotation
        rotation = vt.T @ u.T
    return rotation, measured_centre - rotation @ model_centre


def track(
    model: PointerModel,
    markers_mm,
    *,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    max_residual_mm: float | None = None,
) -> TipResult:
    """Find the pointer among `markers_mm` ((N, 3), mocap mm; NaN rows = not seen).

    `tolerance_mm` bounds each pair-distance error during labelling (about 4 sigma of
    the marker noise); `max_residual_mm` (default: the tolerance) bounds the RMS misfit
    of the rigid fit. Rejected frames have ok=False and say why.
    """
    points, rows = _visible_points(markers_mm)
    needed = model.marker_count
    if len(points) < needed:
        return _rejected(f"{len(points)} markers visible, the pointer needs {needed}")
    best, worst, count = label_markers(model, points, tolerance_mm)
    if best is None:
        seen = model_distances_seen(model, points, tolerance_mm)
        pairs = needed * (needed - 1) // 2
        return _rejected(
            f"no {needed} markers match the pointer's distances within {tolerance_mm} mm "
            f"({seen} of its {pairs} marker distances seen: a marker hidden, or not the pointer)"
        )
    measured = np.array([points[k] for k in best])
    rotation, translation = _kabsch(model.centred_markers_T, model.marker_centroid_mm, measured)
    misfit = measured - (model.markers_mm @ rotation.T + translation)
    residual = float(math.sqrt((misfit * misfit).sum() / needed))
    limit = tolerance_mm if max_residual_mm is None else max_residual_mm
    indices = tuple(rows[k] for k in best)
    if residual > limit:
        return _rejected(
            f"rigid fit residual {residual:.3f} mm exceeds {limit} mm",
            residual_rms_mm=residual,
            max_distance_error_mm=worst,
            marker_indices=indices,
            candidates=count,
        )
    return TipResult(
        ok=True,
        reason="",
        tip_mm=rotation @ model.tip_mm + translation,
        R_mocap_from_pointer=rotation,
        t_mocap_mm=translation,
        residual_rms_mm=residual,
        max_distance_error_mm=worst,
        quality=max(0.0, 1.0 - worst / tolerance_mm),
        marker_indices=indices,
        candidates=count,
    )
