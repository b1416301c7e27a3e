"""Approximate a smoothed path by as few lines and circular arcs as a tolerance allows.

The input is a densely sampled polyline (the smoothed demonstration of one seam, vertex
spacing well below the tolerance). The output primitives are `pbdcell.seams.Line` and
`Arc` joined end to end: each starts where the previous ended (continuous in position)
and both ends of every primitive are vertices of the input.

Why checking the vertices bounds the deviation everywhere: a primitive is accepted only
if every input vertex it covers is within `tolerance` of it. For a line, distance to a
segment is convex, so every point of every input edge is within the tolerance as well;
for an arc the distance can grow between two vertices by at most the sagitta
spacing^2 / (8 radius), which the arc test subtracts from its tolerance. Conversely the
input runs continuously from the primitive's start to its end while staying that close
to it, so its projection sweeps the whole primitive: every point of the primitive is
within the tolerance of the input too. `max_deviation` measures both directions
independently (it samples the primitives) and is what plans report.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from pbdcell.errors import PbdError
from pbdcell.seams import Arc, Line, SeamError

Primitive = Line | Arc

# Arcs flatter than this are lines to any robot; keeping them as arcs only costs precision.
MAX_ARC_RADIUS_MM = 1e5


# How much farther than the line an arc from the same start must reach to be chosen.
ARC_PREFERENCE = 1.25


class FittingError(PbdError):
    """A path or tolerance the fitter cannot work with."""


def _check_input(points: np.ndarray, tolerance_mm: float) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
        raise FittingError(f"a path to fit needs at least two 3-D points, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise FittingError("a path to fit must have finite coordinates")
    if not tolerance_mm > 0:
        raise FittingError(f"the tolerance must be positive, got {tolerance_mm!r} mm")
    return points


def _distinct(points: np.ndarray) -> np.ndarray:
    """Drop repeated vertices (a resting tip), which no primitive can start from."""
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], step > 1e-9])
    return points[keep]


def _line_deviation(points: np.ndarray) -> float:
    start, end = points[0], points[-1]
    chord = end - start
    length_sq = float(chord @ chord)
    along = np.clip((points - start) @ chord / length_sq, 0.0, 1.0)
    return float(np.max(np.linalg.norm(points - start - along[:, None] * chord, axis=1)))


def fit_arc_through_ends(points: np.ndarray) -> Arc | None:
    """The least-squares circle arc that starts at points[0] and ends at points[-1].

    Both ends are fixed (so consecutive primitives join); the plane of the arc contains
    the chord and is the best plane through the points; in that plane the centre lies on
    the chord's bisector, and its offset is the linear least-squares solution of the
    algebraic circle equation. None when the points give no arc (collinear, too flat).
    """
    start, end = points[0], points[-1]
    chord = end - start
    half_length = 0.5 * float(np.linalg.norm(chord))
    if half_length <= 1e-9 or len(points) < 3:
        return None
    u = chord / (2.0 * half_length)
    middle = 0.5 * (start + end)
    relative = points - middle
    across = relative - np.outer(relative @ u, u)  # components perpendicular to the chord
    # In the plane perpendicular to u, the best in-plane direction w is the principal
    # direction of `across`; the arc's normal is u x w.
    _, singular_values, vt = np.linalg.svd(across, full_matrices=False)
    if singular_values[0] <= 1e-12:
        return None
    w = vt[0] - (vt[0] @ u) * u
    w /= np.linalg.norm(w)
    a, b = relative @ u, relative @ w
    # |x - (middle + k w)|^2 = R^2 with R^2 = half_length^2 + k^2 is linear in k.
    g = a * a + b * b - half_length * half_length
    h = 2.0 * b
    k = float(g @ h / (h @ h))
    radius = float(np.hypot(half_length, k))
    if radius > MAX_ARC_RADIUS_MM:
        return None
    centre = middle + k * w
    # The via point: the circle point in the direction of the input's middle vertex.
    mid = relative[len(points) // 2]
    mid_in_plane = (mid @ u) * u + (mid @ w) * w - k * w
    norm = float(np.linalg.norm(mid_in_plane))
    if norm <= 1e-12:
        return None
    via = centre + radius * mid_in_plane / norm
    try:
        return Arc(start, via, end)
    except SeamError:
        return None


def _arc_fits(points: np.ndarray, tolerance_mm: float, max_sweep_rad: float) -> Arc | None:
    arc = fit_arc_through_ends(points)
    if arc is None or arc.sweep_rad > max_sweep_rad:
        return None
    spacing_sq = float(np.max(np.sum(np.diff(points, axis=0) ** 2, axis=1)))
    allowed = tolerance_mm - spacing_sq / (8.0 * arc.radius)
    if allowed <= 0 or float(np.max(arc.distance_to(points))) > allowed:
        return None
    return arc


def _farthest(fits, first: int, lowest: int, last: int) -> tuple[int, object]:
    """Largest end j in [lowest, last] for which fits(first, j) gives a primitive.

    Galloping from `lowest`, then bisection: O(log n) trials. Whether a primitive fits
    is nearly, not strictly, monotone in j, so the result is a good end, not always
    the farthest. (first, None) when even `lowest` does not fit.
    """
    best_j, best = first, None
    step, j, high = 8, lowest, None
    while True:
        candidate = fits(first, j)
        if candidate is None:
            high = j
            break
        best_j, best = j, candidate
        if j == last:
            return best_j, best
        j, step = min(j + step, last), step * 2
    low = best_j if best is not None else lowest - 1
    while high - low > 1:
        j = (low + high) // 2
        candidate = fits(first, j)
        if candidate is not None:
            best_j, best, low = j, candidate, j
        else:
            high = j
    return best_j, best


def fit_lines_and_arcs(points, tolerance_mm: float, *, arcs: bool = True,
                       max_arc_sweep_deg: float = 240.0) -> list[Primitive]:
    """Greedy line + arc approximation of the polyline `points` (N, 3) within `tolerance_mm`.

    From the current start, grow a line and (if `arcs`) an arc as far as each stays
    within the tolerance, keep the arc if it is at least ARC_PREFERENCE times as long as
    the line, else the line, and continue from its end.
    """
    points = _distinct(_check_input(points, tolerance_mm))
    if len(points) < 2:
        raise FittingError("a path to fit must move: all its points are the same")
    max_sweep = np.radians(max_arc_sweep_deg)

    def line_fits(i: int, j: int):
        if j == i + 1 or _line_deviation(points[i:j + 1]) <= tolerance_mm:
            return Line(points[i], points[j])
        return None

    def arc_fits(i: int, j: int):
        return _arc_fits(points[i:j + 1], tolerance_mm, max_sweep) if j >= i + 2 else None

    primitives: list[Primitive] = []
    last = len(points) - 1
    i = 0
    while i < last:
        j, primitive = _farthest(line_fits, i, i + 1, last)
        if arcs and j < last:
            # An arc is worth it only if it reaches clearly past the line: a flat arc
            # that barely outreaches a line would only blur where the seam starts to curve.
            j_arc, arc = _farthest(arc_fits, i, max(j + 1, i + 2), last)
            if arc is not None and arc.length >= ARC_PREFERENCE * primitive.length:
                j, primitive = j_arc, arc
        if primitive is None:  # only when j == i + 1 failed, which a line cannot
            raise FittingError(f"no primitive fits from vertex {i}")
        primitives.append(primitive)
        i = j
    return primitives


def rdp_indices(points, tolerance_mm: float) -> np.ndarray:
    """Ramer-Douglas-Peucker: indices of the vertices of a lines-only approximation.

    Every input point lies within `tolerance_mm` of the returned polyline.
    """
    points = _check_input(points, tolerance_mm)
    keep = np.zeros(len(points), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        first, last = stack.pop()
        if last - first < 2:
            continue
        inner = points[first:last + 1]
        chord = inner[-1] - inner[0]
        length_sq = float(chord @ chord)
        if length_sq <= 1e-18:
            distance = np.linalg.norm(inner - inner[0], axis=1)
        else:
            along = np.clip((inner - inner[0]) @ chord / length_sq, 0.0, 1.0)
            distance = np.linalg.norm(inner - inner[0] - along[:, None] * chord, axis=1)
        farthest = int(np.argmax(distance))
        if distance[farthest] > tolerance_mm:
            split = first + farthest
            keep[split] = True
            stack += [(first, split), (split, last)]
    return np.flatnonzero(keep)


def rdp_lines(points, tolerance_mm: float) -> list[Line]:
    """The RDP baseline as `Line` primitives (repeated vertices skipped)."""
    points = np.asarray(points, dtype=float)
    vertices = _distinct(points[rdp_indices(points, tolerance_mm)])
    return [Line(a, b) for a, b in zip(vertices, vertices[1:])]


def sample_primitives(primitives: list[Primitive], spacing_mm: float) -> np.ndarray:
    """Points along the primitives, at most `spacing_mm` apart, ends included."""
    chunks = []
    for primitive in primitives:
        count = max(int(np.ceil(primitive.length / spacing_mm)), 1) + 1
        chunks.append(primitive.points_at(np.linspace(0.0, primitive.length, count)))
    return np.concatenate(chunks)


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray, neighbours: int = 4) -> np.ndarray:
    """Distance of each point to the polyline, through the edges at its nearest vertices.

    Exact whenever the nearest edge touches one of the `neighbours` nearest vertices,
    which holds for a dense polyline; otherwise an upper bound.
    """
    polyline = _distinct(polyline)
    if len(polyline) == 1:
        return np.linalg.norm(points - polyline[0], axis=1)
    neighbours = min(neighbours, len(polyline))
    _, nearest = cKDTree(polyline).query(points, k=neighbours)
    nearest = nearest.reshape(len(points), -1)
    best = np.full(len(points), np.inf)
    for edge_start in (nearest - 1, nearest):
        edge_start = np.clip(edge_start, 0, len(polyline) - 2)
        a, b = polyline[edge_start], polyline[edge_start + 1]
        ab = b - a
        along = np.clip(np.einsum("nkd,nkd->nk", points[:, None] - a, ab)
                        / np.einsum("nkd,nkd->nk", ab, ab), 0.0, 1.0)
        gap = np.linalg.norm(points[:, None] - a - along[..., None] * ab, axis=2)
        best = np.minimum(best, gap.min(axis=1))
    return best


def max_deviation(primitives: list[Primitive], polyline, spacing_mm: float = 0.1) -> float:
    """Two-sided (Hausdorff) distance between the primitives and the polyline, mm.

    The primitives are sampled every `spacing_mm`, so the figure is exact to within
    about spacing^2 / (8 * radius).
    """
    polyline = np.asarray(polyline, dtype=float)
    from_path = np.min([p.distance_to(polyline) for p in primitives], axis=0)
    along = sample_primitives(primitives, spacing_mm)
    return float(max(from_path.max(), distance_to_polyline(along, polyline).max()))
