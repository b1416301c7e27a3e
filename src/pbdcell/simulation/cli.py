"""Write a scenario and its ground truth to files (the shell around `pbdcell.simulation`).

    python -m pbdcell.simulation.cli NAME [--seed N] [--rate HZ] [--out DIR]

DIR/NAME-SEED.truth.json: `scenario_truth`; DIR/NAME-SEED.frames.csv: one row per frame
with the truth (tip in mocap and user frames, orientation, phase, seam) and the noisy
pointer markers as streamed (empty where occluded or the frame is dropped).
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from pbdcell.simulation.scenario import Scenario
from pbdcell.simulation.scenarios import SCENARIOS, make_scenario
from pbdcell.simulation.truth import scenario_truth, truth_arrays


def frames_header(scenario: Scenario) -> list[str]:
    markers = [f"m{i}{a}" for i in range(scenario.model.marker_count) for a in "xyz"]
    return ["frame", "t", "dropped", "phase", "seam_id", "tip_x", "tip_y", "tip_z",
            "tip_user_x", "tip_user_y", "tip_user_z", "qx", "qy", "qz", "qw", *markers]


def write_scenario_files(scenario: Scenario, directory) -> tuple[Path, Path]:
    """Write the truth JSON and the per-frame CSV; returns their paths."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{scenario.name}-{scenario.seed}"
    truth_path, frames_path = out / f"{stem}.truth.json", out / f"{stem}.frames.csv"
    truth_path.write_text(json.dumps(scenario_truth(scenario), indent=2) + "\n", encoding="utf-8")
    arrays = truth_arrays(scenario)
    with frames_path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(frames_header(scenario))
        for i in range(scenario.frame_count):
            markers = scenario.pointer_markers_mm[i].reshape(-1)
            cells = ["" if scenario.dropped[i] or not np.isfinite(v) else f"{v:.4f}" for v in markers]
            writer.writerow([i, f"{arrays['time_s'][i]:.6f}", int(arrays["dropped"][i]), arrays["phase"][i],
                             arrays["seam_id"][i] or "", *(f"{v:.4f}" for v in arrays["tip_mocap_mm"][i]),
                             *(f"{v:.4f}" for v in arrays["tip_user_mm"][i]),
                             *(f"{v:.8f}" for v in arrays["orientation_xyzw"][i]), *cells])
    return truth_path, frames_path


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m pbdcell.simulation.cli",
                                     description="write a simulated scenario and its ground truth")
    parser.add_argument("name", choices=sorted(SCENARIOS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rate", type=float, default=120.0, help="frame rate, Hz (default 120)")
    parser.add_argument("--out", default=".", help="output directory")
    args = parser.parse_args(argv)
    if not args.rate > 0:
        parser.error("--rate must be positive")
    for path in write_scenario_files(make_scenario(args.name, args.seed, args.rate), args.out):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
