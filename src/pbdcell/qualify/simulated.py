"""`pbdcell qualify --simulated [--out DIR] [--quick]`: the published qualification, on the simulated cell.

Shell around `campaign`: progress on stderr, report.json + report.html + PNGs in DIR,
the error budget and the side-by-side table on stdout.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from pbdcell.calibration.montecarlo import NOISE_READINGS
from pbdcell.simulation.realcell import PROFILES

from . import budget, report_plots, validation
from .calibration import ProgressBar
from .calibration_plots import error_histograms
from .campaign import QUICK, Campaign, run_simulated_campaign
from .report_document import assemble_report
from .report_files import write_report

NOTES = {
    "tip": "Axes of the camera bar: x horizontal, y image-up, depth along the optical axis (the published axes).",
    "calibration": ("Simulated strokes carry the mocap noise only (tip sigma about 0.03-0.05 mm on the edges). "
                    "The published 0.8 / 0.3 / 0.9 mm over 50 real acquisitions also holds what the simulator "
                    "does not model: the operator pressing the ball into the edge unevenly, the real cuboid's "
                    "edges, camera drift between acquisitions."),
    "demonstration": ("Repeated demonstrations of the S seam; each lays the plate a little differently, so all "
                      "are compared in the plate's own frame. 'chords' plans the same demonstrations with "
                      "PlannerSettings(arcs=False)."),
    "execution": ("Programs executed by the simulated controller's motion model (blends included); on the paper "
                  "cell through the real arm's errors (pbdcell.robot.executed, as pbdcell sim-robot --cell-profile "
                  "paper), exact on the ideal one. Pen trace = tool centre where the torch is on, in the true user "
                  "frame: the calibration's error reaches the weld. 'true_frame' plans with the true frame (no "
                  "calibration error); 'recalibrated' shares the runs out over several calibrations (ISO 5725 "
                  "reproducibility); 'published_method' plans them with the published method's calibrations."),
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pbdcell qualify --simulated", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("qualify-simulated"),
                        help="directory for report.html, report.json and the PNGs (default ./qualify-simulated)")
    parser.add_argument("--quick", action="store_true", help="a few samples per stage (tests, a first look)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the whole campaign (default 1)")
    parser.add_argument("--cell", choices=sorted(PROFILES), default="paper",
                        help="error profile of the simulated cell: paper (the published real cell, every error "
                             "source on; default) or ideal (the published tip noise and nothing else)")
    parser.add_argument("--cell-seed", type=int, default=0,
                        help="which simulated cell of the profile: the seed of its static errors (the bar's field, "
                             "the TCP and taught-frame errors, the arm's accuracy; default 0)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    return parser


def plots(stages: dict, raw: dict) -> dict:
    tip = stages["tip"]
    out = {"tip": report_plots.tip_density(raw["tip"]["tip_deviation_camera_mm"], tip["axes"],
                                           tip["published_sigma_mm"]),
           "calibration": report_plots.calibration_scatter(stages["calibration"])}
    for reading in NOISE_READINGS:
        out[f"synthetic_calibration:{reading}"] = error_histograms(
            raw["synthetic"][reading], f"Synthetic test, sigma = 1 mm ({reading}), "
                                       f"{stages['synthetic_calibration']['trials']} trials")
    if raw["runs"]["arcs"]:
        out["execution"] = report_plots.form_error(raw["reference"], raw["runs"])
        if "path" in stages["execution"]["arcs"]:
            out["execution:path"] = report_plots.path_profile(
                raw["reference"], stages["execution"]["arcs"]["path"],
                "ISO 9283 along the S seam, lines + arcs, repeated demonstrations and runs")
    return out


def _steps(bar: ProgressBar, total: int):
    """A progress callback by label for `bar`, counting up to `total` (the bar ends its line there)."""
    done = 0
    bar(0, total, "")

    def step(label: str) -> None:
        nonlocal done
        done += 1
        bar(done, total, label)
    return step


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    campaign = replace(QUICK if args.quick else Campaign(), seed=args.seed, cell=args.cell, cell_seed=args.cell_seed)
    progress = None if args.no_progress else ProgressBar(sys.stderr)
    started = time.monotonic()
    stages, raw = run_simulated_campaign(campaign, progress)
    if campaign.cell != "ideal":
        steps = None if args.no_progress else _steps(ProgressBar(sys.stderr), validation.real_cell_steps(campaign))
        if steps:
            print("the real cell: pbdcell's methods and the error budget by ablation", file=sys.stderr)
        stages["real_cell"] = validation.real_cell_stage(campaign, stages, steps)
    report = assemble_report(stages, simulated=True, inputs={"campaign": campaign.to_dict()})
    report["elapsed_s"] = round(time.monotonic() - started, 1)
    try:
        files = write_report(args.out, report, plots(stages, raw), NOTES)
    except OSError as error:
        print(f"pbdcell qualify: error: cannot write the report to {args.out}: {error.strerror}", file=sys.stderr)
        return 1
    print("Error budget (repeatability per stage):\n" + budget.format_budget(report["budget"]))
    print("\nPublished experiments side by side:\n" + budget.format_side_by_side(report["side_by_side"]))
    if "real_cell" in stages:
        print("\n" + validation.format_real_cell(stages["real_cell"]))
    print(f"\nwrote {files['html']} and {files['json']} ({report['elapsed_s']} s)")
    return 0
