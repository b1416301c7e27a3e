"""pbdcell's own calibration methods on the simulated real cell, each shown by ablation.

The budget (validation.py) shows the frame's scatter is the operator's contact (slack lateral
force, lift-off) and the bar's drift between acquisitions. Three methods attack them:

- `seated`: the contact model (calibration.contact): only points seated in the dihedral count;
- `drift`: the fixture's markers (a static object the bar always sees) measure the bar's drift
  of each acquisition against the first, and the tip trace is corrected by it;
- `strokes`: several strokes per edge pooled into one fit.

`improved_calibrations` tracks every stroke once and fits each combination of the methods.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from pbdcell.calibration import fit_user_frame
from pbdcell.calibration.contact import fit_user_frame_seated
from pbdcell.calibration.robot_assisted import (
    corrected_tips, fit_residual_map, fit_transform, tcp_offset_from_rotation)
from pbdcell.calibration.robot_session import PARKED_POSES_USER_MM
from pbdcell.planning import PlannerSettings, plan_demonstration
from pbdcell.simulation.realcell import cell_world, mocap
from pbdcell.simulation.realcell.measure import robot_held_tips_mm

from . import stages
from .campaign import (Campaign, demonstration_seed, executed_pen_trace, s_seam_demonstration, sheet_trace,
                       tracked_scenario)

METHODS = {  # name -> (fit, seated, drift, strokes)
    "published method": ("paper", False, False, 1),
    "pbdcell optimal fit": ("optimal", False, False, 1),
    "+ contact model": ("optimal", True, False, 1),
    "+ drift check (fixture)": ("optimal", True, True, 1),
    "+ 3 strokes per edge": ("optimal", True, True, 3),
}
STROKES = 3


def fixture_shift_mm(fixture_mm: np.ndarray, reference_mm: np.ndarray) -> np.ndarray:
    """How far the bar's view of a static fixture (frames, K, 3) moved from `reference_mm` (K, 3):
    the mean over frames and markers of the difference (NaN where a marker was hidden)."""
    return np.nanmean(np.asarray(fixture_mm, float) - reference_mm, axis=(0, 1))


def _strokes(campaign: Campaign, acquisition: int, stroke: int) -> dict:
    seed = campaign.seed * 1000 + acquisition if stroke == 0 else campaign.seed * 1000 + 50_000 + acquisition * 10 + stroke
    # the first stroke is the published acquisition's (already tracked); the others are new and used once
    scenario = tracked_scenario("calibration", seed, campaign.profile, remember=stroke == 0)
    tip, phase = scenario.tip_mocap_mm, scenario.phase
    return {"x": tip[phase == "x_line"], "y": tip[phase == "y_line"], "fixture": scenario.other_markers_mm,
            "world": scenario.world, "radius": scenario.tip_radius_mm}


def improved_calibrations(campaign: Campaign, progress: Callable[[str], None] | None = None) -> tuple[dict, dict]:
    """(method name -> calibration section (as stages.calibration_section) over the campaign's
    acquisitions, {"frames": the last method's (origin, R) per acquisition, "fixture_reference_mm"})."""
    acquisitions = []
    for k in range(campaign.calibrations):
        acquisitions.append([_strokes(campaign, k, j) for j in range(STROKES)])
        if progress:
            progress(f"pbdcell calibration {k + 1}/{campaign.calibrations}")
    first = acquisitions[0][0]
    reference = np.nanmean(first["fixture"], axis=0)
    world, radius = first["world"], first["radius"]
    options = dict(tip_radius=radius, cuboid_height=world.cuboid_height_mm)
    out, frames = {}, []
    for name, (method, use_seated, use_drift, strokes) in METHODS.items():
        origins, rotations = [], []
        for acquisition in acquisitions:
            xs, ys = [], []
            for stroke in acquisition[:strokes]:
                shift = fixture_shift_mm(stroke["fixture"], reference) if use_drift else 0.0
                xs.append(stroke["x"] - shift)
                ys.append(stroke["y"] - shift)
            x, y = np.vstack(xs), np.vstack(ys)
            fit = (fit_user_frame_seated(x, y, **options) if use_seated
                   else fit_user_frame(x, y, method=method, **options))
            origins.append(fit.origin_mocap_mm)
            rotations.append(fit.R_mocap_from_user)
        out[name] = stages.calibration_section(origins, rotations, None, true_origin_mm=world.user_origin_mm,
                                               true_rotation=world.R_mocap_from_user)
        frames = list(zip(origins, rotations))
    return out, {"frames": frames, "fixture_reference_mm": reference}


# --- the executed programs -----------------------------------------------------------------------
WORK_POSES_USER_MM = PARKED_POSES_USER_MM  # the calibrator's session parks at the same poses
TCP_CHECK_HEADINGS_RAD = np.radians([0.0, 90.0, 180.0, 270.0])
DEMO_METHODS = ("pbdcell frame (3 strokes, seated, drift)", "+ robot-assisted transform", "+ TCP check",
                "+ residual map of the parked poses", "+ lift-offs bridged (the planner's default)")


def robot_assisted(campaign: Campaign, provisional_frame) -> dict:
    """The robot-assisted session: a TCP check by rotation, then the transform from parked poses."""
    profile = campaign.profile
    rng = np.random.default_rng([campaign.seed, 777])
    world = cell_world(profile)
    drift = (mocap.drift_offset_mm(rng, world.R_mocap_from_camera, profile.on("mocap.drift"))
             if profile.on("mocap.drift") else np.zeros(3))
    origin0, R0 = provisional_frame
    point = WORK_POSES_USER_MM[4]
    seen, _ = robot_held_tips_mm(profile, np.broadcast_to(point, (4, 3)), rng, headings_rad=TCP_CHECK_HEADINGS_RAD,
                                 drift_mm=drift)
    correction = tcp_offset_from_rotation(TCP_CHECK_HEADINGS_RAD, (seen - origin0) @ R0)
    out = {"tcp_correction_mm": correction, "drift_mm": drift}
    for label, tcp in (("uncorrected", np.zeros(3)), ("corrected", correction)):
        measured, _ = robot_held_tips_mm(profile, WORK_POSES_USER_MM, rng, tcp_correction_mm=tcp, drift_mm=drift)
        origin, R, rms = fit_transform(WORK_POSES_USER_MM, measured)
        out[label] = {"frame": (origin, R), "rms_mm": rms,
                      "residual_map": fit_residual_map(WORK_POSES_USER_MM, measured, origin, R)}
    others = world.other_markers_mm
    if profile.on("mocap.field"):
        others = others + mocap.systematic_error_mm(profile.seed, others, world.R_mocap_from_camera,
                                                    profile.on("mocap.field"))
    out["fixture_reference_mm"] = others + drift
    return out


def improved_demonstrations(campaign: Campaign, frames: list, fixture_reference_mm, session: dict,
                            count: int, progress: Callable[[str], None] | None = None) -> dict:
    """Form error of the S seam by pbdcell's methods, each added to the previous (method -> execution section)."""
    profile = campaign.profile
    planner = PlannerSettings(tolerance_mm=campaign.tolerance_mm)  # the planner as the cell runs it
    every_sample = replace(planner, lift_off_mm=None)
    runs = {name: [] for name in DEMO_METHODS}
    reference = None
    for d in range(count):
        seed = demonstration_seed(campaign, d)
        scenario, reference, sheet = s_seam_demonstration(campaign, seed)
        t, tip = scenario.t_s, scenario.tip_mocap_mm
        variants = {
            DEMO_METHODS[0]: (frames[d % len(frames)], np.nan_to_num(fixture_reference_mm), np.zeros(3)),
            DEMO_METHODS[1]: (session["uncorrected"]["frame"], session["fixture_reference_mm"], np.zeros(3)),
            DEMO_METHODS[2]: (session["corrected"]["frame"], session["fixture_reference_mm"],
                              session["tcp_correction_mm"]),
        }
        variants[DEMO_METHODS[3]] = variants[DEMO_METHODS[4]] = variants[DEMO_METHODS[2]]
        for name, ((origin, R), fixture_reference, tcp) in variants.items():
            shifted = tip - fixture_shift_mm(scenario.other_markers_mm, fixture_reference)
            if name in DEMO_METHODS[3:]:
                shifted = corrected_tips(shifted, session["corrected"]["residual_map"])
            plan = plan_demonstration(t, shifted, origin, R, planner if name == DEMO_METHODS[4] else every_sample)
            trace = executed_pen_trace(plan, campaign.trace_step_s, profile, seed, tcp_correction_mm=tcp)
            if len(trace):
                runs[name].append(sheet_trace(campaign, sheet, trace))  # read the same way as the published runs
        if progress:
            progress(f"pbdcell demonstration {d + 1}/{count}")
    return {name: stages.execution_section(reference, traces) for name, traces in runs.items() if traces}
