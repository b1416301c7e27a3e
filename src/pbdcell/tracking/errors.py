"""The error type of the tracking package (pointer models, tracking, pivot calibration)."""
from pbdcell.errors import PbdError


class TrackingError(PbdError):
    """An unusable pointer model, marker array or pivot data set."""
