"""Cuboid-edge calibration of the robot user frame in motion-capture coordinates.

`fit_user_frame` turns the X-line and Y-line tip traces into a `UserFrameFit`; its
`to_json()` is the frame file (`load_frame` reads one back). `cramer_rao_bound` gives the
statistical limit of a geometry, `verify_edge` checks a re-traced edge against a frame, and
`montecarlo` reproduces the published synthetic test.
"""
from .corner_model import FREE, PERPENDICULAR, cramer_rao_bound, fisher_information
from .errors import CalibrationError
from .fit import METHODS, fit_user_frame
from .result import EdgeDiagnostics, FitDiagnostics, UserFrameFit
from .frame_file import FRAME_SCHEMA, FRAME_VERSION, FrameFileError, frame_to_json, load_frame
from .traces import TraceFormatError, parse_trace_csv
from .uncertainty import FrameUncertainty, ball_corner_user
from .verify import verify_edge

__all__ = [
    "FREE",
    "FRAME_SCHEMA",
    "FRAME_VERSION",
    "METHODS",
    "PERPENDICULAR",
    "CalibrationError",
    "EdgeDiagnostics",
    "FitDiagnostics",
    "FrameFileError",
    "FrameUncertainty",
    "TraceFormatError",
    "UserFrameFit",
    "ball_corner_user",
    "cramer_rao_bound",
    "fisher_information",
    "fit_user_frame",
    "frame_to_json",
    "load_frame",
    "parse_trace_csv",
    "verify_edge",
]
