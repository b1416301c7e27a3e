"""Ground-truth seam geometry: lines and circular arcs joined end to end.

Everything is in the robot user frame, in mm. A `SeamPath` is parametrised by arc
length `s` (0 at the start, `length` at the end); simulators walk a virtual operator
along it and tests measure form errors against `distance_to`, which is exact (no
sampling).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pbdcell.errors import PbdError

# Elements must meet within this distance to form one continuous path (mm).
JOIN_TOLERANCE_MM = 1e-6


class SeamError(PbdError):
    """A seam that is not geometry: degenerate elements or a broken path."""


def _vector3(value, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise SeamError(f"{name} must be three finite numbers (mm), got {value!r}")
    return array


@dataclass(frozen=True, eq=False)
class Line:
    """A straight segment from `start` to `end` (mm)."""

    start: np.ndarray
    end: np.ndarray
    length: float = field(init=False)
    direction: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        start, end = _vector3(self.start, "line start"), _vector3(self.end, "line end")
        length = float(np.linalg.norm(end - start))
        if length <= JOIN_TOLERANCE_MM:
            raise SeamError(f"a line needs two distinct points, got {start.tolist()} twice")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "direction", (end - start) / length)

    def points_at(self, s: np.ndarray) -> np.ndarray:
        """Points at arc lengths `s` (N,) from the start, clamped to the segment."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        return self.start + s[:, None] * self.direction

    def tangents_at(self, s: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.direction, (np.size(s), 3)).copy()

    def distance_to(self, points: np.ndarray) -> np.ndarray:
        along = np.clip((points - self.start) @ self.direction, 0.0, self.length)
        nearest = self.start + along[:, None] * self.direction
        return np.linalg.norm(points - nearest, axis=1)


@dataclass(frozen=True, eq=False)
class Arc:
    """The circular arc from `start` through `via` to `end` (mm).

    `normal` is oriented so that the arc runs counter-clockwise about it;
    `sweep_rad` is the angle it turns through, in (0, 2 pi).
    """

    start: np.ndarray
    via: np.ndarray
    end: np.ndarray
    centre: np.ndarray = field(init=False)
    radius: float = field(init=False)
    normal: np.ndarray = field(init=False)
    sweep_rad: float = field(init=False)
    length: float = field(init=False)
    # In-plane basis: e1 points from the centre to the start, e2 = normal x e1.
    _e1: np.ndarray = field(init=False, repr=False)
    _e2: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        start = _vector3(self.start, "arc start")
        via = _vector3(self.via, "arc via")
        end = _vector3(self.end, "arc end")
        centre, normal = circle_through(start, via, end)
        radius = float(np.linalg.norm(start - centre))
        e1 = (start - centre) / radius
        e2 = np.cross(normal, e1)
        sweep = _ccw_angle(end - centre, e1, e2)
        for name, value in (("start", start), ("via", via), ("end", end), ("centre", centre),
                            ("radius", radius), ("normal", normal), ("sweep_rad", sweep),
                            ("length", radius * sweep), ("_e1", e1), ("_e2", e2)):
            object.__setattr__(self, name, value)

    @property
    def sweep_deg(self) -> float:
        return float(np.degrees(self.sweep_rad))

    def points_at(self, s: np.ndarray) -> np.ndarray:
        angle = np.clip(np.asarray(s, dtype=float), 0.0, self.length) / self.radius
        return self.centre + self.radius * (np.cos(angle)[:, None] * self._e1
                                            + np.sin(angle)[:, None] * self._e2)

    def tangents_at(self, s: np.ndarray) -> np.ndarray:
        angle = np.clip(np.asarray(s, dtype=float), 0.0, self.length) / self.radius
        return -np.sin(angle)[:, None] * self._e1 + np.cos(angle)[:, None] * self._e2

    def distance_to(self, points: np.ndarray) -> np.ndarray:
        offset = points - self.centre
        height = offset @ self.normal
        in_plane = offset - height[:, None] * self.normal
        angle = _ccw_angle(in_plane, self._e1, self._e2)
        to_circle = np.hypot(height, np.linalg.norm(in_plane, axis=1) - self.radius)
        # Outside the arc's wedge the nearest point is one of its ends.
        to_ends = np.minimum(np.linalg.norm(points - self.start, axis=1),
                             np.linalg.norm(points - self.end, axis=1))
        return np.where(angle <= self.sweep_rad, to_circle, to_ends)


def circle_through(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and unit normal of the circle through a, b, c (normal: a->b->c runs CCW)."""
    ab, bc = b - a, c - b
    normal = np.cross(ab, bc)
    norm = float(np.linalg.norm(normal))
    if norm <= 1e-9 * max(float(np.dot(ab, ab) + np.dot(bc, bc)), 1e-300):
        raise SeamError(f"an arc needs three points not on one line, got "
                        f"{a.tolist()}, {b.tolist()}, {c.tolist()}")
    u, v = a - c, b - c
    u_cross_v = np.cross(u, v)
    centre = c + np.cross(np.dot(u, u) * v - np.dot(v, v) * u, u_cross_v) / (2.0 * np.dot(u_cross_v, u_cross_v))
    return centre, normal / norm


def _ccw_angle(vectors: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray | float:
    """Angle of `vectors` counter-clockwise from e1 towards e2, in [0, 2 pi)."""
    return np.mod(np.arctan2(vectors @ e2, vectors @ e1), 2.0 * np.pi)


SeamElement = Line | Arc


class SeamPath:
    """Lines and arcs joined end to end, parametrised by arc length (mm)."""

    def __init__(self, elements: list[SeamElement]):
        if not elements:
            raise SeamError("a seam path needs at least one line or arc")
        for index, (before, after) in enumerate(zip(elements, elements[1:])):
            gap = float(np.linalg.norm(after.start - before.end))
            if gap > JOIN_TOLERANCE_MM:
                raise SeamError(f"seam element {index + 1} starts {gap:.6g} mm away from the end "
                                f"of element {index}; elements must join end to end")
        self.elements: tuple[SeamElement, ...] = tuple(elements)
        self._starts_s = np.concatenate([[0.0], np.cumsum([e.length for e in elements])])
        self.length = float(self._starts_s[-1])

    @property
    def start(self) -> np.ndarray:
        return self.elements[0].start

    @property
    def end(self) -> np.ndarray:
        return self.elements[-1].end

    def _locate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element index and arc length within it for each s (clamped to the path)."""
        s = np.clip(np.asarray(s, dtype=float).reshape(-1), 0.0, self.length)
        index = np.clip(np.searchsorted(self._starts_s, s, side="right") - 1, 0, len(self.elements) - 1)
        return index, s - self._starts_s[index]

    def _evaluate(self, s: np.ndarray, method: str) -> np.ndarray:
        index, local_s = self._locate(s)
        out = np.empty((index.size, 3))
        for i, element in enumerate(self.elements):
            mask = index == i
            if mask.any():
                out[mask] = getattr(element, method)(local_s[mask])
        return out

    def points_at(self, s) -> np.ndarray:
        """(N, 3) points at arc lengths `s` (mm), clamped to [0, length]."""
        return self._evaluate(s, "points_at")

    def tangents_at(self, s) -> np.ndarray:
        """(N, 3) unit tangents (direction of travel) at arc lengths `s`."""
        return self._evaluate(s, "tangents_at")

    def point_at(self, s: float) -> np.ndarray:
        return self.points_at([s])[0]

    def tangent_at(self, s: float) -> np.ndarray:
        return self.tangents_at([s])[0]

    def sample(self, spacing_mm: float) -> np.ndarray:
        """Points evenly spaced by at most `spacing_mm`, both ends included."""
        if not spacing_mm > 0:
            raise SeamError(f"sample spacing must be positive, got {spacing_mm!r} mm")
        count = int(np.ceil(self.length / spacing_mm)) + 1
        return self.points_at(np.linspace(0.0, self.length, count))

    def distance_to(self, points) -> np.ndarray:
        """Exact distance (mm) of each of the (N, 3) `points` to the path."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if points.ndim != 2 or points.shape[1] != 3:
            raise SeamError(f"points must be an (N, 3) array, got shape {points.shape}")
        return np.min([element.distance_to(points) for element in self.elements], axis=0)


def straight_seam(start, end) -> SeamPath:
    return SeamPath([Line(start, end)])


def s_seam(start=(0.0, 0.0, 0.0), line_mm: float = 80.0, radius_mm: float = 60.0,
           direction_deg: float = 0.0, z_mm: float = 0.0) -> SeamPath:
    """The S seam of issue 4 in the plane z = z_mm.

    A `line_mm` line along `direction_deg` (from user X, about +Z), a 180 deg arc of
    `radius_mm` turning left, a 180 deg arc turning right, and a final `line_mm` line
    parallel to the first. `start` gives x and y; its z is replaced by `z_mm`.
    """
    p0 = _vector3(start, "S seam start").copy()
    p0[2] = z_mm
    angle = np.radians(direction_deg)
    forward = np.array([np.cos(angle), np.sin(angle), 0.0])
    left = np.array([-forward[1], forward[0], 0.0])
    p1 = p0 + line_mm * forward
    p2 = p1 + 2 * radius_mm * left
    p3 = p2 + 2 * radius_mm * left
    return SeamPath([
        Line(p0, p1),
        Arc(p1, p1 + radius_mm * (left + forward), p2),    # heading +forward, turns left
        Arc(p2, p2 + radius_mm * (left - forward), p3),    # heading -forward, turns right
        Line(p3, p3 + line_mm * forward),
    ])
