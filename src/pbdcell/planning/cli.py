"""`pbdcell plan`: a demonstration (CSV) and a user frame (JSON) in, a plan (JSON) out.

Exit codes: 0 done, 2 bad input (options, an unreadable or malformed CSV or frame), 1 the
plan could not be made or written.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import replace

import numpy as np

from pbdcell.calibration.frame_file import renamed_v1
from pbdcell.errors import PbdError
from pbdcell.planning.defaults import TRAVEL_ANGLE_DEG, WELD_SPEED_MM_S, WORK_ANGLE_DEG
from pbdcell.planning.plan_moves import MoveSettingsError, check_move_setting
from pbdcell.planning.plan_schema import MAX_COORDINATE_MM, validate_plan
from pbdcell.planning.planner import PlannerSettings, plan_demonstration
from pbdcell.planning.weld_setup import ANGLE_MODES, WeldSettings
from pbdcell.welding.joints import SIDES
from pbdcell.welding.schedules import JOINT_TYPES, load_library

MAX_TIME_S = 1e9          # about 30 years: a larger time stamp is not a clock reading
MAX_ID_CHARS = 200


class PlanInputError(PbdError):
    """A tip CSV or frame file that cannot be read."""


def read_tip_orientations(path: str) -> np.ndarray | None:
    """(N, 4) pointer orientations [qx, qy, qz, qw] when the CSV has columns qx,qy,qz,qw after t,x,y,z."""
    with open(path, newline="") as file:
        rows = list(csv.reader(file))
    header = [name.strip().lower() for name in rows[0]]
    if header[4:8] != ["qx", "qy", "qz", "qw"]:
        return None
    quats = []
    for line_number, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        try:
            quats.append([float(cell) for cell in row[4:8]] if len(row) >= 8 else [math.nan] * 4)
        except ValueError:
            raise PlanInputError(f"{path}, line {line_number}: qx,qy,qz,qw must be numbers: {','.join(row)!r}") from None
    return np.array(quats)


def read_tip_csv(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Columns t,x,y,z (s, mm, mocap frame) after one header line (more columns are ignored here)."""
    try:
        with open(path, newline="", encoding="utf-8") as file:
            rows = list(csv.reader(file))
    except OSError as error:
        raise PlanInputError(f"cannot read the tip CSV {path}: {error.strerror}") from None
    except UnicodeDecodeError as error:
        raise PlanInputError(f"{path} is not UTF-8 text (byte {error.start}): a CSV of t,x,y,z is") from None
    except csv.Error as error:
        raise PlanInputError(f"{path} is not a readable CSV: {error}") from None
    if not rows:
        raise PlanInputError(f"{path} is empty: expected a header line t,x,y,z and one row per frame")
    header = [name.strip().lower() for name in rows[0]]
    if header[:4] != ["t", "x", "y", "z"]:
        raise PlanInputError(f"{path}: the header must start t,x,y,z, got {','.join(rows[0])!r}")
    values, line_numbers = [], []
    for line_number, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        try:
            numbers = [float(cell) for cell in row[:4]]
        except ValueError:
            raise PlanInputError(f"{path}, line {line_number}: not four numbers: {','.join(row)!r}") from None
        if len(numbers) < 4 or not all(math.isfinite(v) for v in numbers):
            raise PlanInputError(f"{path}, line {line_number}: expected four finite numbers t,x,y,z, "
                                 f"got {','.join(row)[:80]!r}")
        if abs(numbers[0]) > MAX_TIME_S or any(abs(v) > MAX_COORDINATE_MM for v in numbers[1:]):
            raise PlanInputError(f"{path}, line {line_number}: out of range (|t| <= {MAX_TIME_S:g} s, "
                                 f"|x|, |y|, |z| <= {MAX_COORDINATE_MM:g} mm), got {','.join(row)[:80]!r}")
        values.append(numbers)
        line_numbers.append(line_number)
    if not values:
        raise PlanInputError(f"{path} has a header but no frames")
    data = np.array(values)
    backwards = np.flatnonzero(np.diff(data[:, 0]) <= 0)
    if len(backwards):
        i = int(backwards[0])
        raise PlanInputError(f"{path}, line {line_numbers[i + 1]}: times must increase, but t={data[i + 1, 0]!r} s "
                             f"follows t={data[i, 0]!r} s")
    return data[:, 0], data[:, 1:4]


def read_frame(path: str) -> tuple[np.ndarray, np.ndarray, str | None]:
    """(origin, rotation, calibration id) from the calibrator's frame JSON."""
    try:
        with open(path, encoding="utf-8") as file:
            frame = json.load(file)
    except OSError as error:
        raise PlanInputError(f"cannot read the frame file {path}: {error.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise PlanInputError(f"{path} is not JSON: {error}") from None
    except RecursionError:
        raise PlanInputError(f"{path} is not a frame: JSON nested too deeply") from None
    frame = renamed_v1(frame) if isinstance(frame, dict) else frame  # frame format 1's names are read too
    if not isinstance(frame, dict) or "origin_mocap_mm" not in frame or "R_mocap_from_user" not in frame:
        raise PlanInputError(f"{path}: a frame needs 'origin_mocap_mm' [x, y, z] and 'R_mocap_from_user' "
                             f"(3x3, row-major; frame format 1's 'origin' and 'rotation' are read too)")
    try:
        origin = np.array(frame["origin_mocap_mm"], dtype=float)
        rotation = np.array(frame["R_mocap_from_user"], dtype=float)
    except (TypeError, ValueError):
        raise PlanInputError(f"{path}: 'origin_mocap_mm' and 'R_mocap_from_user' must be numbers") from None
    if origin.shape != (3,) or rotation.shape != (3, 3):
        raise PlanInputError(f"{path}: 'origin_mocap_mm' must have 3 numbers and 'R_mocap_from_user' 3 rows of 3, "
                             f"got shapes {origin.shape} and {rotation.shape}")
    if not (np.all(np.isfinite(origin)) and np.all(np.isfinite(rotation))):
        raise PlanInputError(f"{path}: 'origin_mocap_mm' and 'R_mocap_from_user' must be finite numbers")
    if np.any(np.abs(origin) > MAX_COORDINATE_MM):
        raise PlanInputError(f"{path}: origin {origin.tolist()} mm is beyond +-{MAX_COORDINATE_MM:g} mm")
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) <= 0:
        raise PlanInputError(f"{path}: 'R_mocap_from_user' is not a proper rotation matrix (orthonormal, det +1)")
    calibration_id = frame.get("calibration_id", frame.get("id"))
    if calibration_id is not None:
        calibration_id = identifier(str(calibration_id), f"{path}: calibration id")
    return origin, rotation, calibration_id


def identifier(text: str, what: str) -> str:
    """An id recorded in the plan (and later in programs and logs): one printable line."""
    if not text or len(text) > MAX_ID_CHARS or any(ord(c) < 32 or 127 <= ord(c) < 160 for c in text):
        raise PlanInputError(f"{what} {text[:40]!r}: use 1-{MAX_ID_CHARS} printable characters (no newline)")
    return text


def _option(name: str):
    """An argparse type: a finite number in the move setting's range."""
    def parse(text: str) -> float:
        try:
            return check_move_setting(name, text)
        except MoveSettingsError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    parse.__name__ = name
    return parse


def _millimetres(what: str, smallest: float, *, smallest_allowed: bool):
    """An argparse type: a finite number of mm from `smallest` (included or not) to 100."""
    interval = f"[{smallest:g}, 100]" if smallest_allowed else f"({smallest:g}, 100]"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and (value >= smallest if smallest_allowed else value > smallest) and value <= 100):
            raise argparse.ArgumentTypeError(f"{what} must be a number in {interval} mm, got {text!r}")
        return value
    parse.__name__ = what
    return parse


_tolerance = _millimetres("the tolerance", 0, smallest_allowed=False)
_lift_off = _millimetres("the lift-off threshold", 0, smallest_allowed=True)


def _demonstration_id(text: str) -> str:
    try:
        return identifier(text, "demonstration id")
    except PlanInputError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pbdcell plan", description="Turn a demonstration into a program plan "
                                                                      "(format v3, docs/plan-format.md).")
    parser.add_argument("--tip-csv", required=True, help="tip stream: header t,x,y,z then s, mm (mocap frame)")
    parser.add_argument("--frame", required=True, help="user frame JSON: origin_mocap_mm, R_mocap_from_user (p_mocap = o + R p_user)")
    parser.add_argument("--out", required=True, help="where to write the plan JSON")
    parser.add_argument("--tolerance", type=_tolerance, default=0.2, help="path approximation tolerance, mm (0.2)")
    parser.add_argument("--weld-speed", type=_option("weld_speed_mm_s"), help=f"mm/s ({WELD_SPEED_MM_S:g} without a weld schedule)")
    parser.add_argument("--safe-height", type=_option("safe_height_mm"),
                        help="mm above the work for approach and retract (50)")
    parser.add_argument("--work-angle", type=_option("work_angle_deg"), help=f"deg ({WORK_ANGLE_DEG:g}: square to the plate)")
    parser.add_argument("--travel-angle", type=_option("travel_angle_deg"), help=f"deg, positive = push ({TRAVEL_ANGLE_DEG:g})")
    parser.add_argument("--lines-only", action="store_true", help="no circular moves")
    parser.add_argument("--lift-off", type=_lift_off, default=0.3,
                        help="mm: seam samples this far above the ball's seat are out of the joint, and the path "
                             "bridges them (0.3); 0 keeps every sample")
    parser.add_argument("--joint", choices=JOINT_TYPES, help="joint type of every seam (butt)")
    parser.add_argument("--side", choices=SIDES, help="side of travel the wall is on (fillet, lap, corner); "
                                                      "default: from the demonstration")
    parser.add_argument("--schedule", help="weld schedule of every seam (default: the library's for the joint)")
    parser.add_argument("--schedules", help="a weld schedule library JSON (default: the one shipped)")
    parser.add_argument("--angles", choices=ANGLE_MODES, help="joint: the joint's angles (default); taught: the "
                                                              "pointer's own (needs qx,qy,qz,qw columns)")
    parser.add_argument("--joint-angle", type=float, help="deg from the plate toward the wall (joint's nominal)")
    parser.add_argument("--seam", action="append", default=[], metavar="ID:KEY=VALUE",
                        help="per seam, repeatable: e.g. seam-2:joint=fillet, seam-2:side=left, "
                             "seam-1:schedule=steel-0.8-butt-1.6, seam-1:travel_angle_deg=5, seam-1:weave=sine/2/1.5")
    parser.add_argument("--plan-format", type=int, choices=(1, 2, 3), default=3,
                        help="3: welding, units in the move names, orientation as a quaternion (default); "
                             "2: the same in format 2's names (Comau ZYZ); 1: for gateways that know only format 1")
    parser.add_argument("--demonstration-id", type=_demonstration_id, help="recorded in the plan")
    return parser


def _per_seam(items: list[str]) -> dict:
    seams: dict = {}
    for item in items:
        try:
            seam_id, assignment = item.split(":", 1)
            key, value = assignment.split("=", 1)
        except ValueError:
            raise PlanInputError(f"--seam {item!r}: expected ID:KEY=VALUE, e.g. seam-2:joint=fillet") from None
        if key in ("joint_angle_deg", "travel_angle_deg"):
            try:
                value = float(value)
            except ValueError:
                raise PlanInputError(f"--seam {item!r}: {key} must be a number") from None
        if key == "weave":
            try:
                pattern, amplitude, frequency = value.split("/")
                value = {"pattern": pattern, "amplitude_mm": float(amplitude), "frequency_hz": float(frequency)}
            except ValueError:
                raise PlanInputError(f"--seam {item!r}: weave is PATTERN/AMPLITUDE_MM/FREQUENCY_HZ, "
                                     f"e.g. sine/2/1.5") from None
        seams.setdefault(seam_id, {})[key] = value
    return seams


def _settings(args: argparse.Namespace) -> PlannerSettings:
    weld = {name: value for name, value in (("joint", args.joint), ("side", args.side), ("schedule", args.schedule),
                                            ("angles", args.angles), ("joint_angle_deg", args.joint_angle))
            if value is not None}
    settings = PlannerSettings(tolerance_mm=args.tolerance, arcs=not args.lines_only, plan_format=args.plan_format,
                               lift_off_mm=args.lift_off or None, weld=WeldSettings(**weld, seams=_per_seam(args.seam)))
    overrides = {name: value for name, value in (("weld_speed_mm_s", args.weld_speed),
                                                 ("safe_height_mm", args.safe_height),
                                                 ("work_angle_deg", args.work_angle),
                                                 ("travel_angle_deg", args.travel_angle)) if value is not None}
    return replace(settings, moves=replace(settings.moves, **overrides))


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    try:
        t_s, tip_mocap_mm = read_tip_csv(args.tip_csv)
        orientations = read_tip_orientations(args.tip_csv)
        origin, rotation, calibration_id = read_frame(args.frame)
        library = None
        if args.schedules:
            try:
                with open(args.schedules) as file:
                    library = load_library(file.read(), args.schedules)
            except OSError as error:
                raise PlanInputError(f"cannot read the schedule library {args.schedules}: {error.strerror}") from None
    except PbdError as error:
        print(f"pbdcell plan: {error}", file=sys.stderr)
        return 2
    try:
        plan = plan_demonstration(t_s, tip_mocap_mm, origin, rotation, _settings(args),
                                  demonstration_id=args.demonstration_id, calibration_id=calibration_id,
                                  tip_orientation_xyzw=orientations, schedules=library)
        validate_plan(plan)
        text = json.dumps(plan, indent=1, allow_nan=False) + "\n"  # strict JSON: no NaN or Infinity
    except PbdError as error:
        print(f"pbdcell plan: {error}", file=sys.stderr)
        return 1
    except ValueError as error:
        print(f"pbdcell plan: the plan cannot be written as JSON: {error}", file=sys.stderr)
        return 1
    try:
        with open(args.out, "w", encoding="utf-8") as file:
            file.write(text)
    except OSError as error:
        print(f"pbdcell plan: cannot write {args.out}: {error.strerror or error}", file=sys.stderr)
        return 1
    for seam in plan["seams"]:
        weld = seam.get("weld")
        welding = "" if weld is None else (
            f"; {weld['joint']}{' wall ' + weld['side'] if weld['side'] else ''}, work {weld['work_angle_deg']:g} deg, "
            f"travel {weld['travel_angle_deg']:g} deg, schedule {weld['schedule']}")
        print(f"{seam['id']}: {seam['lines']} lines + {seam['arcs']} arcs, {seam['length_mm']:.1f} mm, "
              f"max deviation {seam['max_deviation_mm']:.3f} mm{welding}")
    for warning in plan["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"{len(plan['moves'])} moves -> {args.out}")
    return 0
