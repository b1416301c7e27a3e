"""How marker noise becomes tip noise (target registration error)."""
from __future__ import annotations

import numpy as np

from pbdcell.tracking.tracker import fit_rigid


def tre_rms_mm(markers_mm, tip_mm, fle_rms_mm: float) -> float:
    """Expected RMS tip error for i.i.d. isotropic marker noise of 3-D RMS `fle_rms_mm`.

    Fitzpatrick, West & Maurer 1998: TRE^2 = FLE^2/N (1 + 1/3 sum_k d_k^2 / f_k^2), with
    d_k the tip's and f_k the markers' RMS distance from principal axis k of the markers.
    """
    markers = np.asarray(markers_mm, dtype=float)
    centre = markers.mean(axis=0)
    centred = markers - centre
    _, _, axes = np.linalg.svd(centred)
    tip = np.asarray(tip_mm, dtype=float) - centre
    ratio = 0.0
    for axis in axes:
        # squared distance from the axis = |v|^2 - (v . axis)^2
        d2 = tip @ tip - (tip @ axis) ** 2
        f2 = np.mean((centred**2).sum(axis=1) - (centred @ axis) ** 2)
        ratio += d2 / f2
    return float(np.sqrt(fle_rms_mm**2 / len(markers) * (1.0 + ratio / 3.0)))


def tip_jacobian(markers_mm, tip_mm, rotation, step_mm: float = 1e-4) -> np.ndarray:
    """d(tip)/d(marker coordinates), (3, 3*M), for the pointer in pose `rotation`.

    Columns are ordered marker by marker, x y z in the frame the markers are expressed
    in after rotation (the same frame as the tip). Central differences of the actual fit.
    """
    model = np.asarray(markers_mm, dtype=float)
    tip = np.asarray(tip_mm, dtype=float)
    measured = model @ np.asarray(rotation).T
    columns = []
    for index in range(measured.size):
        shifted = []
        for sign in (1.0, -1.0):
            moved = measured.copy().reshape(-1)
            moved[index] += sign * step_mm
            r, t = fit_rigid(model, moved.reshape(-1, 3))
            shifted.append(r @ tip + t)
        columns.append((shifted[0] - shifted[1]) / (2 * step_mm))
    return np.array(columns).T
