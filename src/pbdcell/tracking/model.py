"""The pointer model: marker and tip-ball positions in the pointer's own frame.

A model file is JSON (see docs/tracking.md). `load_pointer_model` validates a parsed
dict and returns a `PointerModel`; the tracker relies on the checks done here (finite
numbers, at least three markers, pairwise distances distinct by a margin so every
marker can be labelled from distances alone).
"""
from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from pbdcell.tracking.errors import TrackingError

# Design rule (algorithms.md 2.1): side lengths must differ by much more than the noise.
DEFAULT_MIN_SIDE_DIFFERENCE_MM = 10.0


@dataclass(frozen=True)
class PointerModel:
    """A calibrated pointer. All coordinates in the pointer frame, mm."""

    name: str
    markers_mm: np.ndarray  # (M, 3)
    tip_mm: np.ndarray  # (3,) tip-ball centre
    tip_radius_mm: float
    marker_diameter_mm: float = 9.5
    marker_noise_mm: np.ndarray | None = None  # (M,) per-marker sigma, if measured
    # Derived once, used on every frame by the tracker.
    distances_mm: np.ndarray = field(init=False, repr=False, compare=False)  # (M, M)
    marker_centroid_mm: np.ndarray = field(init=False, repr=False, compare=False)  # (3,)
    centred_markers_T: np.ndarray = field(init=False, repr=False, compare=False)  # (3, M)
    # The same as plain Python floats: the per-frame path is cheaper without numpy on 3-10 points.
    distances_list: list = field(init=False, repr=False, compare=False)  # [M][M]
    markers_list: list = field(init=False, repr=False, compare=False)  # [M][3]
    centred_markers_list: list = field(init=False, repr=False, compare=False)  # [M][3], minus the centroid
    marker_centroid_list: list = field(init=False, repr=False, compare=False)  # [3]
    tip_list: list = field(init=False, repr=False, compare=False)  # [3]
    # Three markers span a plane: each centred marker as (alpha, beta) on in-plane axes e1, e2,
    # and the proper frame (e1, e2, e1 x e2), for the tracker's closed-form fit. None for 4+ markers.
    plane_coordinates_list: list | None = field(init=False, repr=False, compare=False)  # [M][2]
    plane_axes_list: list | None = field(init=False, repr=False, compare=False)  # [e1, e2, n]

    def __post_init__(self) -> None:
        diff = self.markers_mm[:, None, :] - self.markers_mm[None, :, :]
        object.__setattr__(self, "distances_mm", np.sqrt((diff**2).sum(axis=2)))
        centroid = self.markers_mm.mean(axis=0)
        object.__setattr__(self, "marker_centroid_mm", centroid)
        object.__setattr__(self, "centred_markers_T", np.ascontiguousarray((self.markers_mm - centroid).T))
        object.__setattr__(self, "distances_list", self.distances_mm.tolist())
        object.__setattr__(self, "markers_list", self.markers_mm.tolist())
        object.__setattr__(self, "centred_markers_list", (self.markers_mm - centroid).tolist())
        object.__setattr__(self, "marker_centroid_list", centroid.tolist())
        object.__setattr__(self, "tip_list", np.asarray(self.tip_mm, dtype=float).tolist())
        coordinates = axes = None
        if len(self.markers_mm) == 3:
            centred = self.markers_mm - centroid
            _, _, vt = np.linalg.svd(centred)
            e1, e2 = vt[0], vt[1]
            axes = [e1.tolist(), e2.tolist(), np.cross(e1, e2).tolist()]
            coordinates = np.column_stack([centred @ e1, centred @ e2]).tolist()
        object.__setattr__(self, "plane_coordinates_list", coordinates)
        object.__setattr__(self, "plane_axes_list", axes)

    @property
    def marker_count(self) -> int:
        return len(self.markers_mm)


def _vector(value, what: str, length: int | None = 3) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TrackingError(f"pointer model: {what} must be numbers, got {value!r}") from None
    if length is not None and array.shape != (length,):
        raise TrackingError(f"pointer model: {what} must be {length} numbers, got {value!r}")
    if not np.all(np.isfinite(array)):
        raise TrackingError(f"pointer model: {what} must be finite, got {value!r}")
    return array


def load_pointer_model(
    data: dict, *, min_side_difference_mm: float = DEFAULT_MIN_SIDE_DIFFERENCE_MM
) -> PointerModel:
    """Validate a parsed pointer-model dict and build the model.

    Raises TrackingError naming the offending field if the model is unusable, in
    particular if two marker-pair distances are closer than `min_side_difference_mm`
    (the markers could then be confused with each other).
    """
    if not isinstance(data, dict):
        raise TrackingError(f"pointer model must be a JSON object, got {type(data).__name__}")
    for key in ("markers_mm", "tip_mm", "tip_radius_mm"):
        if key not in data:
            raise TrackingError(f"pointer model: missing field {key!r}")
    raw_markers = data["markers_mm"]
    if not isinstance(raw_markers, list) or len(raw_markers) < 3:
        raise TrackingError("pointer model: markers_mm must list at least 3 markers [x, y, z]")
    markers = np.array([_vector(m, f"markers_mm[{i}]") for i, m in enumerate(raw_markers)])
    tip = _vector(data["tip_mm"], "tip_mm")
    radius = float(_vector([data["tip_radius_mm"]], "tip_radius_mm", 1)[0])
    if radius < 0:
        raise TrackingError(f"pointer model: tip_radius_mm must be >= 0, got {radius}")
    diameter = float(_vector([data.get("marker_diameter_mm", 9.5)], "marker_diameter_mm", 1)[0])
    noise = None
    if data.get("marker_noise_mm") is not None:
        noise = _vector(data["marker_noise_mm"], "marker_noise_mm", len(markers))
        if np.any(noise < 0):
            raise TrackingError("pointer model: marker_noise_mm must be >= 0")
    model = PointerModel(
        name=str(data.get("name", "pointer")),
        markers_mm=markers,
        tip_mm=tip,
        tip_radius_mm=radius,
        marker_diameter_mm=diameter,
        marker_noise_mm=noise,
    )
    _check_distinguishable(model, min_side_difference_mm)
    _check_not_collinear(model)
    return model


def _check_distinguishable(model: PointerModel, margin_mm: float) -> None:
    pairs = list(itertools.combinations(range(model.marker_count), 2))
    for (i, j), (k, l) in itertools.combinations(pairs, 2):
        a, b = model.distances_mm[i, j], model.distances_mm[k, l]
        if abs(a - b) < margin_mm:
            raise TrackingError(
                f"pointer model {model.name!r}: distances m{i}-m{j} = {a:.2f} mm and "
                f"m{k}-m{l} = {b:.2f} mm differ by less than {margin_mm} mm; the markers "
                "cannot be told apart (make the triangle more scalene)"
            )


def _check_not_collinear(model: PointerModel) -> None:
    centred = model.markers_mm - model.markers_mm.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    if singular[1] < 1e-3 * singular[0]:
        raise TrackingError(f"pointer model {model.name!r}: markers are collinear; no orientation")


def pointer_model_dict(model: PointerModel) -> dict:
    """The JSON-able dict `load_pointer_model` reads back."""
    data = {
        "name": model.name,
        "units": "mm",
        "markers_mm": [[round(float(v), 4) for v in m] for m in model.markers_mm],
        "marker_diameter_mm": model.marker_diameter_mm,
        "tip_mm": [round(float(v), 4) for v in model.tip_mm],
        "tip_radius_mm": model.tip_radius_mm,
    }
    if model.marker_noise_mm is not None:
        data["marker_noise_mm"] = [float(v) for v in model.marker_noise_mm]
    return data


def default_pointer_model() -> PointerModel:
    """The pointer shipped in `pbdcell/data/pointer-default.json`."""
    text = resources.files("pbdcell").joinpath("data", "pointer-default.json").read_text("utf-8")
    return load_pointer_model(json.loads(text))


def tip_distance_from_markers_mm(model: PointerModel) -> float:
    """Distance of the tip-ball centre from the marker centroid."""
    return math.dist(model.tip_mm, model.markers_mm.mean(axis=0))
