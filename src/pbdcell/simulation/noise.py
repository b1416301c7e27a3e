"""Measurement imperfections of the simulated Motive: marker noise, occlusions,
dropped frames, ghost markers.

Marker noise is Gaussian with its own sigma along each axis of the camera frame (small
laterally, large along the depth axis), in two parts: one drawn per marker and frame,
and one shared by all markers of a frame (bar vibration, calibration drift). Only the
per-marker part makes the triangle misfit; both move the tip. With independent noise
alone the tip error would be far from isotropic laterally: the 170 mm shaft amplifies
the marker noise across the shaft but not along it. `calibrate_noise` sizes both parts
so that the *tracked tip* scatters with the published sigmas (0.014 / 0.015 / 0.15 mm,
the large one along depth) for the pointer on its isostatic support.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from pbdcell.simulation.world import World
from pbdcell.tracking.model import PointerModel
from pbdcell.tracking.tre import tip_jacobian

# Tip repeatability of the published cell, camera x / y / z (z = depth), mm (method.md).
PUBLISHED_TIP_SIGMA_MM = (0.014, 0.015, 0.15)


@dataclass(frozen=True)
class NoiseModel:
    marker_sigma_camera_mm: tuple[float, float, float]  # per marker, camera x / y / depth
    common_sigma_camera_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)  # shared per frame
    target_tip_sigma_camera_mm: tuple[float, float, float] = PUBLISHED_TIP_SIGMA_MM
    occlusion_rate_hz: float = 0.3  # per marker: how often one disappears
    occlusion_mean_s: float = 0.04  # how long it stays hidden (exponential)
    dropout_probability: float = 0.002  # per frame: the whole frame never arrives
    ghost_rate_hz: float = 0.2  # how often a ghost marker (a reflection) appears
    ghost_mean_s: float = 0.05
    ghost_distance_mm: tuple[float, float] = (30.0, 250.0)  # from the pointer's markers
    other_markers: bool = True  # stream the other objects' markers too
    reference_distance_mm: float = 1400.0  # the sigmas above hold at this distance from the bar
    distance_scaling: bool = True  # lateral sigma ~ distance, depth sigma ~ distance^2

    def without_events(self) -> "NoiseModel":
        """The same noise with no occlusions, dropouts or ghosts."""
        return replace(self, occlusion_rate_hz=0.0, dropout_probability=0.0, ghost_rate_hz=0.0)

    def noise_free(self) -> "NoiseModel":
        zero = (0.0, 0.0, 0.0)
        return replace(self.without_events(), marker_sigma_camera_mm=zero, common_sigma_camera_mm=zero)

    def to_dict(self) -> dict:
        data = asdict(self)
        data["marker_noise"] = (
            "Gaussian, sigma per camera axis (z = depth): marker_sigma drawn per marker and frame, "
            "common_sigma drawn per frame and added to every marker"
        )
        return data


def tip_variance_matrix(model: PointerModel, R_camera_from_pointer: np.ndarray) -> np.ndarray:
    """A[k, j]: tip variance along camera axis k per unit per-marker variance along axis j."""
    jacobian = tip_jacobian(model.markers_mm, model.tip_mm, R_camera_from_pointer)
    squared = jacobian**2  # (3, 3M), columns marker-major, x y z
    return np.stack([squared[:, j::3].sum(axis=1) for j in range(3)], axis=1)


def calibrate_noise(
    model: PointerModel,
    R_camera_from_pointer: np.ndarray,
    target_tip_sigma_mm=PUBLISHED_TIP_SIGMA_MM,
    *,
    independent_share: float = 0.5,
    independent_anisotropy=(1.0, 1.0, 10.0),
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(per-marker sigmas, common sigmas), camera x / y / depth, for the target tip sigmas.

    The per-marker part keeps the given anisotropy and is scaled until it produces
    `independent_share` of the target variance on the axis where it is amplified most;
    the common part, which reaches the tip unchanged, makes up the rest on every axis.
    """
    if not 0.0 <= independent_share <= 1.0:
        raise ValueError("independent_share must be within [0, 1]")
    a = tip_variance_matrix(model, R_camera_from_pointer)
    target = np.asarray(target_tip_sigma_mm, dtype=float) ** 2
    shape = np.asarray(independent_anisotropy, dtype=float) ** 2
    per_unit = a @ shape  # tip variance per unit scale of the per-marker variances
    scale = independent_share * float(np.min(target / per_unit))
    independent = scale * shape
    common = np.maximum(target - a @ independent, 0.0)
    return (
        tuple(float(v) for v in np.sqrt(independent)),
        tuple(float(v) for v in np.sqrt(common)),
    )


def predicted_tip_sigma_mm(
    model: PointerModel, R_camera_from_pointer, marker_sigma_mm, common_sigma_mm=(0.0, 0.0, 0.0)
) -> np.ndarray:
    """Tip sigma per camera axis for the given noise (linearised)."""
    a = tip_variance_matrix(model, np.asarray(R_camera_from_pointer))
    independent = a @ np.square(np.asarray(marker_sigma_mm, dtype=float))
    return np.sqrt(independent + np.square(np.asarray(common_sigma_mm, dtype=float)))


def marker_noise_mm(
    rng: np.random.Generator, markers_mm: np.ndarray, noise: NoiseModel, world: World
) -> np.ndarray:
    """Noise in mocap mm for markers (frames, markers, 3), drawn in the camera frame.

    Sigmas hold at `reference_distance_mm` from the bar; elsewhere the lateral ones grow
    with the distance and the depth one with its square (stereo triangulation).
    """
    frames, count = markers_mm.shape[:2]
    distance = np.linalg.norm(markers_mm - world.camera_position_mm, axis=2) / noise.reference_distance_mm
    growth = np.stack([distance, distance, distance**2], axis=-1) if noise.distance_scaling else 1.0
    camera = rng.standard_normal((frames, count, 3)) * np.asarray(noise.marker_sigma_camera_mm) * growth
    common_growth = growth.mean(axis=1, keepdims=True) if noise.distance_scaling else 1.0
    common = rng.standard_normal((frames, 1, 3)) * np.asarray(noise.common_sigma_camera_mm) * common_growth
    return (camera + common) @ world.R_mocap_from_camera.T


def event_spans(
    rng: np.random.Generator, frames: int, rate_hz: float, rate_per_s: float, mean_s: float
) -> list[tuple[int, int]]:
    """Frame ranges [start, stop) of events starting at `rate_per_s`, each lasting
    ~Exp(mean_s), at least one frame."""
    if rate_per_s <= 0 or frames == 0:
        return []
    starts = np.flatnonzero(rng.random(frames) < rate_per_s / rate_hz)
    lengths = np.maximum(1, np.round(rng.exponential(mean_s * rate_hz, len(starts)))).astype(int)
    return [(int(a), int(min(a + n, frames))) for a, n in zip(starts, lengths)]
