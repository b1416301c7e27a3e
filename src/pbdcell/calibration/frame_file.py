"""The frame file: what the calibrator writes and the planner reads (docs/calibration.md)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pbdcell.errors import PbdError

if TYPE_CHECKING:
    from .result import UserFrameFit

FRAME_SCHEMA = "pbdcell.frame"
FRAME_VERSION = 1
ORTHONORMAL_TOLERANCE = 1e-6


class FrameFileError(PbdError):
    """A frame document that is not a valid user frame."""


def frame_to_json(fit: UserFrameFit) -> dict:
    """The frame-file document of a fit; plain JSON types only."""
    return {
        "schema": FRAME_SCHEMA,
        "version": FRAME_VERSION,
        "origin": [float(v) for v in fit.origin_mocap_mm],
        "rotation": [[float(v) for v in row] for row in fit.R_mocap_from_user],
        "tip_radius_mm": fit.tip_radius_mm,
        "cuboid_height_mm": fit.cuboid_height_mm,
        "method": fit.method,
        "edge_angle_deg": fit.edge_angle_deg,
        "uncertainty": fit.uncertainty.to_json(),
        "diagnostics": fit.diagnostics.to_json(),
    }


def load_frame(document: dict) -> tuple[np.ndarray, np.ndarray]:
    """(origin_mocap_mm (3,), R_mocap_from_user (3, 3)) of a frame document, validated."""
    if not isinstance(document, dict):
        raise FrameFileError(f"a frame document is a JSON object, not {type(document).__name__}")
    if document.get("schema") != FRAME_SCHEMA:
        raise FrameFileError(f"not a frame document: schema is {document.get('schema')!r}, expected {FRAME_SCHEMA!r}")
    if document.get("version") != FRAME_VERSION:
        raise FrameFileError(f"frame version {document.get('version')!r} is not supported (this build reads {FRAME_VERSION})")
    try:
        origin = np.array(document["origin"], dtype=float)
        rotation = np.array(document["rotation"], dtype=float)
    except KeyError as missing:
        raise FrameFileError(f"frame document has no {missing.args[0]!r}") from None
    except (TypeError, ValueError) as error:
        raise FrameFileError(f"origin and rotation must be numbers: {error}") from None
    if origin.shape != (3,) or rotation.shape != (3, 3):
        raise FrameFileError(f"origin must be 3 numbers and rotation 3 rows of 3; got {origin.shape} and {rotation.shape}")
    if not (np.isfinite(origin).all() and np.isfinite(rotation).all()):
        raise FrameFileError("origin and rotation must be finite")
    deviation = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if deviation > ORTHONORMAL_TOLERANCE:
        raise FrameFileError(f"rotation is not orthonormal (R^T R deviates from I by {deviation:.2g})")
    if np.linalg.det(rotation) < 0:
        raise FrameFileError("rotation is a reflection (det -1): the frame must be right-handed")
    return origin, rotation
