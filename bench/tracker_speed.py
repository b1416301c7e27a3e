"""Tracker per-frame cost: `Tracker.tip_message` and `track` alone, new code against the old, same frames.

Frames come the way the tracker service gets them: the simulated Motive's s_seam scenario with
faults (ghosts, occlusions, other objects) -> NatNet 4.1 encode/decode -> mocap_frame_message
-> MOCAP_FRAME encode/decode. The bench first checks that old and new give the same answer on
every frame (tip, rotation, residual, quality, marker indices within 1e-9), then times both in
alternating short batches (a shared CPU then slows neither more than the other) and prints the
best us/call of each and the median of the per-round ratios.

The BASELINE section below is a frozen copy of the code before the speed-up (tracker.track,
geometry.quat_xyzw_from_matrix, Schema.check, Tracker.tip_message), kept here for comparison only.
Run: .venv/bin/python bench/tracker_speed.py [--frames N] [--seconds S]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "services" / "tracker"))

from pbdcell import natnet  # noqa: E402
from pbdcell.bus.contract import MOCAP_FRAME, TIP_POSE  # noqa: E402
from pbdcell.bus.schema import MessageError  # noqa: E402
from pbdcell.mocap import mocap_frame_message  # noqa: E402
from pbdcell.simulation.playback import Playback  # noqa: E402
from pbdcell.tracking import track  # noqa: E402
from pbdcell.tracking.errors import TrackingError  # noqa: E402

import main as tracker_service  # noqa: E402  (services/tracker/main.py)

NATNET_VERSION = (4, 1)


# ---------------------------------------------------------------------------------------------
# BASELINE: the code before the speed-up, copied verbatim in substance. For this bench only.
# ---------------------------------------------------------------------------------------------

def baseline_visible_points(markers_mm):
    array = np.asarray(markers_mm, dtype=float)
    if array.size == 0:
        return [], []
    if array.ndim != 2 or array.shape[1] != 3:
        raise TrackingError(f"markers must be an (N, 3) array of mm, got shape {array.shape}")
    points, rows = [], []
    for row, (x, y, z) in enumerate(array.tolist()):
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            points.append((x, y, z))
            rows.append(row)
    return points, rows


def baseline_assignments(model_d, dist, tolerance):
    m, n = len(model_d), len(dist)
    chosen: list[int] = []

    def extend(sq_sum, worst):
        depth = len(chosen)
        if depth == m:
            yield tuple(chosen), sq_sum, worst
            return
        for k in range(n):
            if k in chosen:
                continue
            add_sq, add_worst, fits = 0.0, worst, True
            for a, j in enumerate(chosen):
                error = abs(dist[j][k] - model_d[a][depth])
                if error > tolerance:
                    fits = False
                    break
                add_sq += error * error
                add_worst = max(add_worst, error)
            if fits:
                chosen.append(k)
                yield from extend(sq_sum + add_sq, add_worst)
                chosen.pop()

    return extend(0.0, 0.0)


def baseline_triangles(model_d, dist, tolerance):
    d01, d02, d12 = model_d[0][1], model_d[0][2], model_d[1][2]
    n = len(dist)
    found = []
    for i in range(n):
        row_i = dist[i]
        for j in range(n):
            e01 = abs(row_i[j] - d01)
            if j == i or e01 > tolerance:
                continue
            row_j = dist[j]
            for k in range(n):
                if k == i or k == j:
                    continue
                e02, e12 = abs(row_i[k] - d02), abs(row_j[k] - d12)
                if e02 <= tolerance and e12 <= tolerance:
                    found.append(((i, j, k), e01 * e01 + e02 * e02 + e12 * e12, max(e01, e02, e12)))
    return found


def baseline_distance_matrix(points):
    n = len(points)
    dist = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            dist[i][j] = dist[j][i] = math.dist(points[i], points[j])
    return dist


def baseline_label_markers(model, points, tolerance_mm):
    dist = baseline_distance_matrix(points)
    model_d = model.distances_mm.tolist()
    candidates = baseline_triangles(model_d, dist, tolerance_mm) if len(model_d) == 3 else None
    if candidates is None:
        candidates = baseline_assignments(model_d, dist, tolerance_mm)
    best, best_sq, best_worst, count = None, math.inf, math.nan, 0
    for assignment, sq_sum, worst in candidates:
        count += 1
        if sq_sum < best_sq:
            best, best_sq, best_worst = assignment, sq_sum, worst
    return best, best_worst, count


def baseline_model_distances_seen(model, points, tolerance_mm):
    dist = baseline_distance_matrix(points)
    n, m = len(points), model.marker_count
    measured = [dist[i][j] for i in range(n) for j in range(i + 1, n)]
    wanted = [model.distances_mm[a, b] for a in range(m) for b in range(a + 1, m)]
    return sum(any(abs(d - w) <= tolerance_mm for d in measured) for w in wanted)


def baseline_kabsch(centred_model_T, model_centre, measured):
    measured_centre = measured.mean(axis=0)
    u, _, vt = np.linalg.svd(centred_model_T @ measured)
    rotation = vt.T @ u.T
    (a, b, c), (d, e, f), (g, h, i) = rotation.tolist()
    if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0:
        vt[2] = -vt[2]
        rotation = vt.T @ u.T
    return rotation, measured_centre - rotation @ model_centre


def baseline_track(model, markers_mm, *, tolerance_mm=1.0, max_residual_mm=None) -> dict:
    """The old track(), returning its TipResult's fields as a dict."""
    points, rows = baseline_visible_points(markers_mm)
    needed = model.marker_count
    if len(points) < needed:
        return {"ok": False, "reason": f"{len(points)} markers visible, the pointer needs {needed}"}
    best, worst, count = baseline_label_markers(model, points, tolerance_mm)
    if best is None:
        seen = baseline_model_distances_seen(model, points, tolerance_mm)
        pairs = needed * (needed - 1) // 2
        return {"ok": False, "reason":
                f"no {needed} markers match the pointer's distances within {tolerance_mm} mm "
                f"({seen} of its {pairs} marker distances seen: a marker hidden, or not the pointer)"}
    measured = np.array([points[k] for k in best])
    rotation, translation = baseline_kabsch(model.centred_markers_T, model.marker_centroid_mm, measured)
    misfit = measured - (model.markers_mm @ rotation.T + translation)
    residual = float(math.sqrt((misfit * misfit).sum() / needed))
    limit = tolerance_mm if max_residual_mm is None else max_residual_mm
    indices = tuple(rows[k] for k in best)
    if residual > limit:
        return {"ok": False, "reason": f"rigid fit residual {residual:.3f} mm exceeds {limit} mm",
                "residual_rms_mm": residual, "max_distance_error_mm": worst, "marker_indices": indices,
                "candidates": count}
    return {"ok": True, "reason": "", "tip_mm": rotation @ model.tip_mm + translation,
            "R_mocap_from_pointer": rotation, "t_mocap_mm": translation, "residual_rms_mm": residual,
            "max_distance_error_mm": worst, "quality": max(0.0, 1.0 - worst / tolerance_mm),
            "marker_indices": indices, "candidates": count}


def baseline_quat_xyzw_from_matrix(R):
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = ((float(v) for v in row) for row in R)
    trace = r00 + r11 + r22
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s]
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = [0.25 * s, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s]
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = [(r01 + r10) / s, 0.25 * s, (r12 + r21) / s, (r02 - r20) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = [(r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s]
    if q[3] < 0.0:
        q = [-v for v in q]
    norm = math.sqrt(sum(v * v for v in q))
    return [v / norm for v in q]


def _baseline_is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _baseline_is_vector(value, size):
    return isinstance(value, (list, tuple)) and len(value) == size and all(map(_baseline_is_number, value))


BASELINE_KIND_CHECKS = {
    "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "float": _baseline_is_number,
    "finite": lambda v: _baseline_is_number(v) and math.isfinite(v),
    "str": lambda v: isinstance(v, str),
    "bool": lambda v: isinstance(v, bool),
    "vec3": lambda v: _baseline_is_vector(v, 3),
    "quat": lambda v: _baseline_is_vector(v, 4),
    "mat3": lambda v: isinstance(v, (list, tuple)) and len(v) == 3 and all(_baseline_is_vector(r, 3) for r in v),
    "vec3_list": lambda v: isinstance(v, (list, tuple)) and all(_baseline_is_vector(p, 3) for p in v),
    "list": lambda v: isinstance(v, (list, tuple)),
    "dict": lambda v: isinstance(v, dict),
    "any": lambda v: True,
}


def baseline_build(schema, **values):
    message = {"schema": schema.name, "v": schema.version, **values}
    if message.get("schema") != schema.name or message.get("v") != schema.version:
        raise MessageError("baseline: schema or version")
    for f in schema.fields:
        if f.name not in message:
            if f.required:
                raise MessageError(f"{schema.name}: missing field {f.name!r}")
            continue
        value = message[f.name]
        valid = f.nullable if value is None else BASELINE_KIND_CHECKS[f.kind](value)
        if not valid:
            raise MessageError(f"{schema.name}: field {f.name!r} is not a valid {f.kind}: {value!r:.80}")
    return message


class BaselineTracker:
    """The old Tracker.tip_message for the `markers` method."""

    def __init__(self, settings) -> None:
        self.inner = tracker_service.Tracker(settings)
        self.settings, self.model = settings, self.inner.model
        self.seq = self.frames = 0

    def tip_message(self, frame: dict) -> dict | None:
        self.frames += 1
        result = baseline_track(self.model, frame["markers_mm"], tolerance_mm=self.settings.tolerance_mm)
        if not result["ok"]:
            self.inner.rejected[tracker_service.rejection_kind(result["reason"])] += 1
            return None
        message = baseline_build(
            TIP_POSE, seq=self.seq, frame=frame["frame"], mocap_timestamp_s=frame["mocap_timestamp_s"],
            receive_time_ns=frame["receive_time_ns"], tip_mm=[float(v) for v in result["tip_mm"]],
            orientation_xyzw=baseline_quat_xyzw_from_matrix(result["R_mocap_from_pointer"]),
            residual_mm=float(result["residual_rms_mm"]), quality=float(result["quality"]),
            method=self.settings.method)
        self.seq += 1
        self.inner._published.add()
        return message


# ---------------------------------------------------------------------------------------------
# The bench
# ---------------------------------------------------------------------------------------------

def service_frames(count: int) -> list[dict]:
    """`count` MOCAP_FRAME messages as the tracker's subscriber decodes them."""
    playback = Playback("s_seam", faults=True)
    frames, number = [], 0
    while len(frames) < count:
        step = playback.next()
        number += 1
        if step.frame is None:
            continue
        packet = natnet.encode({**step.frame, "frame": number, "timestamp": number / 120.0}, NATNET_VERSION)
        decoded = natnet.decode(packet, NATNET_VERSION)
        message = mocap_frame_message(decoded, seq=len(frames), source="natnet", receive_time_ns=time.time_ns())
        frames.append(MOCAP_FRAME.decode(MOCAP_FRAME.encode(message)))
    return frames


def check_same_answers(model, frames: list[dict], new_tracker, old_tracker) -> tuple[int, int]:
    """Old and new agree on every frame (ok, reason, the fit and the tip message within 1e-9);
    returns (fit, rejected)."""
    accepted = 0
    for frame in frames:
        new_message, old_message = new_tracker.tip_message(frame), old_tracker.tip_message(frame)
        assert (new_message is None) == (old_message is None)
        if new_message is not None:
            for key in ("tip_mm", "orientation_xyzw"):
                assert max(abs(a - b) for a, b in zip(new_message[key], old_message[key])) < 1e-9
            for key in ("residual_mm", "quality"):
                assert abs(new_message[key] - old_message[key]) < 1e-9
            numeric = ("tip_mm", "orientation_xyzw", "residual_mm", "quality")
            assert {k: v for k, v in new_message.items() if k not in numeric} \
                == {k: v for k, v in old_message.items() if k not in numeric}
        new, old = track(model, frame["markers_mm"]), baseline_track(model, frame["markers_mm"])
        assert new.ok == old["ok"] and new.reason == old["reason"], (new.reason, old["reason"])
        if not new.ok:
            continue
        accepted += 1
        assert new.marker_indices == old["marker_indices"] and new.candidates == old["candidates"]
        assert np.max(np.abs(new.tip_mm - old["tip_mm"])) < 1e-9
        assert np.max(np.abs(new.R_mocap_from_pointer - old["R_mocap_from_pointer"])) < 1e-9
        assert abs(new.residual_rms_mm - old["residual_rms_mm"]) < 1e-9
        assert abs(new.quality - old["quality"]) < 1e-9
    return accepted, len(frames) - accepted


def _time_per_call(function, frames: list[dict]) -> float:
    start = time.perf_counter()
    for frame in frames:
        function(frame)
    return (time.perf_counter() - start) / len(frames)


def compare(new, old, frames: list[dict], seconds: float, between=lambda: None) -> tuple[float, float, float]:
    """Best us/call of each over alternating passes through the frames, and the median ratio old/new.
    `between` runs after each pass, untimed."""
    times_new, times_old = [], []
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline or len(times_new) < 5:
        times_new.append(_time_per_call(new, frames))
        between()
        times_old.append(_time_per_call(old, frames))
        between()
    ratios = sorted(o / n for n, o in zip(times_new, times_old))
    return min(times_new) * 1e6, min(times_old) * 1e6, ratios[len(ratios) // 2]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=1000, help="simulated frames per pass")
    parser.add_argument("--seconds", type=float, default=4.0, help="timing per row")
    args = parser.parse_args()

    settings = tracker_service.TrackerSettings()
    new_tracker, old_tracker = tracker_service.Tracker(settings), BaselineTracker(settings)
    model = new_tracker.model
    frames = service_frames(args.frames)
    accepted, rejected = check_same_answers(model, frames, new_tracker, old_tracker)
    markers = sorted(len(f["markers_mm"]) for f in frames)
    print(f"{len(frames)} s_seam frames (faults on), NatNet {NATNET_VERSION[0]}.{NATNET_VERSION[1]}: "
          f"{accepted} fit, {rejected} rejected; markers per frame median {markers[len(markers) // 2]}, "
          f"max {markers[-1]}; old and new agree on every frame")
    def read_status() -> None:
        # as the service's status timer does (once a second): it also trims the trackers' rate windows,
        # which would otherwise grow by one entry per tip for the whole bench
        new_tracker.status(), old_tracker.inner.status()

    rows = [
        ("Tracker.tip_message", new_tracker.tip_message, old_tracker.tip_message),
        ("track", lambda f: track(model, f["markers_mm"]), lambda f: baseline_track(model, f["markers_mm"])),
    ]
    print(f"{'':22s} {'old us/call':>12s} {'new us/call':>12s} {'old/new':>8s}")
    for name, new, old in rows:
        new_us, old_us, ratio = compare(new, old, frames, args.seconds, read_status)
        print(f"{name:22s} {old_us:12.1f} {new_us:12.1f} {ratio:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
