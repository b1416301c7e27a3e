"""Pointer tracking: pointer models, per-frame tip tracking, pivot calibration.

Pure functions on plain data; the tracker service (services/tracker) is the shell that
feeds it mocap frames from the bus.
"""
from pbdcell.tracking.errors import TrackingError
from pbdcell.tracking.model import (
    PointerModel,
    default_pointer_model,
    load_pointer_model,
    pointer_model_dict,
)
from pbdcell.tracking.pivot import PivotResult, pivot_calibrate, poses_from_markers
from pbdcell.tracking.rigid_body import tip_from_rigid_body
from pbdcell.tracking.tracker import TipFit, TipResult, fit_rigid, track, track_fit
from pbdcell.tracking.tre import tip_jacobian, tre_rms_mm

__all__ = [
    "PivotResult",
    "PointerModel",
    "TipFit",
    "TipResult",
    "TrackingError",
    "default_pointer_model",
    "fit_rigid",
    "load_pointer_model",
    "pivot_calibrate",
    "pointer_model_dict",
    "poses_from_markers",
    "tip_from_rigid_body",
    "tip_jacobian",
    "track",
    "track_fit",
    "tre_rms_mm",
]
