"""What a user-frame fit returns: the frame, its uncertainty and its diagnostics, as plain data."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .frame_file import frame_to_json
from .uncertainty import FrameUncertainty


@dataclass(frozen=True)
class EdgeDiagnostics:
    points_in: int
    points_kept: int
    trimmed_start: int  # resting points dropped at the start of the stroke
    trimmed_end: int
    rejected: tuple[int, ...]  # input indices of points rejected as lift-offs
    length_mm: float  # extent of the kept points along the edge
    corner_gap_mm: float  # from the corner to the nearest kept point, along the edge
    straightness_rms_mm: float  # RMS orthogonal distance of the kept points to their own line
    straightness_max_mm: float
    noise_sigma_mm: float  # per-axis noise estimated from that line

    def to_json(self) -> dict:
        return {
            "points_in": self.points_in,
            "points_kept": self.points_kept,
            "trimmed_start": self.trimmed_start,
            "trimmed_end": self.trimmed_end,
            "rejected": list(self.rejected),
            "length_mm": self.length_mm,
            "corner_gap_mm": self.corner_gap_mm,
            "straightness_rms_mm": self.straightness_rms_mm,
            "straightness_max_mm": self.straightness_max_mm,
            "noise_sigma_mm": self.noise_sigma_mm,
        }


@dataclass(frozen=True)
class FitDiagnostics:
    x: EdgeDiagnostics
    y: EdgeDiagnostics
    edge_model: str  # corner model the frame comes from: "perpendicular" or "free"
    perpendicularity_z: float  # (edge angle - 90 deg) / its sigma
    skew_mm: float  # closest distance between the two separately fitted lines
    chi2_per_dof: float  # of the joint corner fit; about 1 when the traces fit one corner
    warnings: tuple[str, ...]

    def to_json(self) -> dict:
        return {
            "x_line": self.x.to_json(),
            "y_line": self.y.to_json(),
            "edge_model": self.edge_model,
            "perpendicularity_z": self.perpendicularity_z,
            "skew_mm": self.skew_mm,
            "chi2_per_dof": self.chi2_per_dof,
            "warnings": list(self.warnings),
        }


@dataclass(frozen=True)
class UserFrameFit:
    """A fitted user frame: p_mocap = origin_mocap_mm + R_mocap_from_user @ p_user (mm)."""

    origin_mocap_mm: np.ndarray
    R_mocap_from_user: np.ndarray  # columns: user X, Y, Z axes in mocap coordinates
    edge_angle_deg: float  # measured angle from the X edge to the Y edge
    edge_angle_sigma_deg: float
    method: str
    tip_radius_mm: float
    cuboid_height_mm: float
    uncertainty: FrameUncertainty
    diagnostics: FitDiagnostics

    def __post_init__(self):
        self.origin_mocap_mm.setflags(write=False)
        self.R_mocap_from_user.setflags(write=False)

    @property
    def origin(self) -> np.ndarray:
        return self.origin_mocap_mm

    @property
    def rotation(self) -> np.ndarray:
        return self.R_mocap_from_user

    def to_json(self) -> dict:
        """The frame-file document (docs/calibration.md), plain JSON types only."""
        return frame_to_json(self)
