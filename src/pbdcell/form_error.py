"""Form error: how far a programmed or executed path lies from the true seam.

The published cell measured it on a pen trace against a CMM-measured channel (median,
IQR, max of the displacement); here the truth is the seam's geometry.
"""
from __future__ import annotations

import numpy as np

from pbdcell.seams import Arc, Line, SeamPath


def planned_seam_paths(plan: dict) -> dict[str, SeamPath]:
    """Each seam's welding moves (process: true) as exact line/arc geometry, user frame mm."""
    paths: dict[str, list] = {}
    previous = None
    for move in plan["moves"]:
        end = np.asarray(move["to"], dtype=float)
        if move["process"] and previous is not None:
            element = (Arc(previous, np.asarray(move["via"], dtype=float), end) if move["type"] == "circular"
                       else Line(previous, end))
            paths.setdefault(move["seam"], []).append(element)
        previous = end
    return {seam: SeamPath(elements) for seam, elements in paths.items()}


def displacement_stats(distances_mm) -> dict:
    d = np.asarray(distances_mm, dtype=float)
    q1, median, q3 = np.percentile(d, [25, 50, 75])
    return {"median_mm": float(median), "iqr_mm": float(q3 - q1), "max_mm": float(d.max()),
            "rms_mm": float(np.sqrt(np.mean(d * d))), "samples": int(len(d))}


def path_form_error(path: SeamPath, truth: SeamPath, spacing_mm: float = 0.5) -> dict:
    """Displacement of points along `path` (every `spacing_mm`) from the true seam."""
    return displacement_stats(truth.distance_to(path.sample(spacing_mm)))
