"""Tracker per-frame cost against a reference Kabsch: scipy's Rotation.align_vectors.

Frames come the way the tracker service gets them: the simulated Motive's s_seam scenario with
faults (ghosts, occlusions, other objects) -> NatNet 4.1 encode -> columnar decode ->
mocap_frame_message -> MOCAP_FRAME encode/decode -> the packed markers as an (N, 3) view.

Rows (each timed in alternating short passes, so a shared CPU slows neither side more):
  - fit: the rigid fit of the labelled markers. Ours (what `track` runs: a closed-form fit for
    a three-marker pointer, Kabsch with one 3x3 SVD for more) against the reference: centre both
    point sets, scipy.spatial.transform.Rotation.align_vectors (Kabsch's least-squares rotation),
    translation from the centroids.
  - track: labelling and fit of a whole frame; the reference labels with our labelling (there is
    no peer for that step) and fits with scipy.
  - Tracker.on_frame: the service's whole per-frame work (unpack, track, quaternion, message, and,
    after the tip is sent, the drift check's fixture markers);
    no peer, printed for scale.
Before timing, ours and the reference agree on every fitted frame (rotation and tip within 1e-9).
Run: .venv/bin/python bench/tracker_speed.py [--frames N] [--seconds S]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import scipy
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "services" / "tracker"))

from pbdcell import natnet  # noqa: E402
from pbdcell.bus.contract import MOCAP_FRAME  # noqa: E402
from pbdcell.mocap import frame_markers, mocap_frame_message  # noqa: E402
from pbdcell.simulation.playback import Playback  # noqa: E402
from pbdcell.tracking import track, tracker  # noqa: E402

import main as tracker_service  # noqa: E402  (services/tracker/main.py)

NATNET_VERSION = (4, 1)


def reference_fit(model_points: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kabsch by scipy: measured ~ R @ model + t."""
    model_centre, measured_centre = model_points.mean(axis=0), measured.mean(axis=0)
    rotation, _ = Rotation.align_vectors(measured - measured_centre, model_points - model_centre)
    matrix = rotation.as_matrix()
    return matrix, measured_centre - matrix @ model_centre


def our_fit(model, measured: list) -> tuple[list, list]:
    """The fit `track_fit` runs on the labelled markers (plain floats in, plain floats out)."""
    fit = None
    if model.plane_coordinates_list is not None:
        fit = tracker._planar_fit(model.plane_coordinates_list, model.plane_axes_list,
                                  model.marker_centroid_list, measured)
    if fit is None:
        fit = tracker._kabsch(model.centred_markers_list, model.marker_centroid_list, measured)
    return fit


def reference_track(model, markers: np.ndarray):
    """Our labelling, scipy's fit: (tip, R) or None."""
    points, _ = tracker._visible_points(markers)
    best, _, _ = tracker.label_markers(model, points, tracker.DEFAULT_TOLERANCE_MM)
    if best is None:
        return None
    rotation, translation = reference_fit(model.markers_mm, np.array([points[k] for k in best]))
    return rotation @ model.tip_mm + translation, rotation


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
        decoded = natnet.decode(packet, NATNET_VERSION, arrays=True)
        message = mocap_frame_message(decoded, seq=len(frames), source="natnet", receive_time_ns=time.time_ns())
        frames.append(MOCAP_FRAME.decode(MOCAP_FRAME.encode(message)))
    return frames


def labelled(model, frames: list[dict]) -> list[list]:
    """The pointer's measured markers, in model order, of every frame that fits."""
    out = []
    for frame in frames:
        result = track(model, frame_markers(frame)[0])
        if result.ok:
            points = frame_markers(frame)[0]
            out.append([points[row].tolist() for row in result.marker_indices])
    return out


def check_same_answers(model, frames: list[dict]) -> tuple[int, int]:
    """Ours and the reference agree on every frame; returns (fit, rejected)."""
    accepted = 0
    for frame in frames:
        markers = frame_markers(frame)[0]
        ours, reference = track(model, markers), reference_track(model, markers)
        if not ours.ok:
            continue
        assert reference is not None
        accepted += 1
        tip, rotation = reference
        assert np.max(np.abs(ours.R_mocap_from_pointer - rotation)) < 1e-9
        assert np.max(np.abs(ours.tip_mm - tip)) < 1e-9
    return accepted, len(frames) - accepted


def _time_per_call(function, items: list) -> float:
    start = time.perf_counter()
    for item in items:
        function(item)
    return (time.perf_counter() - start) / len(items)


def compare(ours, reference, items: list, seconds: float, between=lambda: None) -> tuple[float, float, float]:
    """Best us/call of each over alternating passes, and the median ratio reference/ours."""
    times_ours, times_reference = [], []
    deadline = time.perf_counter() + seconds
    while time.perf_counter() < deadline or len(times_ours) < 5:
        times_ours.append(_time_per_call(ours, items))
        between()
        if reference is not None:
            times_reference.append(_time_per_call(reference, items))
            between()
    if reference is None:
        return min(times_ours) * 1e6, float("nan"), float("nan")
    ratios = sorted(r / o for o, r in zip(times_ours, times_reference))
    return min(times_ours) * 1e6, min(times_reference) * 1e6, ratios[len(ratios) // 2]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=1000, help="simulated frames per pass")
    parser.add_argument("--seconds", type=float, default=4.0, help="timing per row")
    args = parser.parse_args()

    service = tracker_service.Tracker(tracker_service.TrackerSettings())
    model = service.model
    frames = service_frames(args.frames)
    accepted, rejected = check_same_answers(model, frames)
    fits = labelled(model, frames)
    counts = sorted(len(frame_markers(f)[0]) for f in frames)
    print(f"{len(frames)} s_seam frames (faults on), NatNet {NATNET_VERSION[0]}.{NATNET_VERSION[1]}, pointer of "
          f"{model.marker_count} markers: {accepted} fit, {rejected} rejected; markers per frame median "
          f"{counts[len(counts) // 2]}, max {counts[-1]}; ours and scipy agree on every fit (1e-9)")
    print(f"reference: scipy {scipy.__version__} Rotation.align_vectors; numpy {np.__version__}; "
          f"Python {sys.version.split()[0]}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")

    def read_status() -> None:
        service.status()  # as the service's 1 Hz timer: trims the rate window

    model_points = model.markers_mm
    rows = [
        ("fit (labelled markers)", lambda m: our_fit(model, m), lambda m: reference_fit(model_points, np.array(m)),
         fits),
        ("track (label + fit)", lambda f: track(model, frame_markers(f)[0]),
         lambda f: reference_track(model, frame_markers(f)[0]), frames),
        ("Tracker.on_frame", lambda f: service.on_frame(f, lambda message: None), None, frames),
    ]
    print(f"{'':24s} {'ours us':>9s} {'scipy us':>9s} {'scipy/ours':>11s}")
    for name, ours, reference, items in rows:
        ours_us, reference_us, ratio = compare(ours, reference, items, args.seconds, read_status)
        print(f"{name:24s} {ours_us:9.1f} {reference_us:9.1f} {ratio:10.2f}x")
    print("us: best per call over the passes; scipy/ours: median of the per-pass ratios")
    return 0


if __name__ == "__main__":
    sys.exit(main())
