"""The report document (report.json): stages, budget, side-by-side table, as plain data."""
from __future__ import annotations

from . import budget
from .calibration_report import format_table

REPORT_SCHEMA = "pbdcell.qualify.report"
REPORT_VERSION = 1


def assemble_report(stages: dict, *, simulated: bool, inputs: dict, missing: list[str] | None = None) -> dict:
    """The whole report from its stage sections; `inputs` says what it was computed from."""
    stages = dict(stages)
    synthetic = stages.get("synthetic_calibration")
    if synthetic is not None:
        stages["synthetic_calibration"] = {**synthetic, "table": format_table(synthetic)}
    if simulated:
        cell = (inputs.get("campaign") or {}).get("cell", "ideal")
        title = (f"pbdcell qualification: simulated cell, profile '{cell}' "
                 + ("(published noise model only)" if cell == "ideal" else "(the real cell's error sources)"))
        executed = ("the exact motion model" if cell == "ideal" else
                    "the motion model through the robot's error sources (accuracy, TCP, taught frame, pen)")
        summary = ("A scripted campaign on the simulated cell: pointer on a support, repeated calibrations, "
                   f"repeated demonstrations of the S seam, planned and executed by {executed}, "
                   "measured against the simulator's truth. Every figure states how many samples it rests on.")
    else:
        title = "pbdcell qualification: recorded cell"
        summary = ("Figures computed from the cell's own recordings: " + ", ".join(
            f"{k} = {v}" for k, v in inputs.items() if v) + ". Every figure states how many samples it rests on.")
    return {
        "schema": REPORT_SCHEMA,
        "version": REPORT_VERSION,
        "title": title,
        "summary": summary,
        "simulated": simulated,
        "inputs": inputs,
        "stages": stages,
        "budget": budget.error_budget(stages, simulated=simulated),
        "side_by_side": budget.side_by_side(stages) if simulated else [],
        "missing": list(missing or []),
        "footer": "Vocabulary: ISO 5725 (trueness = bias of the mean; precision = standard deviation; "
                  "repeatability limit r = 2.8 s_r, reproducibility limit R = 2.8 s_R) and ISO 9283 "
                  "(AT_P path accuracy, RT_P path repeatability, AP/RP pose accuracy/repeatability). "
                  "Published figures: Antonelli & Astanin 2016.",
    }
