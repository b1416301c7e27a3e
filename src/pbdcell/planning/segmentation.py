"""Which stretches of a demonstration are seams (the gesture rules, and UI commands).

The default gestures (docs/planning.md has the full story): the pointer comes in through
the air, *rests* on the work, traces the seam, rests again and lifts off. So:

- the tip *rests* while its speed stays below `rest_speed_mm_s` for at least
  `min_rest_s` (faster blips shorter than `blip_s` are jitter and do not end a rest);
- the tip is *on the work* from when it comes within `contact_mm` of the work surface
  until it rises more than `lift_mm` above it (hysteresis: hovering near the surface
  does not chatter); an occlusion longer than `max_gap_s` also ends contact;
- a *seam* is one stay on the work that holds at least two rests: it runs from the first
  rest to the last one. Rests and slow passages in between do not split it, so a slow or
  uneven hand cannot cut a seam in two; a stroke that leaves the surface ends the stay,
  so a transfer can neither become a seam nor merge two;
- the *work surface* is the plane z = work_z_mm of the user frame (plates lie in its XY
  plane). Unless given, it is inferred from the rests: the lowest height at which at
  least two rests lie within `contact_mm` (a seam needs two), their median height.

Out-of-band commands (`SeamCommand`, from the UI) delimit seams explicitly: each
start..stop pair is a seam, and gesture seams overlapping it are replaced by it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Literal

import numpy as np

from pbdcell.errors import PbdError
from pbdcell.planning.smoothing import Track, smoothed_positions, velocities


class SegmentationError(PbdError):
    """Rules or commands that cannot be used."""


@dataclass(frozen=True)
class SegmentationRules:
    rest_speed_mm_s: float = 5.0      # slower than this, the tip rests
    min_rest_s: float = 0.5           # a rest lasts at least this long
    blip_s: float = 0.15              # shorter faster bursts do not end a rest
    speed_window_s: float = 0.2       # speed: local slope over this window
    contact_mm: float = 3.0           # this close above the work surface: on the work
    lift_mm: float = 6.0              # higher than this above it: lifted off
    max_gap_s: float = 0.5            # occlusions up to this long are bridged
    min_seam_length_mm: float = 5.0   # traces reaching less far from their start are not seams
    rest_keep_s: float = 0.25         # how much of its end rests a seam keeps (its end points)
    work_z_mm: float | None = None    # the work surface height; None: infer it from the rests
    gestures: bool = True             # False: only UI commands delimit seams

    def __post_init__(self) -> None:
        for name in ("rest_speed_mm_s", "min_rest_s", "speed_window_s", "contact_mm", "max_gap_s"):
            if not getattr(self, name) > 0:
                raise SegmentationError(f"segmentation rule {name} must be positive, got {getattr(self, name)!r}")
        if not self.lift_mm >= self.contact_mm:
            raise SegmentationError(f"lift_mm ({self.lift_mm}) must be at least contact_mm ({self.contact_mm})")


@dataclass(frozen=True)
class SeamCommand:
    """A UI command: start or stop the seam at demonstration time t_s."""

    t_s: float
    action: Literal["start", "stop"]


@dataclass(frozen=True)
class SeamSpan:
    t_start_s: float
    t_end_s: float
    source: Literal["gesture", "command"]


@dataclass(frozen=True)
class Segmentation:
    spans: list[SeamSpan]
    work_z_mm: float | None
    rests: list[tuple[float, float]]      # (t_start_s, t_end_s) of every rest found
    warnings: list[str] = field(default_factory=list)


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """[first, last] index pairs of the runs of True in `flags`."""
    padded = np.concatenate([[False], flags, [False]]).astype(np.int8)
    edges = np.diff(padded)
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def find_rests(track: Track, rules: SegmentationRules) -> list[tuple[int, int]]:
    """Grid index ranges where the tip rests."""
    speed = np.linalg.norm(velocities(track, rules.speed_window_s), axis=1)
    still = np.where(np.isfinite(speed), speed < rules.rest_speed_mm_s, False)
    blip = int(round(rules.blip_s / track.dt_s))
    moving_runs = _runs(~still & (track.run >= 0))
    for first, last in moving_runs:  # jitter: a short burst between two still stretches
        if last - first + 1 <= blip and first > 0 and last < len(still) - 1 \
                and still[first - 1] and still[last + 1]:
            still[first:last + 1] = True
    minimum = rules.min_rest_s / track.dt_s
    return [(a, b) for a, b in _runs(still) if b - a + 1 >= minimum]


def infer_work_z(rest_heights_mm: list[float], contact_mm: float) -> float | None:
    """The lowest height holding at least two rests within `contact_mm`: their median."""
    heights = np.sort(np.asarray(rest_heights_mm, dtype=float))
    for low in heights:
        close = heights[(heights >= low) & (heights <= low + contact_mm)]
        if len(close) >= 2:
            return float(np.median(close))
    return float(heights[0]) if len(heights) else None


def contact_intervals(height_mm: np.ndarray, rules: SegmentationRules) -> list[tuple[int, int]]:
    """Grid index ranges where the tip is on the work (hysteresis, NaN = not on it)."""
    on = np.zeros(len(height_mm), dtype=bool)
    state = False
    for index, h in enumerate(height_mm):
        if not np.isfinite(h):
            state = False
        elif state:
            state = h <= rules.lift_mm
        else:
            state = h <= rules.contact_mm
        on[index] = state
    return _runs(on)


def _command_spans(commands: Iterable[SeamCommand], t_end_s: float, warnings: list[str]) -> list[SeamSpan]:
    spans, open_at = [], None
    for command in sorted(commands, key=lambda c: c.t_s):
        if command.action not in ("start", "stop"):
            raise SegmentationError(f"a seam command is 'start' or 'stop', got {command.action!r}")
        if command.action == "start":
            if open_at is not None:
                warnings.append(f"seam start at t={command.t_s:.3f} s ignored: a seam is already started "
                                f"(t={open_at:.3f} s)")
            else:
                open_at = command.t_s
        elif open_at is None:
            warnings.append(f"seam stop at t={command.t_s:.3f} s ignored: no seam was started")
        else:
            spans.append(SeamSpan(open_at, command.t_s, "command"))
            open_at = None
    if open_at is not None:
        warnings.append(f"seam started at t={open_at:.3f} s was never stopped: it ends with the demonstration")
        spans.append(SeamSpan(open_at, t_end_s, "command"))
    return spans


def segment_track(track: Track, rules: SegmentationRules = SegmentationRules(),
                  commands: Iterable[SeamCommand] = ()) -> Segmentation:
    """Seam spans of a demonstration already on a uniform grid (user frame)."""
    warnings: list[str] = []
    t = track.t_s
    rests = find_rests(track, rules)
    # Heights from lightly smoothed positions, so that a single noisy frame is no lift.
    smooth = smoothed_positions(track, rules.speed_window_s)
    z = smooth[:, 2]
    rest_z = [float(np.nanmedian(z[a:b + 1])) for a, b in rests]
    work_z = rules.work_z_mm if rules.work_z_mm is not None else infer_work_z(rest_z, rules.contact_mm)

    spans: list[SeamSpan] = []
    if rules.gestures and work_z is not None:
        height = z - work_z
        on_work_rests = [(a, b) for (a, b), rz in zip(rests, rest_z) if rz - work_z <= rules.contact_mm]
        for first, last in contact_intervals(height, rules):
            inside = [(a, b) for a, b in on_work_rests if first <= (a + b) // 2 <= last]
            if len(inside) < 2:
                continue
            (a1, b1), (a2, b2) = inside[0], inside[-1]
            # How far the tip got from where it started: noise adds nothing to this.
            reach = np.nanmax(np.linalg.norm(smooth[b1:a2 + 1] - smooth[b1], axis=1))
            if reach < rules.min_seam_length_mm:
                continue
            keep1 = min(rules.rest_keep_s, 0.5 * (t[b1] - t[a1]))
            keep2 = min(rules.rest_keep_s, 0.5 * (t[b2] - t[a2]))
            spans.append(SeamSpan(float(t[b1] - keep1), float(t[a2] + keep2), "gesture"))
        _warn_about_long_gaps(track, height, rules, warnings)

    commanded = _command_spans(commands, float(t[-1]), warnings)
    kept = [s for s in spans if not any(s.t_start_s < c.t_end_s and c.t_start_s < s.t_end_s for c in commanded)]
    spans = sorted(kept + commanded, key=lambda s: s.t_start_s)
    rest_times = [(float(t[a]), float(t[b])) for a, b in rests]
    return Segmentation(spans, work_z, rest_times, warnings)


def _warn_about_long_gaps(track: Track, height: np.ndarray, rules: SegmentationRules, warnings: list[str]) -> None:
    for first, last in _runs(track.run < 0):
        before, after = height[first - 1] if first > 0 else np.nan, height[last + 1] if last + 1 < len(height) else np.nan
        if before <= rules.lift_mm and after <= rules.lift_mm:
            warnings.append(f"the tip was lost for {track.t_s[last] - track.t_s[first] + track.dt_s:.2f} s "
                            f"at t={track.t_s[first]:.2f} s while on the work: no seam spans that gap")
