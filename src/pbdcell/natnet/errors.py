"""The one error type of the NatNet codec."""
from pbdcell.errors import PbdError


class NatNetError(PbdError):
    """A NatNet packet that cannot be decoded, or a message dict that cannot be encoded."""
