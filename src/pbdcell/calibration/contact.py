"""A contact model for the edge traces: the ball can leave the faces, never enter them.

On a real cell the operator's hand lets the ball drift off the cuboid's face (slack lateral
force) or lifts it off the dihedral in bursts; those points all lie on the *outer* side of the
true ball-centre line (away from the face, above the table), never inside. A symmetric fit
averages them in and moves the frame outwards. `fit_user_frame_seated` fits, then keeps only
the points seated on both faces (within a few noise sigmas of the inner envelope in the fitted
frame), and refits, until the seated points stop changing. One stroke per edge mostly off its
seat has an envelope off the seat too; several strokes per edge, pooled, leave every stretch of
the edge some seated points (tests/calibration/test_contact.py). Pure: arrays in, a `UserFrameFit` out.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .errors import CalibrationError
from .fit import fit_user_frame
from .result import UserFrameFit

SEATED_K = 3.0      # a point is seated within this many noise sigmas of the envelope
ENVELOPE_PCT = 10.0  # the envelope: this percentile of the outward offsets
MIN_KEPT = 0.15      # keep at least this share of each trace


def _outward(points, corner, R, edge: str, radius_mm: float, height_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """(along (n,), offsets (n, 2)): position along the edge and offsets of the ball centres from
    the fitted seat line, away from the face and above the table."""
    local = (np.asarray(points, float) - corner) @ R  # user axes, origin at the fitted Orig
    if edge == "x":
        return local[:, 0], np.column_stack([-local[:, 1] - radius_mm, local[:, 2] + height_mm - radius_mm])
    return local[:, 1], np.column_stack([-local[:, 0] - radius_mm, local[:, 2] + height_mm - radius_mm])


def seated(along: np.ndarray, offsets: np.ndarray, sigma_mm: float) -> np.ndarray:
    """Mask of points within SEATED_K sigmas of the inner envelope on both offsets.

    The envelope is flat in the fitted frame: a gap growing steadily along a stroke looks
    exactly like a tilted seat on that edge alone, and only the square corner (the other edge)
    tells them apart, so the frame, not this edge, sets the seat's direction. `along` (the
    position along the edge) is where a trace mostly off its seat keeps its lowest points."""
    keep = np.ones(len(offsets), dtype=bool)
    for k in range(offsets.shape[1]):
        keep &= offsets[:, k] <= np.percentile(offsets[:, k], ENVELOPE_PCT) + SEATED_K * sigma_mm
    if keep.mean() < MIN_KEPT:  # a trace mostly off its seat: keep the lowest share instead
        score = offsets.max(axis=1)
        keep = score <= np.quantile(score, MIN_KEPT)
    return keep


def fit_user_frame_seated(x_line, y_line, *, tip_radius: float = 0.0, cuboid_height: float = 0.0,
                          noise_sigma_mm: float = 0.05, iterations: int = 20, **options) -> UserFrameFit:
    """`fit_user_frame` (optimal) on the points seated in the dihedral only.

    noise_sigma_mm: the tip's noise on the edges (the seated points' spread about the seat);
    the envelope is taken from the traces themselves. Raises CalibrationError as the fit does.
    """
    x_points, y_points = np.asarray(x_line, float), np.asarray(y_line, float)
    if x_points.ndim != 2 or y_points.ndim != 2:
        raise CalibrationError("x_line and y_line must be (N, 3) arrays of tip positions (mm)")
    common = dict(tip_radius=tip_radius, cuboid_height=cuboid_height, method="optimal", **options)
    fit = fit_user_frame(x_points, y_points, **common)
    # the resting ends go once, with the first fit: seated points bunched at one end of a stroke
    # must not look like a rest to the refits
    d = fit.diagnostics
    x_points = x_points[d.x.trimmed_start:len(x_points) - d.x.trimmed_end]
    y_points = y_points[d.y.trimmed_start:len(y_points) - d.y.trimmed_end]
    common["trim_rest"] = False
    kept = None
    # a tilted first fit favours one end of each trace; each refit straightens it, until the
    # seated points no longer change
    for _ in range(iterations):
        corner = fit.origin_mocap_mm
        keep_x = seated(*_outward(x_points, corner, fit.R_mocap_from_user, "x", tip_radius, cuboid_height),
                        noise_sigma_mm)
        keep_y = seated(*_outward(y_points, corner, fit.R_mocap_from_user, "y", tip_radius, cuboid_height),
                        noise_sigma_mm)
        if kept is not None and np.array_equal(keep_x, kept[0]) and np.array_equal(keep_y, kept[1]):
            break
        kept = (keep_x, keep_y)
        try:
            fit = fit_user_frame(x_points[keep_x], y_points[keep_y], **common)
        except CalibrationError:
            break  # too few seated points left to fit: the last frame stands
    return replace(fit, method="seated")  # the frame says how it was fitted

