"""Tip accuracy in simulation: the tracked tip's error per camera axis against the noise model.

Plays the `dwell` scenario (pointer on an isostatic support, as in the published
repeatability test) through the tracker and prints, per camera axis (x, y, depth), the
standard deviation of the tracked tip and its bias against the truth, side by side with
the published cell's 0.014 / 0.015 / 0.15 mm, as ratios.

    .venv/bin/python bench/tip_accuracy.py [--seconds 60] [--seeds 3]
"""
from __future__ import annotations

import argparse

import numpy as np

from pbdcell.simulation.noise import PUBLISHED_TIP_SIGMA_MM
from pbdcell.simulation.scenarios import dwell
from pbdcell.tracking import default_pointer_model, track


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    model = default_pointer_model()
    errors, rejected, total = [], 0, 0
    for seed in range(args.seeds):
        scenario = dwell(seed, 120.0, duration_s=args.seconds)
        R_camera_from_mocap = scenario.world.R_mocap_from_camera.T
        for frame in scenario.frames():
            total += 1
            result = track(model, frame.markers_mm)
            if not result.ok:
                rejected += 1
                continue
            errors.append(R_camera_from_mocap @ (result.tip_mm - frame.tip_mocap_mm))
    errors = np.array(errors)
    sigma, bias = errors.std(axis=0, ddof=1), errors.mean(axis=0)
    print(f"dwell: {len(errors)} tracked frames of {total} ({rejected} rejected: occlusions, ghosts), "
          f"{args.seeds} seeds x {args.seconds:.0f} s at 120 Hz")
    print(f"{'axis':>6} {'sigma mm':>9} {'published':>9} {'ratio':>6} {'bias mm':>9}")
    for axis, s, published, b in zip(("x", "y", "depth"), sigma, PUBLISHED_TIP_SIGMA_MM, bias):
        print(f"{axis:>6} {s:9.4f} {published:9.3f} {s / published:6.2f} {b:9.4f}")


if __name__ == "__main__":
    main()
