"""The one error type of the calibration package."""
from pbdcell.errors import PbdError


class CalibrationError(PbdError):
    """Traces that cannot give a user frame (too few points, degenerate geometry, bad values)."""
