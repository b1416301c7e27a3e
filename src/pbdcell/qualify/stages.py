"""One report section per stage of the cell, from arrays (simulated or recorded alike).

Each function takes the measurements of one stage and returns a JSON-able section:
`figures` (name -> figure dict, see `figures.figure`), `samples` and what was measured.
"""
from __future__ import annotations

from typing import Iterable

import numpy as np

from pbdcell.seams import SeamPath

from . import figures as fig


def pen_points(p_mm, process) -> np.ndarray:
    """The points of a sampled tool path where the torch is on, each torch-on stretch starting
    where it switched on: the sample before the first process sample is the move's start."""
    process = np.asarray(process, dtype=bool)
    on = process.copy()
    on[:-1] |= process[1:] & ~process[:-1]
    return np.asarray(p_mm, dtype=float)[on]


def tip_section(tip_mm, R_frame_from_axes=None, axes=("x", "y", "z"), *, axes_frame: str = "mocap",
                true_tip_mm=None) -> dict:
    """Tip repeatability of a pointer left on a fixed support: s_r per axis, and its
    trueness when the true tip position is known (simulation).

    `R_frame_from_axes` (columns = the reporting axes in the tip's frame) turns mocap
    deviations into e.g. the camera's x / y / depth, the axes the published cell quotes.
    """
    tip = np.asarray(tip_mm, dtype=float)
    tip = tip[np.all(np.isfinite(tip), axis=1)]
    R = np.eye(3) if R_frame_from_axes is None else np.asarray(R_frame_from_axes, dtype=float)
    section = {"axes": list(axes), "axes_frame": axes_frame, "samples": len(tip),
               "figures": fig.repeatability((tip - tip.mean(axis=0)) @ R, axes)}
    if true_tip_mm is not None:
        section["trueness"] = fig.trueness(tip @ R, np.asarray(true_tip_mm, dtype=float) @ R, axes)
    return section


def _predicted_calibration(uncertainties: list[dict]) -> dict:
    """The fits' own (information-matrix) sigmas, RMS over the acquisitions: the bound."""
    cov = np.array([u["origin_covariance_mocap_mm2"] for u in uncertainties])
    n = len(uncertainties)
    origin = np.sqrt(np.mean(np.diagonal(cov, axis1=1, axis2=2), axis=0))
    x_angle = np.sqrt(np.mean([u["axis_angle_sigma_deg"]["x"] ** 2 for u in uncertainties]))
    transverse = np.sqrt(np.mean([u["transverse_at_1m_mm"]["x"] ** 2 for u in uncertainties]))
    iso = "Cramer-Rao bound at each fit (information matrix, measured noise), RMS over acquisitions"
    out = {f"origin_sigma_{axis}": fig.figure(s, "mm", n, iso) for axis, s in zip("xyz", origin)}
    out["x_angle_rms"] = fig.figure(x_angle, "deg", n, iso)
    out["transverse_at_1m_rms"] = fig.figure(transverse, "mm", n, iso)
    return out


def calibration_section(origins_mm, rotations, uncertainties: list[dict] | None = None, *,
                        true_origin_mm=None, true_rotation=None) -> dict:
    """Calibration repeatability over N acquisitions (mocap axes), against the bound and,
    when it is known (simulation), the true frame."""
    origins = np.asarray(origins_mm, dtype=float)
    rotations = np.asarray(rotations, dtype=float)
    section = {"acquisitions": len(origins), "axes_frame": "mocap",
               "figures": fig.frame_repeatability(origins, rotations)}
    x_axes = rotations[:, :, 0]
    mean_x = x_axes.mean(axis=0) / np.linalg.norm(x_axes.mean(axis=0))
    angles = np.degrees(np.arctan2(np.linalg.norm(np.cross(x_axes, mean_x), axis=1), x_axes @ mean_x))
    section["figures"]["x_angle_rms"] = fig.figure(np.sqrt(np.sum(angles**2) / (len(angles) - 1)), "deg",
                                                   len(angles), "RMS angle of the X axis from the mean X axis")
    if uncertainties:
        section["bound"] = _predicted_calibration(uncertainties)
    if true_origin_mm is not None:
        section["trueness"] = fig.frame_trueness(origins, rotations, true_origin_mm, true_rotation)
    section["raw"] = {"origin_deviation_mm": (origins - origins.mean(axis=0)).tolist(), "x_angle_deg": angles.tolist()}
    return section


def approximation_section(deviations: list[dict], move_counts: list[int], tolerance_mm: float) -> dict:
    """Program path vs smoothed demonstration, over every seam planned."""
    maxima = [d["max"]["value"] for d in deviations]
    rms = [d["rms"]["value"] for d in deviations]
    n = len(deviations)
    return {"seams": n, "tolerance_mm": tolerance_mm, "figures": {
        "max": fig.figure(max(maxima), "mm", n, "largest two-sided deviation, program vs smoothed demonstration"),
        "max_median": fig.figure(np.median(maxima), "mm", n, "median over seams of the two-sided deviation"),
        "rms_median": fig.figure(np.median(rms), "mm", n, "median over seams of the RMS deviation"),
        "moves_median": fig.figure(np.median(move_counts), "moves", n, "robot motions per seam, median"),
        "moves_max": fig.figure(max(move_counts), "moves", n, "robot motions per seam, max"),
    }}


def execution_section(reference: SeamPath, traces: list[np.ndarray], groups: list[int] | None = None) -> dict:
    """Form error of executed programs (pen traces) against the known seam, pooled over runs,
    ISO 9283 AT / RT over the runs, and ISO 5725 reproducibility across `groups` (e.g. the
    calibration each run was planned with) of each run's median displacement."""
    distances = [reference.distance_to(trace) for trace in traces]
    pooled = np.concatenate(distances)
    section = {"runs": len(traces), "points": int(len(pooled)),
               "figures": fig.error_distribution(pooled, "mm", "form error (displacement from the seam)")}
    if len(traces) >= 2:
        section["path"] = fig.path_accuracy_repeatability(reference, traces)
        # where the torch switches on and off: ISO 9283 pose accuracy and repeatability
        section["seam_start"] = fig.pose_accuracy_repeatability([t[0] for t in traces], reference.start)
        section["seam_end"] = fig.pose_accuracy_repeatability([t[-1] for t in traces], reference.end)
    if groups is not None:
        medians = np.array([np.median(d) for d in distances])
        labels = np.asarray(groups)
        try:
            section["reproducibility"] = fig.reproducibility([medians[labels == g] for g in np.unique(labels)])
        except fig.FigureError as error:
            section["reproducibility_missing"] = str(error)
    section["raw"] = {"run_median_mm": [float(np.median(d)) for d in distances]}
    return section


SHARED_KEYS = ("median", "iqr", "max")


def shared_calibration_section(reference: SeamPath, campaigns: Iterable[tuple[int, list[np.ndarray]]]) -> dict:
    """The form error as a campaign that calibrates once and then demonstrates repeatedly reads it:
    `campaigns` (calibration, the traces of its runs). Per campaign its median / IQR / max (pooled over
    its runs); `figures` the median of each over the campaigns, with their lowest and highest (the
    spread of what one such campaign finds)."""
    read, runs = [], 0
    for calibration, traces in campaigns:
        if not traces:
            continue
        e = fig.error_distribution(np.concatenate([reference.distance_to(t) for t in traces]), "mm", "form error")
        read.append({"calibration": int(calibration), "runs": len(traces), **{k: e[k]["value"] for k in SHARED_KEYS}})
        runs += len(traces)
    n = len(read)
    figures = {k: fig.figure(np.median([c[k] for c in read]), "mm", n,
                             f"form error {k}, one calibration shared by a campaign's runs: median over {n} campaigns",
                             low=min(c[k] for c in read), high=max(c[k] for c in read))
               for k in SHARED_KEYS}
    return {"runs": runs, "campaigns": read, "figures": figures}
