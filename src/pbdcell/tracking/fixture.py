"""The drift check: markers on a static fixture measure how far the bar's whole view moved.

A camera bar's measurement drifts as it warms (the stereo baseline, and the depth scale with
it): every marker it sees moves by nearly the same offset, mostly along its depth axis. Markers
on something that never moves (the fixture: the table, the cuboid's base plate) show that
offset. Subtracting it from every tip keeps calibrations and demonstrations made at different
times in one view of the bar: the view when the fixture's reference was taken. A shared offset
cancels between a calibration and the demonstrations planned with it; an offset that differs
between them moves the seam by as much (docs/tracking.md, "Drift check").

Plain lists of floats, as the tracker's per-frame path carries them (docs/tracking.md, "Tip
latency"); the reference is taken from the markers that stayed put over `reference_frames`.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

STILL_MM = 1.0  # a fixture marker's largest distance from its mean while the reference is taken: 7 sigmas
#                of a far marker's depth noise on the simulated cell; a hand-held object drifts more in a second
MATCH_RADIUS_MM = 5.0  # how far a fixture marker may seem to move: ten times the drift's depth sigma
MIN_MARKERS = 3  # fewer, and one wrong match could carry the median
SEEN_FRACTION = 0.9  # of the reference frames a fixture marker must be seen in


@dataclass(frozen=True)
class FixtureReference:
    """Where the fixture's markers were (mocap mm) when the reference was taken."""

    markers_mocap_mm: tuple[tuple[float, float, float], ...]
    taken_time_ns: int

    @property
    def reference_id(self) -> str:
        return f"fixture-{self.taken_time_ns}"

    def to_dict(self) -> dict:
        return {"format": 1, "reference_id": self.reference_id, "taken_time_ns": self.taken_time_ns,
                "markers_mocap_mm": [list(p) for p in self.markers_mocap_mm]}

    @staticmethod
    def from_dict(data: dict) -> "FixtureReference":
        """Refuses (ValueError) anything but a format-1 reference of at least MIN_MARKERS finite markers."""
        if not isinstance(data, dict) or data.get("format") != 1:
            raise ValueError("not a format-1 fixture reference")
        markers, taken = data.get("markers_mocap_mm"), data.get("taken_time_ns")
        if type(taken) is not int or not isinstance(markers, list) or len(markers) < MIN_MARKERS:
            raise ValueError(f"a fixture reference needs taken_time_ns and at least {MIN_MARKERS} markers")
        rows = []
        for row in markers:
            if (not isinstance(row, list) or len(row) != 3
                    or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in row)):
                raise ValueError("fixture marker rows must be three finite numbers (mm)")
            rows.append(tuple(float(v) for v in row))
        return FixtureReference(tuple(rows), taken)


def _near(point, rows, radius_mm: float, skip=()) -> list[int]:
    """Rows within `radius_mm` of `point` (NaN rows never are)."""
    x, y, z = point
    r2 = radius_mm * radius_mm
    return [k for k, (a, b, c) in enumerate(rows)
            if k not in skip and (a - x) ** 2 + (b - y) ** 2 + (c - z) ** 2 <= r2]


def static_markers(frames: list[list], *, still_mm: float = STILL_MM, match_radius_mm: float = MATCH_RADIUS_MM,
                   seen_fraction: float = SEEN_FRACTION) -> list[tuple[float, float, float]]:
    """The mean position of every marker that stayed within `still_mm` of its mean over `frames`
    (each a list of [x, y, z] rows, the pointer's own rows left out) and was seen in
    `seen_fraction` of them. Two such markers closer than `match_radius_mm` are both
    dropped: later frames could not tell them apart."""
    if not frames:
        return []
    kept = []
    for first in frames[0]:
        if not all(math.isfinite(v) for v in first):
            continue
        track = []
        for rows in frames:
            near = _near(first, rows, 2 * still_mm)  # the first sighting is as noisy as the others
            if len(near) == 1:
                track.append(rows[near[0]])
        if len(track) < seen_fraction * len(frames):
            continue
        mean = tuple(sum(p[axis] for p in track) / len(track) for axis in range(3))
        if all(math.dist(p, mean) <= still_mm for p in track):
            kept.append(mean)
    return [p for p in kept if len(_near(p, kept, match_radius_mm)) == 1]


def fixture_offset_mm(reference: FixtureReference, rows: list, skip=(), *, match_radius_mm: float = MATCH_RADIUS_MM,
                      min_markers: int = MIN_MARKERS) -> tuple[list[float] | None, int]:
    """(how far the fixture seems to have moved since its reference: the per-axis median over its
    markers of seen - reference, mm; or None when fewer than `min_markers` were found, how many
    were found). A reference marker counts when exactly one row (not in `skip`: the pointer's)
    lies within `match_radius_mm` of it."""
    # Written out in plain floats: it runs on every frame, on the tracker's network thread (docs/tracking.md)
    r2 = match_radius_mm * match_radius_mm
    candidates = [row for k, row in enumerate(rows) if k not in skip] if skip else rows
    dx, dy, dz = [], [], []
    for rx, ry, rz in reference.markers_mocap_mm:
        match = None
        for row in candidates:
            ex = row[0] - rx
            if ex * ex > r2:  # most rows end here (a NaN row goes on, and fails below)
                continue
            ey, ez = row[1] - ry, row[2] - rz
            if ex * ex + ey * ey + ez * ez <= r2:
                if match is not None:
                    match = False  # two rows near one reference marker: it cannot tell which
                    break
                match = (ex, ey, ez)
        if match:
            dx.append(match[0])
            dy.append(match[1])
            dz.append(match[2])
    if len(dx) < min_markers:
        return None, len(dx)
    return [_median(dx), _median(dy), _median(dz)], len(dx)


def _median(values: list[float]) -> float:
    values = sorted(values)
    middle = len(values) // 2
    return values[middle] if len(values) % 2 else 0.5 * (values[middle - 1] + values[middle])


class DriftCheck:
    """The offset to subtract from each tip, frame by frame.

    Until it has a reference it gathers frames and takes one from the markers that stayed put
    (`static_markers`). Then each frame's fixture offset goes into a long average
    (`average_frames`: the bar drifts over minutes, and the fixture's own noise averages out
    over many frames); when the last `step_frames` frames' mean leaves that average by more than
    `step_mm`, the bar stepped (it was knocked, or warmed between two acquisitions of a
    simulated cell) and the average starts again from that frame.
    """

    def __init__(self, reference: FixtureReference | None = None, *, reference_frames: int = 120,
                 average_frames: int = 240, step_frames: int = 24, step_mm: float = 0.2,
                 min_markers: int = MIN_MARKERS) -> None:
        self.reference = reference
        self.reference_frames, self.average_frames = reference_frames, average_frames
        self.step_frames, self.step_mm, self.min_markers = step_frames, step_mm, min_markers
        self.steps = 0  # how often the bar stepped
        self.markers_found = 0  # fixture markers found in the last frame
        self.frames_without_fixture = 0  # frames in a row with too few of them
        self.offset_mm: list[float] | None = None  # the correction in force (None: no reference yet)
        self._gathered: list[list] = []
        self._restart([])
        self._retake = False

    def retake(self) -> None:
        """Forget the reference at the next frame: the `reference_frames` after it take a new one.
        (A flag, so another thread may call it while frames are being observed.)"""
        self._retake = True

    def observe(self, rows: list, skip=(), time_ns: int = 0) -> bool:
        """One frame's markers (plain [x, y, z] rows; `skip`: the pointer's rows). True when
        this frame completed a new reference (the caller stores it)."""
        if self._retake:
            self._retake = False
            self.reference, self.offset_mm, self.markers_found, self.frames_without_fixture = None, None, 0, 0
            self._gathered.clear()
            self._restart([])
        if self.reference is None:
            self._gathered.append([row for k, row in enumerate(rows) if k not in skip])
            if len(self._gathered) < self.reference_frames:
                return False
            gathered, self._gathered = self._gathered, []
            markers = static_markers(gathered)
            if len(markers) < self.min_markers:
                return False  # nothing static enough yet: gather again
            self.reference = FixtureReference(tuple(markers), time_ns)
            for frame_rows in gathered:  # the average starts from the frames the reference was taken from
                offset, _ = fixture_offset_mm(self.reference, frame_rows, min_markers=self.min_markers)
                if offset is not None:
                    self._add(offset)
            return True
        offset, self.markers_found = fixture_offset_mm(self.reference, rows, skip, min_markers=self.min_markers)
        if offset is None:
            self.frames_without_fixture += 1
        else:
            self.frames_without_fixture = 0
            self._add(offset)
        return False

    def _add(self, offset: list[float]) -> None:
        # running sums of both windows: this runs on every frame
        short, long, total, recent_total = self._short, self._long, self._sum, self._short_sum
        for window, sums, size in ((short, recent_total, self.step_frames), (long, total, self.average_frames)):
            window.append(offset)
            sums[0] += offset[0]
            sums[1] += offset[1]
            sums[2] += offset[2]
            if len(window) > size:
                old = window.popleft()
                sums[0] -= old[0]
                sums[1] -= old[1]
                sums[2] -= old[2]
        n = len(long)
        mean = [total[0] / n, total[1] / n, total[2] / n]
        if n > self.step_frames and len(short) == self.step_frames:
            m = self.step_frames
            if math.dist([recent_total[0] / m, recent_total[1] / m, recent_total[2] / m], mean) > self.step_mm:
                # the step lies somewhere in the last frames: start again from this one, and look
                # for the next step only once the window holds frames after this one alone
                self.steps += 1
                self._restart([offset])
                mean = offset
        self.offset_mm = mean

    def _restart(self, offsets: list) -> None:
        self._long, self._short = deque(offsets), deque(offsets)
        self._sum = [sum(o[0] for o in offsets), sum(o[1] for o in offsets), sum(o[2] for o in offsets)]
        self._short_sum = list(self._sum)
