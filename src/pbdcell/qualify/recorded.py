"""`pbdcell qualify report ...`: the qualification report from the cell's own recordings.

    pbdcell qualify report [--dwell DWELL.csv] [--calibrations calibrator.sqlite]
                           [--planner planner.sqlite] [--traces DIR] [--seam SEAM.json] --out DIR

Shell: reads the stores and files into arrays (`load_*`), then `recorded_stages` (pure)
computes the same sections as the simulated campaign. A stage without its recordings is
listed as missing, never guessed.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from pbdcell import seams as seam_geometry
from pbdcell.errors import PbdError
from pbdcell.form_error import planned_seam_paths
from pbdcell.planning import PlannerSettings
from pbdcell.planning.planner import smoothed_seams
from pbdcell.storage.calibrations import CalibrationStore
from pbdcell.storage.demonstrations import DemonstrationStore

from . import budget, report_plots, stages
from . import figures as fig
from .report_document import assemble_report
from .report_files import write_report

SEAM_KINDS = {"straight_seam": seam_geometry.straight_seam, "s_seam": seam_geometry.s_seam}


class RecordingError(PbdError):
    """A recording the report cannot read: missing file, wrong columns, unknown seam."""


# ---- loading (files) ----------------------------------------------------------------------
def _csv_rows(path: Path, columns: tuple[str, ...]) -> np.ndarray:
    try:
        with path.open(newline="") as handle:
            reader = csv.DictReader(handle)
            missing = [c for c in columns if c not in (reader.fieldnames or [])]
            if missing:
                raise RecordingError(f"{path}: needs the columns {', '.join(columns)}; missing {', '.join(missing)}")
            return np.array([[float(row[c]) for c in columns] for row in reader]).reshape(-1, len(columns))
    except OSError as error:
        raise RecordingError(f"cannot read {path}: {error.strerror}") from None
    except ValueError as error:
        raise RecordingError(f"{path}: a value is not a number ({error})") from None


def load_dwell(path: Path) -> np.ndarray:
    """Tip positions (N, 3), mocap mm, of the pointer resting on a fixed support (CSV t,x,y,z)."""
    return _csv_rows(path, ("t", "x", "y", "z"))[:, 1:]


def load_seam(path: Path, seam_id: str | None = None) -> seam_geometry.SeamPath:
    """The known seam, user frame: {"kind", "params"}, or a scenario truth file's "seams" (by id)."""
    try:
        document = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise RecordingError(f"cannot read the seam file {path}: {error}") from None
    if "seams" in document:
        seams = document["seams"]
        if not seams:
            raise RecordingError(f"{path} lists no seam")
        document = seams[seam_id] if seam_id in seams else next(iter(seams.values()))
    kind = document.get("kind")
    if kind not in SEAM_KINDS:
        raise RecordingError(f"{path}: seam kind {kind!r} unknown; use one of {', '.join(SEAM_KINDS)}")
    try:
        return SEAM_KINDS[kind](**document.get("params", {}))
    except (TypeError, PbdError) as error:
        raise RecordingError(f"{path}: bad seam parameters: {error}") from None


def load_calibrations(path: Path) -> list[dict]:
    """Every stored calibration's frame document, oldest first."""
    if not path.exists():
        raise RecordingError(f"no calibrator database at {path}")
    store = CalibrationStore(path)
    return [store.get(row["id"]).frame for row in reversed(store.history())]


def load_demonstrations(path: Path) -> list[dict]:
    """The newest plan of each demonstration with its samples: {plan, t_s, tip_mocap_mm}."""
    if not path.exists():
        raise RecordingError(f"no planner database at {path}")
    store = DemonstrationStore(path)
    out, seen = [], set()
    for row in store.plans():  # newest first
        if row["id"] in seen:
            continue
        seen.add(row["id"])
        samples = store.samples(row["demonstration_id"])
        out.append({"plan": store.plan(row["id"])["plan"], "t_s": samples[:, 0], "tip_mocap_mm": samples[:, 1:4]})
    return out


def load_traces(directory: Path) -> list[np.ndarray]:
    """Pen traces written by `pbdcell sim-robot --trace-out` (CSV or JSON): the points with the torch on."""
    if not directory.is_dir():
        raise RecordingError(f"no trace directory {directory}")
    traces = []
    for path in sorted(directory.iterdir()):
        if path.suffix.lower() == ".csv":
            rows = _csv_rows(path, ("x_mm", "y_mm", "z_mm", "process"))
            traces.append(stages.pen_points(rows[:, :3], rows[:, 3] > 0))
        elif path.suffix.lower() == ".json":
            data = json.loads(path.read_text())
            p, on = np.asarray(data["p_mm"], dtype=float).reshape(-1, 3), np.asarray(data["process"], dtype=bool)
            traces.append(stages.pen_points(p, on))
    return [t for t in traces if len(t)]


# ---- the stages (pure) --------------------------------------------------------------------
def _approximation(demonstrations: list[dict]) -> tuple[dict | None, list[np.ndarray]]:
    """Program vs smoothed demonstration for every seam planned; the smoothed paths (user frame)."""
    deviations, moves, smoothed_paths, tolerance = [], [], [], None
    for demo in demonstrations:
        plan = demo["plan"]
        frame = plan["user_frame"]
        tolerance = plan["tolerance_mm"]
        settings = PlannerSettings(tolerance_mm=plan["tolerance_mm"], arcs=plan["settings"].get("arcs", True),
                                   smoothing_window_s=plan["settings"].get("smoothing_window_s", 0.5),
                                   # plans made before the planner left lift-offs out kept every sample
                                   lift_off_mm=plan["settings"].get("lift_off_mm"))
        smoothed = smoothed_seams(demo["t_s"], demo["tip_mocap_mm"], frame["origin_mocap_mm"],
                                  frame["R_mocap_from_user"], settings)
        programmed = planned_seam_paths(plan)
        for path, polyline in zip(programmed.values(), smoothed.paths):  # both in demonstration order
            deviations.append(fig.two_sided_deviation(path, polyline))
            moves.append(len(path.elements))
            smoothed_paths.append(polyline)
    if not deviations:
        return None, []
    return stages.approximation_section(deviations, moves, tolerance), smoothed_paths


def recorded_stages(*, dwell_tip_mm=None, calibration_frames=None, demonstrations=None, traces=None,
                    seam=None) -> tuple[dict, list[str]]:
    """(stages, what is missing and why) from whatever recordings there are."""
    out, missing = {}, []
    if dwell_tip_mm is not None and len(dwell_tip_mm) >= 2:
        out["tip"] = stages.tip_section(dwell_tip_mm)
    else:
        missing.append("tip repeatability: no dwell recording (--dwell)")
    if calibration_frames and len(calibration_frames) >= 2:
        out["calibration"] = {"optimal": stages.calibration_section(
            [f["origin_mocap_mm"] for f in calibration_frames], [f["R_mocap_from_user"] for f in calibration_frames],
            [f["uncertainty"] for f in calibration_frames if f.get("uncertainty")] or None)}
    else:
        missing.append("calibration repeatability: fewer than 2 stored calibrations (--calibrations)")
    missing.append("synthetic calibration test: a simulation, see `pbdcell qualify --simulated`")
    if demonstrations:
        approximation, smoothed_paths = _approximation(demonstrations)
        section = {"demonstrations": len(demonstrations)}
        if approximation:
            section["approximation"] = {"arcs": approximation}
        if seam is not None and len(smoothed_paths) >= 2:
            try:
                section["precision"] = {"figures": fig.demonstration_precision(seam, smoothed_paths)}
            except fig.FigureError as error:
                missing.append(f"demonstration precision: {error}")
        elif seam is None:
            missing.append("demonstration precision: no known seam (--seam)")
        out["demonstration"] = section
    else:
        missing.append("demonstrations and path approximation: no planner database (--planner)")
    if traces and seam is not None:
        out["execution"] = {"arcs": stages.execution_section(seam, traces)}
    else:
        missing.append("form error: " + ("no pen traces (--traces)" if not traces else "no known seam (--seam)"))
    return out, missing


# ---- command line ---------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pbdcell qualify report", description=__doc__.splitlines()[0])
    parser.add_argument("--dwell", type=Path, help="CSV t,x,y,z (mocap mm): the pointer resting on a fixed support")
    parser.add_argument("--calibrations", type=Path, help="the calibrator's SQLite (every calibration made)")
    parser.add_argument("--planner", type=Path, help="the planner's SQLite (demonstrations and plans)")
    parser.add_argument("--traces", type=Path, help="directory of pen traces (pbdcell sim-robot --trace-out)")
    parser.add_argument("--seam", type=Path, help='the known seam, user frame: {"kind", "params"} or a truth file')
    parser.add_argument("--seam-id", help="which seam of a truth file (default the first)")
    parser.add_argument("--out", type=Path, required=True, help="directory for report.html, report.json, PNGs")
    return parser


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    try:
        seam = load_seam(args.seam, args.seam_id) if args.seam else None
        dwell = load_dwell(args.dwell) if args.dwell else None
        traces = load_traces(args.traces) if args.traces else None
        stages_, missing = recorded_stages(
            dwell_tip_mm=dwell,
            calibration_frames=load_calibrations(args.calibrations) if args.calibrations else None,
            demonstrations=load_demonstrations(args.planner) if args.planner else None,
            traces=traces, seam=seam)
    except PbdError as error:
        print(f"pbdcell qualify report: error: {error}", file=sys.stderr)
        return 1
    inputs = {k: str(v) if v else None for k, v in
              (("dwell", args.dwell), ("calibrations", args.calibrations), ("planner", args.planner),
               ("traces", args.traces), ("seam", args.seam))}
    report = assemble_report(stages_, simulated=False, inputs=inputs, missing=missing)
    try:
        files = write_report(args.out, report, _plots(stages_, dwell, seam, traces))
    except OSError as error:
        print(f"pbdcell qualify report: error: cannot write to {args.out}: {error.strerror}", file=sys.stderr)
        return 1
    print("Error budget (repeatability per stage):\n" + budget.format_budget(report["budget"]))
    for line in missing:
        print(f"missing: {line}")
    print(f"\nwrote {files['html']} and {files['json']}")
    return 0


def _plots(stages_: dict, dwell, seam, traces) -> dict:
    plots = {}
    if "tip" in stages_:
        plots["tip"] = report_plots.tip_density(dwell - dwell.mean(axis=0), stages_["tip"]["axes"])
    if "calibration" in stages_:
        plots["calibration"] = report_plots.calibration_scatter(stages_["calibration"])
    if "execution" in stages_:
        plots["execution"] = report_plots.form_error(seam, {"arcs": traces})
    return plots
