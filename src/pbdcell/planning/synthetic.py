"""Synthetic demonstrations with known truth, for tests and benchmarks.

A `DemoScript` is what the operator does, piece by piece, in the robot user frame:
move through the air, rest, trace a `SeamPath` at an uneven speed, slide, lift. `render`
turns it into what the tracker would publish: tip samples at the mocap rate in the
mocap frame, with mocap-like noise (anisotropic: the camera's depth axis is ten times
noisier) and occlusions. The script remembers when each seam was traced.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from pbdcell.seams import SeamPath

# Tip repeatability of the published cell (method.md): x, y and depth in the camera frame.
MOCAP_SIGMA_CAMERA_MM = (0.014, 0.015, 0.15)
# The camera bar looks down at the work about 36 deg from the vertical.
R_MOCAP_FROM_CAMERA = Rotation.from_euler("xz", [180 - 36, 20], degrees=True).as_matrix()


def _min_jerk(tau: np.ndarray) -> np.ndarray:
    return tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)


@dataclass(frozen=True)
class TracedSeam:
    """Truth about one traced seam: the path and when the tip was on it."""

    path: SeamPath
    t_start_s: float   # the tip leaves the seam start
    t_end_s: float     # the tip arrives at the seam end


class DemoScript:
    """An operator's demonstration as a sequence of timed pieces (user frame, mm, s)."""

    def __init__(self, start=(0.0, 0.0, 100.0), seed: int = 0):
        self._position = np.asarray(start, dtype=float)
        self._rng = np.random.default_rng(seed)
        self._pieces: list = []          # (t_start_s, duration_s, positions_at(tau in [0, 1)))
        self._seams: list[TracedSeam] = []
        self._duration = 0.0

    @property
    def position(self) -> np.ndarray:
        return self._position.copy()

    @property
    def duration_s(self) -> float:
        return self._duration

    @property
    def seams(self) -> list[TracedSeam]:
        return list(self._seams)

    def _add(self, duration_s: float, positions_at, end: np.ndarray) -> "DemoScript":
        self._pieces.append((self._duration, duration_s, positions_at))
        self._duration += duration_s
        self._position = np.asarray(end, dtype=float)
        return self

    def move_to(self, target, duration_s: float) -> "DemoScript":
        """A straight, smooth (minimum-jerk) motion, e.g. through the air."""
        start, end = self._position.copy(), np.asarray(target, dtype=float)
        return self._add(duration_s, lambda tau: start + _min_jerk(tau)[:, None] * (end - start), end)

    def rest(self, duration_s: float) -> "DemoScript":
        here = self._position.copy()
        return self._add(duration_s, lambda tau: np.broadcast_to(here, (len(tau), 3)), here)

    def lift(self, height_mm: float, duration_s: float = 0.8) -> "DemoScript":
        return self.move_to(self._position + [0.0, 0.0, height_mm], duration_s)

    def trace(self, path: SeamPath, speed_mm_s: float = 30.0, unevenness: float = 0.4,
              record: bool = True) -> "DemoScript":
        """Follow `path` from its start (the tip must be there) at an uneven speed.

        The speed starts and ends at zero and wobbles by +-`unevenness` of its mean in
        between, with a random phase: a real hand, not a robot.
        """
        duration = path.length / speed_mm_s
        fine = np.linspace(0.0, 1.0, 2001)
        cycles = max(duration / 3.0, 1.0)
        phase = self._rng.uniform(0, 2 * np.pi)
        wobble = 1.0 + unevenness * np.sin(2 * np.pi * cycles * fine + phase)
        ramp = np.clip(np.minimum(fine, 1 - fine) * duration / 0.3, 0, 1)  # 0.3 s to speed up
        speed = wobble * np.sin(0.5 * np.pi * ramp) ** 2
        s_fine = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]))])
        s_fine *= path.length / s_fine[-1]
        start_s = self._duration
        if record:
            self._seams.append(TracedSeam(path, start_s, start_s + duration))
        return self._add(duration, lambda tau: path.points_at(np.interp(tau, fine, s_fine)), path.end)

    def demonstrate(self, path: SeamPath, hover_mm: float = 60.0, rest_s: float = 0.8,
                    speed_mm_s: float = 30.0, unevenness: float = 0.4) -> "DemoScript":
        """The default gesture set: through the air to above the seam, down, rest, trace,
        rest, lift off."""
        above = path.start + [0.0, 0.0, hover_mm]
        distance = float(np.linalg.norm(above - self._position))
        self.move_to(above, max(0.6, distance / 200.0))
        self.move_to(path.start, 0.8)
        self.rest(rest_s)
        self.trace(path, speed_mm_s, unevenness)
        self.rest(rest_s)
        return self.lift(hover_mm)

    def positions_at(self, t_s: np.ndarray) -> np.ndarray:
        """True tip positions (N, 3) at times `t_s` (user frame, mm)."""
        t_s = np.asarray(t_s, dtype=float)
        out = np.broadcast_to(self._position, (len(t_s), 3)).copy()
        for start, duration, positions_at in self._pieces:
            inside = (t_s >= start) & (t_s < start + duration)
            if inside.any():
                out[inside] = positions_at((t_s[inside] - start) / duration)
        return out


@dataclass(frozen=True)
class Demonstration:
    t_s: np.ndarray           # (N,)
    tip_mocap_mm: np.ndarray  # (N, 3), NaN rows where occluded (unless dropped)
    tip_user_mm: np.ndarray   # (N, 3) truth, no noise
    origin_mocap_mm: np.ndarray
    R_mocap_from_user: np.ndarray
    seams: list[TracedSeam]

    def measured_user_mm(self) -> np.ndarray:
        """The noisy tip in the user frame (what the planner works on)."""
        return (self.tip_mocap_mm - self.origin_mocap_mm) @ self.R_mocap_from_user


DEFAULT_ORIGIN_MOCAP_MM = np.array([412.0, -87.5, 1390.0])
DEFAULT_R_MOCAP_FROM_USER = Rotation.from_euler("zyx", [30, -4, 2], degrees=True).as_matrix()


def render(script: DemoScript, *, rate_hz: float = 120.0, seed: int = 0,
           sigma_camera_mm=MOCAP_SIGMA_CAMERA_MM, R_mocap_from_camera=R_MOCAP_FROM_CAMERA,
           origin_mocap_mm=DEFAULT_ORIGIN_MOCAP_MM, R_mocap_from_user=DEFAULT_R_MOCAP_FROM_USER,
           occlusions: list[tuple[float, float]] = (), drop_occluded: bool = False,
           timestamp_jitter_s: float = 0.0) -> Demonstration:
    """Sample the script as the tracker would: mocap frame, noise, occlusions.

    `occlusions` are (t_start_s, duration_s) intervals without a tip: rows of NaN, or
    missing rows when `drop_occluded`.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(int(np.floor(script.duration_s * rate_hz)) + 1) / rate_hz
    if timestamp_jitter_s:
        t = t + rng.uniform(-timestamp_jitter_s, timestamp_jitter_s, len(t))
    truth_user = script.positions_at(t)
    R_user, origin = np.asarray(R_mocap_from_user, float), np.asarray(origin_mocap_mm, float)
    noise_camera = rng.normal(0.0, 1.0, (len(t), 3)) * np.asarray(sigma_camera_mm, float)
    tip_mocap = origin + truth_user @ R_user.T + noise_camera @ np.asarray(R_mocap_from_camera, float).T
    occluded = np.zeros(len(t), dtype=bool)
    for start, duration in occlusions:
        occluded |= (t >= start) & (t < start + duration)
    tip_mocap[occluded] = np.nan
    if drop_occluded:
        t, tip_mocap, truth_user = t[~occluded], tip_mocap[~occluded], truth_user[~occluded]
    return Demonstration(t, tip_mocap, truth_user, origin, R_user, script.seams)
