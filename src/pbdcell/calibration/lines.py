"""Total-least-squares line and plane fits, and the robust line fit that rejects lift-offs.

Plain numpy in, plain numbers out. Distances are orthogonal (TLS), the right criterion for
isotropic noise on the tip position (algorithms.md section 4).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# median of a 2-D isotropic Gaussian's radius (Rayleigh) in units of its per-axis sigma
_RAYLEIGH_MEDIAN = float(np.sqrt(2.0 * np.log(2.0)))


@dataclass(frozen=True)
class Line:
    """A line through `centre` along the unit vector `direction` (sign arbitrary unless stated)."""

    centre: np.ndarray
    direction: np.ndarray

    def abscissa(self, points: np.ndarray) -> np.ndarray:
        return (points - self.centre) @ self.direction

    def distances(self, points: np.ndarray) -> np.ndarray:
        offsets = points - self.centre
        lateral = offsets - np.outer(offsets @ self.direction, self.direction)
        return np.linalg.norm(lateral, axis=1)


def _principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, eigenvalues (ascending) and eigenvectors (columns) of the scatter matrix."""
    centre = points.mean(axis=0)
    offsets = points - centre
    eigenvalues, eigenvectors = np.linalg.eigh(offsets.T @ offsets)
    return centre, eigenvalues, eigenvectors


def fit_line(points: np.ndarray) -> Line:
    centre, _, axes = _principal_axes(points)
    return Line(centre, axes[:, 2])


def fit_plane_normal(points: np.ndarray) -> np.ndarray:
    """Unit normal of the TLS plane (sign arbitrary)."""
    _, _, axes = _principal_axes(points)
    return axes[:, 0]


def closest_approach(a: Line, b: Line) -> tuple[np.ndarray, float]:
    """Midpoint of the common perpendicular of two lines, and its length (the skew distance)."""
    w = a.centre - b.centre
    bb = a.direction @ b.direction
    denominator = 1.0 - bb * bb
    if denominator < 1e-12:
        raise ValueError("parallel lines have no single closest point")
    d, e = a.direction @ w, b.direction @ w
    s = (bb * e - d) / denominator
    t = (e - bb * d) / denominator
    on_a, on_b = a.centre + s * a.direction, b.centre + t * b.direction
    return 0.5 * (on_a + on_b), float(np.linalg.norm(on_a - on_b))


def noise_sigma_from_line(distances: np.ndarray) -> float:
    """Per-axis noise sigma from the orthogonal distances to a fitted line (4 fitted dof)."""
    dof = max(2 * distances.size - 4, 1)
    return float(np.sqrt(np.sum(distances**2) / dof))


@dataclass(frozen=True)
class RobustLineFit:
    line: Line
    inliers: np.ndarray  # boolean mask over the input points
    sigma_mm: float  # per-axis noise of the inliers


def fit_line_robust(points: np.ndarray, *, reject_k: float = 4.5, max_rounds: int = 10) -> RobustLineFit:
    """TLS line that drops points farther than `reject_k` robust sigmas from it, refitting until stable.

    The scale comes from the median distance, so up to half the points may be off the line
    (a ball lifting off the edge) without dragging the threshold with them.
    """
    inliers = np.ones(len(points), dtype=bool)
    for _ in range(max_rounds):
        line = fit_line(points[inliers])
        distances = line.distances(points)
        scale = max(float(np.median(distances[inliers])) / _RAYLEIGH_MEDIAN, 1e-9)
        updated = distances <= reject_k * scale
        if updated.sum() < 2 or np.array_equal(updated, inliers):
            break
        inliers = updated
    line = fit_line(points[inliers])
    return RobustLineFit(line, inliers, noise_sigma_from_line(line.distances(points[inliers])))
