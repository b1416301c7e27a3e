"""The root of pbdcell's error types: every error a user can cause derives from it."""


class PbdError(Exception):
    """Bad input or a refused request, with a message the user can act on."""
