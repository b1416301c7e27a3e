"""NatNet versions and the layout features each one switches on.

Every version test of the codec lives here, so a layout change is one line in one table.
Supported: 2.5 (the oldest version with real captures) up to any 4.x (4.3 and 4.4 add no
layout conditions to the SDK samples, so they decode as 4.2).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from .errors import NatNetError

OLDEST_SUPPORTED = (2, 5)
NEWEST_SUPPORTED_MAJOR = 4


@dataclass(frozen=True, eq=False)  # one cached instance per version: identity hash is enough, and cheap
class Layout:
    version: tuple[int, int]
    # frame
    rigid_body_markers: bool       # < 3.0: per-frame marker block inside each rigid body
    rigid_body_params: bool        # >= 2.6: int16 params (bit 0 tracking valid)
    labeled_marker_params: bool    # >= 2.6
    labeled_marker_residual: bool  # >= 3.0
    force_plates: bool             # >= 2.9
    devices: bool                  # >= 2.11
    assets: bool                   # >= 4.1
    section_sizes: bool            # >= 4.1: int32 byte count after every section count
    latency: bool                  # < 3.0: float32 "latency" (really seconds since start)
    timestamp: str | None          # struct code: None (2.5), "f" (2.6), "d" (2.7+)
    camera_timestamps: bool        # >= 3.0: three uint64 high-resolution stamps
    precision_timestamp: bool      # >= 4.1: uint32 seconds + uint32 fraction
    frame_params: bool             # >= 2.6
    # server info
    server_extension: bool         # >= 3.0: clock, data port, multicast fields
    # model definitions
    description_sizes: bool        # >= 4.1: int32 size after every description type
    rigid_body_description_markers: bool   # >= 3.0
    rigid_body_description_names: bool     # >= 4.0
    rigid_body_description_quaternion: bool  # >= 4.2
    device_descriptions: bool      # >= 3.0: force plate, device and camera descriptions
    asset_descriptions: bool       # >= 4.1


def parse_version(version) -> tuple[int, int]:
    """(major, minor) from a tuple/list of ints (extra parts ignored) or a "X.Y" string."""
    try:
        if isinstance(version, str):
            parts = [int(p) for p in version.strip().split(".")]
        else:
            parts = [int(p) for p in version]
        if len(parts) < 2 or isinstance(version, (bytes, bytearray)):
            raise ValueError
    except (TypeError, ValueError):
        raise NatNetError(f"NatNet version must be (major, minor) or 'X.Y', got {version!r}") from None
    major, minor = parts[0], parts[1]
    if (major, minor) < OLDEST_SUPPORTED or major > NEWEST_SUPPORTED_MAJOR or minor < 0:
        raise NatNetError(
            f"NatNet version {major}.{minor} is not supported (supported: 2.5 to {NEWEST_SUPPORTED_MAJOR}.x)")
    return major, minor


@lru_cache(maxsize=64)
def _layout(version: tuple[int, int]) -> Layout:
    v = version
    return Layout(
        version=v,
        rigid_body_markers=v < (3, 0),
        rigid_body_params=v >= (2, 6),
        labeled_marker_params=v >= (2, 6),
        labeled_marker_residual=v >= (3, 0),
        force_plates=v >= (2, 9),
        devices=v >= (2, 11),
        assets=v >= (4, 1),
        section_sizes=v >= (4, 1),
        latency=v < (3, 0),
        timestamp=None if v < (2, 6) else "f" if v < (2, 7) else "d",
        camera_timestamps=v >= (3, 0),
        precision_timestamp=v >= (4, 1),
        frame_params=v >= (2, 6),
        server_extension=v >= (3, 0),
        description_sizes=v >= (4, 1),
        rigid_body_description_markers=v >= (3, 0),
        rigid_body_description_names=v >= (4, 0),
        rigid_body_description_quaternion=v >= (4, 2),
        device_descriptions=v >= (3, 0),
        asset_descriptions=v >= (4, 1),
    )


_BY_VERSION: dict = {}


def layout(version) -> Layout:
    """The layout features of a NatNet version (cached: cheap to call per packet)."""
    try:
        return _BY_VERSION[version]
    except (KeyError, TypeError):  # TypeError: an unhashable version such as a list
        pass
    found = _layout(parse_version(version))
    if type(version) in (tuple, str) and len(_BY_VERSION) < 64:
        _BY_VERSION[version] = found
    return found
