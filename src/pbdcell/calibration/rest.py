"""Where a stroke really moves: trimming the resting clouds at both ends, and arc-length binning.

A fixed frame rate piles up points while the pointer rests before and after the stroke.
Those points are not independent evidence (the same pose, the same systematic error), so
they are dropped rather than allowed to outweigh the moving part.
"""
from __future__ import annotations

import numpy as np


def _leading_rest_count(points: np.ndarray, radius_mm: float, min_rest_points: int) -> int:
    """How many leading points sit within `radius_mm` of the start cloud (0 if too few to be a rest)."""
    if len(points) < min_rest_points:
        return 0
    centre = np.median(points[:min_rest_points], axis=0)
    outside = np.linalg.norm(points - centre, axis=1) > radius_mm
    run = int(np.argmax(outside)) if outside.any() else len(points)
    return run if run >= min_rest_points else 0


def rest_radius_mm(sigma_mm: float, floor_mm: float) -> float:
    """Radius of a resting cloud: 5 per-axis sigmas holds all but ~1e-5 of its points."""
    return max(floor_mm, 5.0 * sigma_mm)


def moving_span(points: np.ndarray, *, radius_mm: float, min_rest_points: int) -> tuple[int, int]:
    """Index range [start, stop) of a time-ordered trace without its resting ends."""
    start = _leading_rest_count(points, radius_mm, min_rest_points)
    if start == len(points):
        return 0, 0
    stop = len(points) - _leading_rest_count(points[::-1], radius_mm, min_rest_points)
    return start, stop


def bin_by_abscissa(points: np.ndarray, abscissa: np.ndarray, bin_mm: float) -> np.ndarray:
    """One mean point per `bin_mm` of travel along the edge, so slow parts get no extra weight."""
    bins = np.floor((abscissa - abscissa.min()) / bin_mm).astype(int)
    labels, inverse = np.unique(bins, return_inverse=True)
    sums = np.zeros((len(labels), 3))
    np.add.at(sums, inverse, points)
    counts = np.bincount(inverse, minlength=len(labels))
    return sums / counts[:, None]
