"""`pbdcell pointer`: pointer-model tools.

    pbdcell pointer pivot --csv POSES.csv [--json] [--name NAME] [--tip-radius MM] [--model-out FILE]

POSES.csv has a header row and either rigid-body poses (columns t,x,y,z,qx,qy,qz,qw; mm)
or marker positions (t,m0x,m0y,m0z,m1x,...; mm, three or more markers). With markers, the
output includes a pointer model (marker frame built from the data) ready for the tracker.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys

import numpy as np
from scipy.spatial.transform import Rotation

from pbdcell.tracking.errors import TrackingError
from pbdcell.tracking.model import PointerModel, load_pointer_model, pointer_model_dict
from pbdcell.tracking.pivot import PivotResult, pivot_calibrate, poses_from_markers

RIGID_BODY_COLUMNS = ["t", "x", "y", "z", "qx", "qy", "qz", "qw"]


def read_pose_csv(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(rotations, translations, marker-frame markers or None) from a poses CSV."""
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = [row for row in csv.reader(handle) if row and not row[0].startswith("#")]
    except OSError as error:
        raise TrackingError(f"cannot read {path}: {error.strerror}") from None
    if len(rows) < 2:
        raise TrackingError(f"{path}: need a header row and at least one pose")
    header = [name.strip().lower() for name in rows[0]]
    try:
        values = np.array([[float(v) for v in row] for row in rows[1:]])
    except ValueError as error:
        raise TrackingError(f"{path}: non-numeric value ({error})") from None
    if values.ndim != 2 or values.shape[1] != len(header):
        raise TrackingError(f"{path}: every row must have {len(header)} values like the header")
    if header == RIGID_BODY_COLUMNS:
        quaternions = values[:, 4:8]
        norms = np.linalg.norm(quaternions, axis=1)
        if np.any(np.abs(norms - 1) > 1e-3):
            raise TrackingError(f"{path}: quaternions (qx,qy,qz,qw) must be unit length")
        return Rotation.from_quat(quaternions).as_matrix(), values[:, 1:4], None
    marker_count = (len(header) - 1) // 3
    expected = ["t"] + [f"m{i}{axis}" for i in range(marker_count) for axis in "xyz"]
    if marker_count >= 3 and header == expected:
        rotations, translations, markers = poses_from_markers(values[:, 1:].reshape(len(values), -1, 3))
        return rotations, translations, markers
    raise TrackingError(
        f"{path}: header must be {','.join(RIGID_BODY_COLUMNS)} or t,m0x,m0y,m0z,m1x,...,m2z; "
        f"got {','.join(header)}"
    )


def result_dict(result: PivotResult, model: PointerModel | None) -> dict:
    data = {
        "tip_offset_mm": [float(v) for v in result.tip_offset_mm],
        "pivot_mm": [float(v) for v in result.pivot_mm],
        "residual_rms_mm": result.residual_rms_mm,
        "condition_number": result.condition_number,
        "rotation_spread_deg": list(result.rotation_spread_deg),
        "pose_count": result.pose_count,
        "warning": result.warning,
    }
    if model is not None:
        data["pointer_model"] = pointer_model_dict(model)
    return data


def _pivot(args: argparse.Namespace) -> int:
    rotations, translations, markers = read_pose_csv(args.csv)
    result = pivot_calibrate(rotations, translations)
    model = None
    if markers is not None:
        model = load_pointer_model(
            {
                "name": args.name,
                "markers_mm": markers.tolist(),
                "tip_mm": result.tip_offset_mm.tolist(),
                "tip_radius_mm": args.tip_radius,
            }
        )
    if args.model_out:
        if model is None:
            raise TrackingError("--model-out needs marker columns (a rigid-body CSV has no markers)")
        with open(args.model_out, "w", encoding="utf-8") as handle:
            json.dump(pointer_model_dict(model), handle, indent=2)
            handle.write("\n")
    if args.json:
        print(json.dumps(result_dict(result, model), indent=2))
        return 0
    offset = ", ".join(f"{v:.3f}" for v in result.tip_offset_mm)
    pivot = ", ".join(f"{v:.3f}" for v in result.pivot_mm)
    print(f"tip offset (pointer frame): [{offset}] mm")
    print(f"pivot (world):              [{pivot}] mm")
    print(f"residual RMS {result.residual_rms_mm:.3f} mm over {result.pose_count} poses, "
          f"condition number {result.condition_number:.1f}")
    if result.warning:
        print(f"warning: {result.warning}")
    if model is not None and not args.model_out:
        print("pointer model:")
        print(json.dumps(pointer_model_dict(model), indent=2))
    return 0


def parser() -> argparse.ArgumentParser:
    root = argparse.ArgumentParser(prog="pbdcell pointer", description="pointer-model tools")
    commands = root.add_subparsers(dest="command", required=True)
    pivot = commands.add_parser("pivot", help="tip offset from poses turned about the tip")
    pivot.add_argument("--csv", required=True, help="poses: t,x,y,z,qx,qy,qz,qw or t,m0x,...,m2z (mm)")
    pivot.add_argument("--json", action="store_true", help="print the result as JSON")
    pivot.add_argument("--name", default="pointer", help="name of the pointer model written")
    pivot.add_argument("--tip-radius", type=float, default=3.0, help="tip-ball radius, mm (default 3)")
    pivot.add_argument("--model-out", help="write the pointer model JSON to this file")
    pivot.set_defaults(run=_pivot)
    return root


def main(argv: list[str]) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except TrackingError as error:
        print(f"pbdcell pointer: {error}", file=sys.stderr)
        return 1
