"""From a demonstration to a program plan: the whole pipeline as one pure function.

tip stream (mocap frame) -> user frame -> uniform grid -> seams (segmentation) ->
smoothed path of each seam -> lines and arcs within the tolerance (fitting) -> moves
with torch state and orientation (plan_moves) -> plan v3 (or v2, v1 on request).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Iterable

import numpy as np

from pbdcell.errors import PbdError
from pbdcell.planning.fitting import fit_lines_and_arcs, max_deviation
from pbdcell.planning.lift_off import smoothed_without_lift_offs
from pbdcell.planning.plan_moves import MoveSettings, SeamFit, plan_moves
from pbdcell.planning.plan_schema import PLAN_FORMAT_VERSION, PLAN_SCHEMA_ID
from pbdcell.planning.plan_schema_v2 import PLAN_V2_FORMAT_VERSION, PLAN_V2_SCHEMA_ID
from pbdcell.planning.plan_schema_v3 import PLAN_V3_FORMAT_VERSION, PLAN_V3_SCHEMA_ID, QUAT, RENAMED_MOVE_FIELDS
from pbdcell.planning.weld_checks import weld_findings
from pbdcell.planning.segmentation import SeamCommand, SeamSpan, SegmentationRules, segment_track
from pbdcell.planning.plan_moves import travel_directions
from pbdcell.planning.weld_checks import MAX_TURN_DEG
from pbdcell.planning.weld_setup import WeldSettings, max_arc_sweep_deg, pointer_axes_user, resolve_seam_weld

# The torch turn the planner allows within one circular move: under the gateway's limit
# (weld_checks.MAX_TURN_DEG) with room for the chord-based travel directions at its ends.
WELD_TURN_LIMIT_DEG = MAX_TURN_DEG - 15.0
from pbdcell.planning.smoothing import (attach_ends, collapse_ends, noise_sigma_mm, resample_uniform, smoothed_positions,
                                        smoothing_gain, thin_polyline)


class DemonstrationError(PbdError):
    """A demonstration or frame the planner cannot use."""


@dataclass(frozen=True)
class PlannerSettings:
    tolerance_mm: float = 0.2            # path approximation, end to end (see noise_margin_sigmas)
    smoothing_window_s: float = 0.5      # Savitzky-Golay window over the tip stream
    preserve_corners: bool = True        # one-sided fits where a centred one would cut a corner
    noise_margin_sigmas: float = 3.0     # share of the tolerance kept for the smoothed path's own error
    arcs: bool = True                    # False: lines only
    max_arc_sweep_deg: float = 240.0
    # Seam samples this far above the ball's seat are out of the joint: the path bridges them
    # (planning.lift_off); None keeps every sample (as the published method does).
    lift_off_mm: float | None = 0.3
    moves: MoveSettings = field(default_factory=MoveSettings)
    segmentation: SegmentationRules = field(default_factory=SegmentationRules)
    weld: WeldSettings = field(default_factory=WeldSettings)   # joints, sides, angles, schedules (format 2)
    # 3: welding (schedules per seam), units in the move names, orientation as a quaternion;
    # 2: the same welding data in format 2's names (Comau ZYZ); 1: motions and torch on/off only.
    plan_format: int = 3

    def __post_init__(self) -> None:
        if self.plan_format not in (1, 2, 3):
            raise DemonstrationError(f"plan_format must be 1, 2 or 3, got {self.plan_format!r}")
        if not 0 < self.tolerance_mm <= 100:
            raise DemonstrationError(f"the tolerance must be a number in (0, 100] mm, got {self.tolerance_mm!r} mm")
        if not 0 < self.smoothing_window_s <= 60:
            raise DemonstrationError(f"smoothing_window_s must be positive, got {self.smoothing_window_s!r}")
        if self.lift_off_mm is not None and not 0 < self.lift_off_mm <= 100:
            raise DemonstrationError(f"lift_off_mm must be in (0, 100] mm or None (keep every sample), "
                                     f"got {self.lift_off_mm!r}")


def _check_demonstration(t_s, p_mm) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(p_mm, dtype=float)
    if t.ndim != 1 or p.shape != (len(t), 3):
        raise DemonstrationError(f"the tip stream needs N times and N x 3 positions, got shapes {t.shape} and {p.shape}")
    if len(t) == 0:
        raise DemonstrationError("the demonstration is empty")
    if not np.all(np.isfinite(t)):
        raise DemonstrationError(f"non-finite time at sample {int(np.flatnonzero(~np.isfinite(t))[0])}")
    if np.any(np.isinf(p)):
        raise DemonstrationError(f"infinite position at sample {int(np.flatnonzero(np.isinf(p).any(axis=1))[0])}")
    backwards = np.flatnonzero(np.diff(t) <= 0)
    if len(backwards):
        i = int(backwards[0])
        raise DemonstrationError(f"times must increase: sample {i + 1} (t={t[i + 1]!r} s) does not come "
                                 f"after sample {i} (t={t[i]!r} s)")
    if np.count_nonzero(np.all(np.isfinite(p), axis=1)) < 2:
        raise DemonstrationError("the demonstration has fewer than two tracked tip positions")
    return t, p


def _check_frame(origin, rotation) -> tuple[np.ndarray, np.ndarray]:
    origin = np.asarray(origin, dtype=float)
    R = np.asarray(rotation, dtype=float)
    if origin.shape != (3,) or R.shape != (3, 3) or not (np.all(np.isfinite(origin)) and np.all(np.isfinite(R))):
        raise DemonstrationError("the user frame needs a finite origin [x, y, z] and a 3x3 rotation")
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
        raise DemonstrationError("the frame rotation is not a proper rotation matrix (orthonormal, det +1)")
    return origin, R


def _fit_tolerance(settings: PlannerSettings, sigma_smoothed_mm: float, warnings: list[str]) -> float:
    """The tolerance left for the fit once the smoothed path's own uncertainty is set aside."""
    margin = settings.noise_margin_sigmas * sigma_smoothed_mm
    if margin > 0.5 * settings.tolerance_mm:
        warnings.append(f"the demonstration is noisy for a {settings.tolerance_mm} mm tolerance (smoothed path "
                        f"uncertain by {sigma_smoothed_mm:.3f} mm rms): the fit uses half the tolerance")
    return max(settings.tolerance_mm - margin, 0.5 * settings.tolerance_mm)


@dataclass(frozen=True)
class SmoothedSeams:
    """The demonstration up to the fit: each seam's smoothed path, and what it took."""

    spans: list[SeamSpan]            # one per path
    paths: list[np.ndarray]          # (K, 3) smoothed seam paths, user frame, mm
    fit_tolerance_mm: float          # the bound the fit must keep to against them
    work_z_mm: float | None
    frames: int
    t_range_s: tuple[float, float]
    warnings: list[str]


def smoothed_seams(tip_t_s, tip_mocap_mm, frame_origin, frame_rotation,
                   settings: PlannerSettings | None = None,
                   commands: Iterable[SeamCommand] = ()) -> SmoothedSeams:
    """Check the input, find the seams and smooth each: everything before the fit."""
    settings = settings or PlannerSettings()
    t, p_mocap = _check_demonstration(tip_t_s, tip_mocap_mm)
    origin, R = _check_frame(frame_origin, frame_rotation)
    p_user = (p_mocap - origin) @ R
    rules = settings.segmentation
    track = resample_uniform(t, p_user, rules.max_gap_s)
    segmentation = segment_track(track, rules, commands)
    warnings = list(segmentation.warnings)
    noise = noise_sigma_mm(track)
    sigma_smoothed = float(np.linalg.norm(noise)) * smoothing_gain(settings.smoothing_window_s, track.dt_s)
    fit_tolerance = _fit_tolerance(settings, sigma_smoothed, warnings)

    spans, paths = [], []
    for span in segmentation.spans:
        # Each seam is smoothed on its own (with its rests): the air motion around it
        # must not bend its ends.
        context = span.context_s or (span.t_start_s, span.t_end_s)
        part = track.between(*context)
        inside = (part.t_s >= span.t_start_s) & (part.t_s <= span.t_end_s) & (part.run >= 0)
        if settings.lift_off_mm is None:
            smooth = smoothed_positions(part, settings.smoothing_window_s, preserve_corners=settings.preserve_corners)
        else:
            smooth = smoothed_without_lift_offs(part, inside, settings.lift_off_mm, noise, settings.smoothing_window_s,
                                                settings.preserve_corners,
                                                f"the seam at t={span.t_start_s:.2f}..{span.t_end_s:.2f} s", warnings)
        smooth = smooth[inside]
        if len(smooth) and span.start_mm is not None:
            smooth = attach_ends(smooth, span.start_mm, span.end_mm, 2.0 * fit_tolerance)
        elif len(smooth):
            smooth = collapse_ends(smooth, fit_tolerance)
        path = thin_polyline(smooth, 0.5 * fit_tolerance)
        if len(path) < 2 or np.max(np.linalg.norm(path - path[0], axis=1)) < fit_tolerance:
            warnings.append(f"the seam at t={span.t_start_s:.2f}..{span.t_end_s:.2f} s has no tracked motion: skipped")
            continue
        spans.append(span)
        paths.append(path)
    return SmoothedSeams(spans, paths, fit_tolerance, segmentation.work_z_mm, len(t), (float(t[0]), float(t[-1])),
                         warnings)


def _welds(fits, t_s, p_mocap, origin, R, orientation_xyzw, settings: PlannerSettings, library,
           warnings: list) -> list:
    """Each seam's weld (weld_setup), with what the demonstration shows around it."""
    t = np.asarray(t_s, dtype=float)
    p_user = (np.asarray(p_mocap, dtype=float) - origin) @ R
    axes = None
    if orientation_xyzw is not None:
        q = np.asarray(orientation_xyzw, dtype=float)
        if q.shape != (len(t), 4):
            raise DemonstrationError(f"the pointer orientations need N x 4 quaternions [x, y, z, w] for the "
                                     f"{len(t)} tip samples, got shape {q.shape}")
        axes = pointer_axes_user(q, R, settings.weld.pointer_axis)
    welds = []
    for fit in fits:
        ends = np.array([fit.primitives[0].start, *[p.end for p in fit.primitives]])
        inside = (t >= fit.t_start_s) & (t <= fit.t_end_s)
        approach = p_user[(t >= fit.t_start_s - 3.0) & (t < fit.t_start_s)]
        depart = p_user[(t > fit.t_end_s) & (t <= fit.t_end_s + 3.0)]
        welds.append(resolve_seam_weld(
            fit.id, ends, travel_directions(fit.primitives), settings.weld, library, settings.moves.travel_angle_deg,
            settings.moves.work_angle_deg, settings.moves.weld_speed_mm_s,
            seam_axes_user=None if axes is None else axes[inside], seam_points_user=p_user[inside],
            approach_user=approach, depart_user=depart, warnings=warnings))
    return welds


def plan_demonstration(tip_t_s, tip_mocap_mm, frame_origin, frame_rotation,
                       settings: PlannerSettings | None = None, *,
                       commands: Iterable[SeamCommand] = (), demonstration_id: str | None = None,
                       calibration_id: str | None = None, tip_orientation_xyzw=None,
                       schedules=None) -> dict:
    """The program plan (format 3, or 2 or 1 with `settings.plan_format`) for one demonstration.

    `tip_mocap_mm` (N, 3) in the mocap frame at times `tip_t_s` (N,), strictly
    increasing; rows with NaN are occluded frames. The frame maps user to mocap
    coordinates: p_mocap = frame_origin + frame_rotation @ p_user. `commands` are UI
    start/stop events in demonstration time. `tip_orientation_xyzw` (N, 4), optional:
    the pointer's tracked orientation (pointer to mocap) with each sample, for the wall
    side and taught angles. `schedules`: a `welding.ScheduleLibrary` (default: the one
    shipped). Raises DemonstrationError for input it cannot use.
    """
    settings = settings or PlannerSettings()
    seams_found = smoothed_seams(tip_t_s, tip_mocap_mm, frame_origin, frame_rotation, settings, commands)
    fit_tolerance, warnings = seams_found.fit_tolerance_mm, list(seams_found.warnings)
    fits: list[SeamFit] = []
    for span, path in zip(seams_found.spans, seams_found.paths):
        sweep = settings.max_arc_sweep_deg
        if settings.plan_format >= 2:
            # A tilted torch turns as it follows an arc: split arcs the gateway would refuse.
            sweep = min(sweep, max_arc_sweep_deg(f"seam-{len(fits) + 1}", settings.weld, settings.moves.travel_angle_deg,
                                                 settings.moves.work_angle_deg, WELD_TURN_LIMIT_DEG))
        primitives = fit_lines_and_arcs(path, fit_tolerance, arcs=settings.arcs, max_arc_sweep_deg=sweep)
        fits.append(SeamFit(f"seam-{len(fits) + 1}", primitives, max_deviation(primitives, path),
                            span.t_start_s, span.t_end_s, span.source))
    if not fits:
        warnings.append("no seam found in the demonstration")

    welds = None
    if settings.plan_format >= 2:
        from pbdcell.welding.schedules import default_library
        library = schedules if schedules is not None else default_library()
        origin, R = _check_frame(frame_origin, frame_rotation)
        welds = _welds(fits, tip_t_s, tip_mocap_mm, origin, R, tip_orientation_xyzw, settings, library, warnings)
    moves, seams = plan_moves(fits, settings.moves, settings.tolerance_mm, welds)
    for seam in seams:
        seam["fit_tolerance_mm"] = round(fit_tolerance, 6)
    plan = {
        "schema": PLAN_V2_SCHEMA_ID if welds is not None else PLAN_SCHEMA_ID,
        "version": PLAN_V2_FORMAT_VERSION if welds is not None else PLAN_FORMAT_VERSION,
        "units": {"length": "mm", "angle": "deg", "speed": "mm/s"},
        "user_frame": {"calibration_id": calibration_id,
                       "origin_mocap_mm": np.asarray(frame_origin, dtype=float).tolist(),
                       "R_mocap_from_user": np.asarray(frame_rotation, dtype=float).tolist()},
        "demonstration": {"id": demonstration_id, "frames": seams_found.frames,
                          "t_start_s": seams_found.t_range_s[0], "t_end_s": seams_found.t_range_s[1]},
        "tolerance_mm": settings.tolerance_mm,
        "settings": _jsonable(asdict(settings)),
        "work_z_mm": None if seams_found.work_z_mm is None else round(seams_found.work_z_mm, 4),
        "moves": moves,
        "seams": seams,
        "warnings": warnings,
    }
    if welds is not None:
        plan["schedules"] = {weld.schedule.name: weld.schedule.as_dict() for weld in welds}
    v3 = _as_format_3(plan)
    # What the robot gateway would refuse, said here too, by move (pbdcell.planning.weld_checks).
    plan["warnings"] += [f"move {f.move_index}: {f.rule}: {f.reason}" for f in weld_findings(v3)]
    if settings.plan_format == 3:
        v3["warnings"] = plan["warnings"]
        return v3
    return plan


def _as_format_3(plan: dict) -> dict:
    """The planned plan (format 2 names, both orientations as planned) in format 3: the moves
    renamed and the planned quaternion kept (w >= 0), with no round trip through ZYZ."""
    moves = []
    for move in plan["moves"]:
        out = {RENAMED_MOVE_FIELDS.get(key, key): value for key, value in move.items()
               if key not in ("orientation_zyz", "orientation_quat")}
        quat = move["orientation_quat"]
        out[QUAT] = [-v + 0.0 for v in quat] if quat[3] < 0 else list(quat)
        moves.append(out)
    return {**plan, "schema": PLAN_V3_SCHEMA_ID, "version": PLAN_V3_FORMAT_VERSION, "moves": moves}


def _jsonable(value):
    if isinstance(value, dict):
        return {key: _jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
