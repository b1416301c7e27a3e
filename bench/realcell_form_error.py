"""What drives the published method's form error on the simulated paper cell, reading by reading.

Each of `calibrations` acquisitions fitted by the published method is one campaign that calibrates
once (as the cell is used) and executes every one of `demonstrations` S-seam demonstrations planned
with that calibration (robot model, felt pen, the sheet scanned): each demonstration is planned with the
true frame and executed once, then moved by each calibration's error (`campaign.calibrated_sheets`, as
the report; its test checks that against runs planned with the calibration). The readings:
- one calibration per campaign, in the cell's frame: each campaign's median / IQR / max, then the
  median over the campaigns and their range (the report's reading, `arcs_shared_calibration`);
- pooled: campaign k keeps demonstration d only where d % groups == k (the report's
  `arcs_published_method`, up to 5 calibrations);
- registered: each trace by its own best rigid motion in the plane (`arcs_registered`);
- registered jointly: one rigid motion for all the traces of one campaign (one sheet per campaign).
Cells: all sources; without the scan; without the robot; without the bar's drift (calibrations fitted
on that cell too: a drift the demonstrations share with their calibration cancels, so this bounds what a
slow drift could take off); and the true frame instead of the calibrations. Then the plate's placement
(the paper does not give it): the all-sources campaigns with the plate moved along the line from the
user frame's origin to its centre, so a calibration's rotation acts on a shorter or longer lever.
Prints median / IQR / max beside the published 0.4 / 0.6 / 2.6 mm; asserts nothing.
Run: .venv/bin/python bench/realcell_form_error.py [demonstrations (12)] [calibrations (10)]
"""
import sys
from dataclasses import replace
from types import SimpleNamespace

import numpy as np

from pbdcell.qualify.campaign import (REPRODUCIBILITY_GROUPS, Campaign, _calibration_stage, calibrated_sheets,
                                      frame_error, sheet_trace, tracked_scenario, true_frame_runs)
from pbdcell.qualify.registration import register_in_plane
from pbdcell.qualify.validation import FORM_FIGURES, campaigns_within

PUBLISHED = (0.4, 0.6, 2.6)


def _figures(reference, traces) -> tuple[float, float, float]:
    d = np.concatenate([reference.distance_to(trace) for trace in traces])
    q1, median, q3 = np.percentile(d, [25, 50, 75])
    return median, q3 - q1, d.max()


def _joint(reference, traces):
    lengths = np.cumsum([len(t) for t in traces])[:-1]
    return np.split(register_in_plane(reference, [np.concatenate(traces)])[0], lengths)


def _placed_sheets(campaign, runs, frame, world, scale: float) -> list[np.ndarray]:
    """`calibrated_sheets` with the plate `scale` times as far from the user frame's origin (in the
    plane): the frame's error moves the moved points, the sheet is read where the plate now lies. The
    robot's own errors stay those of the plate's real place (they barely change over its size)."""
    A, b = frame_error(frame, world)
    sheets = []
    for run in runs:
        centre = run.pen_user_mm.mean(axis=0)
        shift = (scale - 1.0) * np.array([centre[0], centre[1], 0.0])
        sheets.append(sheet_trace(campaign, run.sheet, (run.pen_user_mm + shift) @ A.T + b - shift))
    return sheets


def _row(cell, reading, values):
    ratios = " / ".join(f"{v / p:.2f}" for v, p in zip(values, PUBLISHED))
    print(f"| {cell} | {reading} | {' / '.join(f'{v:.3f}' for v in values)} | {ratios} |", flush=True)


def main(demonstrations: int = 12, calibrations: int = 10) -> None:
    base = Campaign(calibrations=calibrations, demonstrations=demonstrations)
    world = tracked_scenario("calibration", base.seed * 1000, base.profile).world
    truth = [SimpleNamespace(origin=world.user_origin_mm, rotation=world.R_mocap_from_user)]
    _, fitted = _calibration_stage(base, lambda _: None)
    _, fitted_no_drift = _calibration_stage(replace(base, ablate=("without", "mocap.drift")), lambda _: None)
    groups = max(1, min(REPRODUCIBILITY_GROUPS, calibrations, demonstrations // 2))
    print(f"{demonstrations} demonstrations x {calibrations} calibrations; published {PUBLISHED} mm")
    print("| cell | reading | median / IQR / max (mm) | ratios to published |\n|---|---|---|---|")
    cells = (("all sources", (), fitted["paper"]), ("without the scan", ("without", "scan"), fitted["paper"]),
             ("without the robot", ("without", "robot"), fitted["paper"]),
             ("without the bar's drift", ("without", "mocap.drift"), fitted_no_drift["paper"]),
             ("all sources, true frame", (), truth))
    all_sources = true_frame_runs(base)  # the runs of every cell that ablates nothing, planned once
    for cell, ablate, frames in cells:
        campaign = replace(base, ablate=ablate)
        per, pooled, registered, joint = [], [], [], []
        reference, runs, world = true_frame_runs(campaign) if ablate else all_sources
        for k, frame in enumerate(frames):
            traces = calibrated_sheets(campaign, runs, frame, world)
            per.append(_figures(reference, traces))
            pooled += [t for d, t in enumerate(traces) if d % groups == k]
            registered += register_in_plane(reference, traces) if k == 0 else []
            joint.append(_figures(reference, _joint(reference, traces)))
        per, joint = np.array(per), np.array(joint)
        _row(cell, f"one calibration per campaign: median of {len(per)}", np.median(per, axis=0))
        if len(per) > 1:
            _row(cell, "  lowest of the campaigns", per.min(axis=0))
            _row(cell, "  highest of the campaigns", per.max(axis=0))
            within = campaigns_within([dict(zip(FORM_FIGURES, row)) for row in per])
            counts = " / ".join(str(within[key]) for key in FORM_FIGURES)
            print(f"| {cell} | campaigns within 30 %: median / IQR / max; all three | {counts}; "
                  f"{within['all_three']} | of {within['campaigns']} |")
            _row(cell, f"pooled over {groups} calibrations", _figures(reference, pooled))
        _row(cell, "registered, each trace", _figures(reference, registered))
        _row(cell, "registered jointly per campaign: median", np.median(joint, axis=0))
    reference, runs, world = all_sources
    distance = np.median([np.hypot(*run.pen_user_mm.mean(axis=0)[:2]) for run in runs])
    for scale in (0.0, 0.5, 1.5):
        per = [_figures(reference, _placed_sheets(base, runs, frame, world, scale)) for frame in fitted["paper"]]
        _row(f"all sources, the plate {scale:g} x as far ({scale * distance:.0f} mm from the origin)",
             f"one calibration per campaign: median of {len(per)}", np.median(per, axis=0))


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
