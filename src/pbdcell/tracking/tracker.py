"""Per-frame pointer tracking: find the pointer's markers, fit its pose, locate the tip.

The markers are labelled from pairwise distances alone (the model is scalene), so the
input may hold them in any order among ghosts and other objects' markers. The pose is
the least-squares rigid fit (Kabsch, rotations only). Frames that do not fit come back
with `ok=False` and a reason instead of an exception: at 120 Hz..1 kHz a bad frame is
normal, not an error.

The per-frame path runs in plain Python floats because numpy's per-call overhead
dominates on arrays of 3-10 points: a three-marker pointer needs no numpy call until its
result arrays are made (closed-form fit, see `_planar_fit`); larger models use one 3x3 SVD.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations, starmap
from typing import NamedTuple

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


class TipFit(NamedTuple):
    """`TipResult` in plain Python (lists of floats, no arrays): `track_fit`'s answer, for
    per-frame consumers that send it on as lists anyway (making arrays would cost more
    than anything else left on the path)."""

    ok: bool
    reason: str
    tip_mm: list | None = None
    R_mocap_from_pointer: list | None = None  # three rows
    t_mocap_mm: list | None = None
    residual_rms_mm: float = math.nan
    max_distance_error_mm: float = math.nan
    quality: float = 0.0
    marker_indices: tuple[int, ...] = ()
    candidates: int = 0


def _rejected(reason: str, **fields) -> TipFit:
    return TipFit(ok=False, reason=reason, **fields)


def _visible_points(markers_mm) -> tuple[list, list[int]]:
    points, rows, _ = _visible(markers_mm)
    return points, rows


def _visible(markers_mm) -> tuple[list, list[int], np.ndarray | None]:
    """The finite rows as plain floats, their row numbers, and as an array when the input was one."""
    if type(markers_mm) is np.ndarray and markers_mm.ndim == 2 and markers_mm.shape[1] == 3:
        # a frame from the bus (an (N, 3) view of its packed markers)
        if len(markers_mm) <= FEW_MARKERS:
            # the pointer alone, or nearly: the rows as floats, tested in Python (two numpy
            # reductions cost more than a dozen isfinite calls on a frame's cold path)
            points, rows = _finite_rows(markers_mm.tolist())
            return points, rows, None  # too few points for the array pair search (ARRAY_PAIRS_FROM)
        finite = np.isfinite(markers_mm).all(axis=1)
        if finite.all():
            return markers_mm.tolist(), list(range(len(markers_mm))), markers_mm
        visible = markers_mm[finite]
        return visible.tolist(), np.flatnonzero(finite).tolist(), visible
    points, rows = _visible_points_lists(markers_mm)
    return points, rows, None


FEW_MARKERS = 16


def _finite_rows(rows_xyz: list) -> tuple[list, list[int]]:
    isfinite = math.isfinite
    points, rows = [], []
    for row, point in enumerate(rows_xyz):
        x, y, z = point
        if isfinite(x) and isfinite(y) and isfinite(z):
            points.append(point)
            rows.append(row)
    return points, rows


def _visible_points_lists(markers_mm) -> tuple[list, list[int]]:
    if type(markers_mm) is list:
        # lists of floats (callers' own data): read them as they are (no numpy round trip).
        points, rows, isfinite = [], [], math.isfinite
        for row, marker in enumerate(markers_mm):
            if (type(marker) is not list and type(marker) is not tuple) or len(marker) != 3:
                return _visible_points_any(markers_mm)
            x, y, z = marker
            if type(x) is not float or type(y) is not float or type(z) is not float:
                return _visible_points_any(markers_mm)
            if isfinite(x) and isfinite(y) and isfinite(z):
                points.append(marker)
                rows.append(row)
        return points, rows
    return _visible_points_any(markers_mm)


def _visible_points_any(markers_mm) -> tuple[list, list[int]]:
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
    """`_assignments` for a three-marker model (the common case, 120 Hz..1 kHz)."""
    n = len(dist)
    return _triangles_from_pairs(
        model_d, _near_pairs(model_d, n, [dist[i][j] for i, j in combinations(range(n), 2)], tolerance), tolerance)


_INDEX_PAIRS: dict[int, list[tuple[int, int]]] = {}


def _index_pairs(n: int) -> list[tuple[int, int]]:
    """combinations(range(n), 2) as a list, made once per n."""
    pairs = _INDEX_PAIRS.get(n)
    if pairs is None:
        pairs = _INDEX_PAIRS[n] = list(combinations(range(n), 2))
    return pairs


def _side_range(model_d: list[list[float]], tolerance: float) -> tuple[float, float]:
    """Pair distances outside this range are near no side of a three-marker model."""
    d01, d02, d12 = model_d[0][1], model_d[0][2], model_d[1][2]
    slack = 2.0 * tolerance + 1e-9  # wider than the side test: a pair at its edge is never skipped by rounding
    return min(d01, d02, d12) - slack, max(d01, d02, d12) + slack


def _near_pairs(model_d: list[list[float]], n: int, pair_distances: list[float], tolerance: float) -> list:
    """(i, j, distance) of the pairs near a side; `pair_distances` follows combinations(range(n), 2).
    Most pairs (other objects, ghosts far off) are near no side: one comparison drops them."""
    lowest, highest = _side_range(model_d, tolerance)
    pairs = _index_pairs(n)
    return [(*pairs[index], d) for index, d in enumerate(pair_distances) if lowest <= d <= highest]


# From this many visible points on, the pair distances (n (n - 1) / 2 of them: 13,000 for a scene
# of 160 markers) are computed and screened as one numpy array; below, plain floats cost less.
ARRAY_PAIRS_FROM = 24
_PAIR_INDICES: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _near_pairs_array(model_d: list[list[float]], points: np.ndarray, tolerance: float) -> list:
    """`_near_pairs` of an (n, 3) array, vectorised: the same pairs in the same order."""
    n = len(points)
    rows = _PAIR_INDICES.get(n)
    if rows is None:
        rows = np.triu_indices(n, 1)  # combinations(range(n), 2) order
        if len(_PAIR_INDICES) < 64:
            _PAIR_INDICES[n] = rows
    lowest, highest = _side_range(model_d, tolerance)
    distances = np.sqrt(np.square(points[rows[0]] - points[rows[1]]).sum(axis=1))
    near = np.flatnonzero((distances >= lowest) & (distances <= highest))
    return list(zip(rows[0][near].tolist(), rows[1][near].tolist(), distances[near].tolist()))


def _triangles_from_pairs(model_d: list[list[float]], near: list, tolerance: float) -> list:
    """Every (i, j, k) with all three pair distances within tolerance of the model's sides,
    in the order `_assignments` finds them, from the pairs near a side ((i, j, distance), i < j,
    in combinations order).

    Each pair is compared with the three sides once; the search then only walks the few
    pairs that fit side 0-1 instead of every ordered triple.
    """
    d01, d02, d12 = model_d[0][1], model_d[0][2], model_d[1][2]
    # pairs near each side, value |error|: side 0-1 as (i, j, error) both ways round; side 0-2 as
    # {i: [(k, error), ...]} (k ascending: pairs come in combinations order); side 1-2 as {(j, k): error}
    fits01, fits02, fits12 = [], {}, {}
    for i, j, d in near:
        error = abs(d - d01)
        if error <= tolerance:
            fits01 += ((i, j, error), (j, i, error))
        error = abs(d - d02)
        if error <= tolerance:
            fits02.setdefault(i, []).append((j, error))
            fits02.setdefault(j, []).append((i, error))
        error = abs(d - d12)
        if error <= tolerance:
            fits12[i, j] = fits12[j, i] = error
    found = []
    if not fits02 or not fits12:
        return found
    fits01.sort()
    for i, j, e01 in fits01:
        for k, e02 in fits02.get(i, ()):
            e12 = fits12.get((j, k))
            if e12 is not None:
                found.append(((i, j, k), e01 * e01 + e02 * e02 + e12 * e12, max(e01, e02, e12)))
    return found


def _distance_matrix(points: list) -> list[list[float]]:
    n, dist_between = len(points), math.dist
    dist = [[0.0] * n for _ in range(n)]
    for i in range(n):
        point, row_i = points[i], dist[i]
        for j in range(i + 1, n):
            row_i[j] = dist[j][i] = dist_between(point, points[j])
    return dist


def label_markers(
    model: PointerModel, points: list[tuple[float, float, float]], tolerance_mm: float, array: np.ndarray | None = None
) -> tuple[tuple[int, ...] | None, float, int]:
    """Best assignment of model markers to `points` by pair distances (`array`: the same
    points as an (n, 3) array, if the caller has it).

    Returns (indices into points, or None; worst distance error; number of consistent
    assignments). Among several, the one with the least squared distance error wins.
    """
    model_d = model.distances_list
    if len(model_d) == 3:
        if len(points) >= ARRAY_PAIRS_FROM:
            near = _near_pairs_array(model_d, np.asarray(points, dtype=float) if array is None else array,
                                     tolerance_mm)
        else:
            near = _near_pairs(model_d, len(points), list(starmap(math.dist, combinations(points, 2))),
                               tolerance_mm)
        candidates = _triangles_from_pairs(model_d, near, tolerance_mm)
    else:
        candidates = _assignments(model_d, _distance_matrix(points), tolerance_mm)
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
    model_points, measured = np.asarray(model_points, dtype=float), np.asarray(measured, dtype=float)
    if model_points.shape != measured.shape or model_points.ndim != 2 or model_points.shape[1] != 3:
        raise TrackingError(f"fit_rigid needs two (M, 3) arrays, got {model_points.shape} and {measured.shape}")
    model_centre = model_points.mean(axis=0)
    rotation, translation = _kabsch((model_points - model_centre).tolist(), model_centre.tolist(), measured.tolist())
    return np.array(rotation), np.array(translation)


def _kabsch(centred_model: list, model_centre: list, measured: list) -> tuple[list, list]:
    """Kabsch in plain floats: measured[a] ~ R @ (centred_model[a] + model_centre) + t.

    Returns (R as 3 rows, t). Only the 3x3 SVD goes to numpy: on a few points numpy's
    per-call overhead costs more than the arithmetic.
    """
    cx, cy, cz = _centroid(measured)
    # cross-covariance H = sum_a q_a (p_a - c)^T, q_a the centred model marker
    h00 = h01 = h02 = h10 = h11 = h12 = h20 = h21 = h22 = 0.0
    for (qx, qy, qz), (px, py, pz) in zip(centred_model, measured):
        px, py, pz = px - cx, py - cy, pz - cz
        h00 += qx * px
        h01 += qx * py
        h02 += qx * pz
        h10 += qy * px
        h11 += qy * py
        h12 += qy * pz
        h20 += qz * px
        h21 += qz * py
        h22 += qz * pz
    u, _, vt = np.linalg.svd([[h00, h01, h02], [h10, h11, h12], [h20, h21, h22]])
    (u00, u01, u02), (u10, u11, u12), (u20, u21, u22) = u.tolist()
    (v00, v01, v02), (v10, v11, v12), (v20, v21, v22) = vt.tolist()
    # R = V @ U^T, i.e. R[i][j] = sum_k vt[k][i] * u[j][k]
    r00 = v00 * u00 + v10 * u01 + v20 * u02
    r01 = v00 * u10 + v10 * u11 + v20 * u12
    r02 = v00 * u20 + v10 * u21 + v20 * u22
    r10 = v01 * u00 + v11 * u01 + v21 * u02
    r11 = v01 * u10 + v11 * u11 + v21 * u12
    r12 = v01 * u20 + v11 * u21 + v21 * u22
    r20 = v02 * u00 + v12 * u01 + v22 * u02
    r21 = v02 * u10 + v12 * u11 + v22 * u12
    r22 = v02 * u20 + v12 * u21 + v22 * u22
    if r00 * (r11 * r22 - r12 * r21) - r01 * (r10 * r22 - r12 * r20) + r02 * (r10 * r21 - r11 * r20) < 0:
        # the best orthogonal fit is a reflection: flip the last singular vector to get the best rotation,
        # R - 2 * vt[2] (x) u[:, 2]
        r00 -= 2.0 * v20 * u02
        r01 -= 2.0 * v20 * u12
        r02 -= 2.0 * v20 * u22
        r10 -= 2.0 * v21 * u02
        r11 -= 2.0 * v21 * u12
        r12 -= 2.0 * v21 * u22
        r20 -= 2.0 * v22 * u02
        r21 -= 2.0 * v22 * u12
        r22 -= 2.0 * v22 * u22
    rotation = [[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]]
    return rotation, _translation(rotation, model_centre, (cx, cy, cz))


def _planar_fit(plane_coordinates: list, plane_axes: list, model_centre: list, measured: list):
    """The Kabsch rotation for a planar marker set (three markers), in closed form; None if degenerate.

    The least-squares rotation maximises sum_a p_a . R q_a (p, q centred). With q_a = alpha_a e1 +
    beta_a e2 that is a . f1 + b . f2 for a = sum alpha_a p_a, b = sum beta_a p_a and the images
    f1 = R e1, f2 = R e2: an orthogonal Procrustes problem in the plane of a and b, solved
    exactly below (f3 = f1 x f2 makes R proper, so no reflection can come out). It is the same
    optimum the SVD finds, without the SVD's numpy call (the costliest step of a frame).
    """
    cx, cy, cz = _centroid(measured)
    ax = ay = az = bx = by = bz = 0.0
    for (alpha, beta), (px, py, pz) in zip(plane_coordinates, measured):
        px, py, pz = px - cx, py - cy, pz - cz
        ax += alpha * px
        ay += alpha * py
        az += alpha * pz
        bx += beta * px
        by += beta * py
        bz += beta * pz
    a_norm = math.sqrt(ax * ax + ay * ay + az * az)
    if a_norm == 0.0:
        return None
    g1x, g1y, g1z = ax / a_norm, ay / a_norm, az / a_norm  # a = (a_norm, 0) on in-plane axes g1, g2
    b_along = bx * g1x + by * g1y + bz * g1z
    wx, wy, wz = bx - b_along * g1x, by - b_along * g1y, bz - b_along * g1z
    b_across = math.sqrt(wx * wx + wy * wy + wz * wz)  # b = (b_along, b_across), b_across >= 0
    if b_across <= 1e-6 * a_norm:
        return None  # measured points (nearly) collinear: no well-defined in-plane fit, leave it to the SVD
    g2x, g2y, g2z = wx / b_across, wy / b_across, wz / b_across
    # maximise (a_norm + b_across) cos(theta) - b_along sin(theta): f1 = (cos, sin), f2 = (-sin, cos) on g1, g2
    radius = math.hypot(a_norm + b_across, b_along)
    cos, sin = (a_norm + b_across) / radius, -b_along / radius
    f1x, f1y, f1z = cos * g1x + sin * g2x, cos * g1y + sin * g2y, cos * g1z + sin * g2z
    f2x, f2y, f2z = cos * g2x - sin * g1x, cos * g2y - sin * g1y, cos * g2z - sin * g1z
    f3x, f3y, f3z = f1y * f2z - f1z * f2y, f1z * f2x - f1x * f2z, f1x * f2y - f1y * f2x
    (e1x, e1y, e1z), (e2x, e2y, e2z), (nx, ny, nz) = plane_axes
    # R = f1 e1^T + f2 e2^T + f3 n^T
    rotation = [
        [f1x * e1x + f2x * e2x + f3x * nx, f1x * e1y + f2x * e2y + f3x * ny, f1x * e1z + f2x * e2z + f3x * nz],
        [f1y * e1x + f2y * e2x + f3y * nx, f1y * e1y + f2y * e2y + f3y * ny, f1y * e1z + f2y * e2z + f3y * nz],
        [f1z * e1x + f2z * e2x + f3z * nx, f1z * e1y + f2z * e2y + f3z * ny, f1z * e1z + f2z * e2z + f3z * nz],
    ]
    return rotation, _translation(rotation, model_centre, (cx, cy, cz))


def _centroid(points: list) -> tuple[float, float, float]:
    count = len(points)
    return (sum(p[0] for p in points) / count, sum(p[1] for p in points) / count,
            sum(p[2] for p in points) / count)


def _rotated(rotation: list, point) -> list:
    """R @ point, R as three rows."""
    x, y, z = point
    return [r0 * x + r1 * y + r2 * z for r0, r1, r2 in rotation]


def _translation(rotation: list, model_centre: list, measured_centre) -> list:
    """t such that the model's centre lands on the measured one: c - R @ m."""
    return [c - r for c, r in zip(measured_centre, _rotated(rotation, model_centre))]


def _rms_misfit(rotation: list, translation: list, model_markers: list, measured: list) -> float:
    """RMS of measured - (R @ model + t) over the markers."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation
    tx, ty, tz = translation
    total = 0.0
    for (qx, qy, qz), (px, py, pz) in zip(model_markers, measured):
        dx = px - (r00 * qx + r01 * qy + r02 * qz + tx)
        dy = py - (r10 * qx + r11 * qy + r12 * qz + ty)
        dz = pz - (r20 * qx + r21 * qy + r22 * qz + tz)
        total += dx * dx + dy * dy + dz * dz
    return math.sqrt(total / len(measured))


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
    fit = track_fit(model, markers_mm, tolerance_mm=tolerance_mm, max_residual_mm=max_residual_mm)
    if fit.tip_mm is None:
        return TipResult(ok=fit.ok, reason=fit.reason, residual_rms_mm=fit.residual_rms_mm,
                         max_distance_error_mm=fit.max_distance_error_mm, marker_indices=fit.marker_indices,
                         candidates=fit.candidates)
    return TipResult(
        ok=True,
        reason="",
        tip_mm=np.array(fit.tip_mm),
        R_mocap_from_pointer=np.array(fit.R_mocap_from_pointer),
        t_mocap_mm=np.array(fit.t_mocap_mm),
        residual_rms_mm=fit.residual_rms_mm,
        max_distance_error_mm=fit.max_distance_error_mm,
        quality=fit.quality,
        marker_indices=fit.marker_indices,
        candidates=fit.candidates,
    )


def track_fit(
    model: PointerModel,
    markers_mm,
    *,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    max_residual_mm: float | None = None,
) -> TipFit:
    """`track` with the answer in plain lists (`TipFit`): the tracker service's per-frame call."""
    points, rows, array = _visible(markers_mm)
    needed = model.marker_count
    if len(points) < needed:
        return _rejected(f"{len(points)} markers visible, the pointer needs {needed}")
    best, worst, count = label_markers(model, points, tolerance_mm, array)
    if best is None:
        seen = model_distances_seen(model, points, tolerance_mm)
        pairs = needed * (needed - 1) // 2
        return _rejected(
            f"no {needed} markers match the pointer's distances within {tolerance_mm} mm "
            f"({seen} of its {pairs} marker distances seen: a marker hidden, or not the pointer)"
        )
    measured = [points[k] for k in best]
    fit = None
    if model.plane_coordinates_list is not None:
        fit = _planar_fit(model.plane_coordinates_list, model.plane_axes_list, model.marker_centroid_list, measured)
    if fit is None:
        fit = _kabsch(model.centred_markers_list, model.marker_centroid_list, measured)
    rotation, translation = fit
    residual = _rms_misfit(rotation, translation, model.markers_list, measured)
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
    tip = [r + t for r, t in zip(_rotated(rotation, model.tip_list), translation)]
    return TipFit(
        ok=True,
        reason="",
        tip_mm=tip,
        R_mocap_from_pointer=rotation,
        t_mocap_mm=translation,
        residual_rms_mm=residual,
        max_distance_error_mm=worst,
        quality=max(0.0, 1.0 - worst / tolerance_mm),
        marker_indices=indices,
        candidates=count,
    )
