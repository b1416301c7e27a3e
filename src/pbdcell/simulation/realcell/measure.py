"""The bar measuring the pointer clamped in the robot's tool (for the robot-assisted methods).

The robot parks at commanded points of its user frame; `held.held_frames` gives the frames the
bar sees at each (the robot's errors, the mocap sources of the profile, this session's drift),
and the bar's mean tip over them is the measurement. Pure: seeds in, mean tips out.
"""
from __future__ import annotations

import numpy as np

from pbdcell.tracking.tracker import track

from .held import held_frames, held_rig
from .profile import CellProfile

PARK_S = 0.5  # the robot rests this long at each pose; the bar averages the frames


def robot_held_tips_mm(profile: CellProfile, commanded_user_mm, rng: np.random.Generator, *,
                       headings_rad=None, tcp_correction_mm=(0.0, 0.0, 0.0), rate_hz: float = 120.0,
                       drift_mm=None) -> tuple[np.ndarray, np.ndarray]:
    """(measured tips (K, 3) mocap, true tips (K, 3) user): the bar's mean tip at each parked pose."""
    rig = held_rig(profile)
    commanded = np.atleast_2d(np.asarray(commanded_user_mm, dtype=float))
    headings = np.zeros(len(commanded)) if headings_rad is None else np.asarray(headings_rad, dtype=float)
    frames = max(3, int(PARK_S * rate_hz))
    measured, truth = [], []
    for point, heading in zip(commanded, headings):
        held = held_frames(profile, point, float(heading), rng, drift_mm=drift_mm, frames=frames, rate_hz=rate_hz,
                           tcp_correction_mm=tcp_correction_mm, rig=rig)
        tips = [r.tip_mm for r in (track(rig.model, frame) for frame in held.pointer_markers_mm) if r.ok]
        measured.append(np.mean(tips, axis=0))
        truth.append(held.tip_user_mm.mean(axis=0))
    return np.array(measured), np.array(truth)
