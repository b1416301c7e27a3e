"""The scripted qualification campaign on the simulated cell (library level, no bus).

The published experiments, each on the simulated cell with the published noise model:
scenarios -> tracker -> calibration -> planner -> exact robot motion, compared with the
truth the simulator knows. Pure apart from the optional progress callback: a `Campaign`
in, (report sections, raw arrays for plots) out.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import asdict, dataclass, replace
from typing import Callable

import numpy as np

from pbdcell.calibration import fit_user_frame
from pbdcell.form_error import planned_seam_paths
from pbdcell.planning import PlannerSettings, plan_demonstration
from pbdcell.planning.planner import smoothed_seams
from pbdcell.planning.plan_schema_v3 import upgrade_plan
from pbdcell.robot.executed import executed_samples
from pbdcell.seams import s_seam
from pbdcell.simulation.noise import PUBLISHED_TIP_SIGMA_MM
from pbdcell.simulation.realcell import cell_profile, cell_scenario, scanned
from pbdcell.tracking import track

from . import figures as fig
from . import stages
from .calibration_report import run_calibration_qualification, total_trials
from .registration import register_in_plane

Progress = Callable[[int, int, str], None]  # (done, total, what is running)

CALIBRATION_METHODS = ("optimal", "paper")
REPRODUCIBILITY_GROUPS = 5  # recalibrations the demonstrations are shared out over (ISO 5725 "laboratories")


@dataclass(frozen=True)
class Campaign:
    seed: int = 1
    cell: str = "paper"              # error profile of the simulated cell (pbdcell.simulation.realcell)
    cell_seed: int = 0               # which cell of that profile: its static errors (fields, TCP, taught frame)
    ablate: tuple = ()               # ("only" | "without", source or group names...): an ablation of the cell
    ablation_calibrations: int = 16  # per ablated cell (each group alone, all but each group)
    ablation_demonstrations: int = 4
    improved_demonstrations: int = 12  # demonstrations executed by pbdcell's methods (each method added)
    dwell_s: float = 60.0            # pointer on the isostatic support
    calibrations: int = 50           # repeated acquisitions, as the published N = 50
    demonstrations: int = 30         # repeated demonstrations of the S seam
    synthetic_trials: int = 1000     # the published synthetic test
    sensitivity_trials: int = 100
    tolerance_mm: float = 0.2        # planner tolerance
    trace_step_s: float = 0.01       # sampling of the executed path (the pen trace)

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def drawn_on_paper(self) -> bool:
        """The cell's executed programs draw with a felt pen (its form error is read in the plane),
        whichever sources an ablation turns off: the experiment stays the same."""
        return cell_profile(self.cell).on("robot.pen") is not None

    @property
    def profile(self):
        profile = replace(cell_profile(self.cell), seed=self.cell_seed)
        if self.ablate:
            how, *names = self.ablate
            profile = profile.only(*names) if how == "only" else profile.without(*names)
        return profile


QUICK = Campaign(dwell_s=3.0, calibrations=3, demonstrations=4, synthetic_trials=20, sensitivity_trials=3,
                 ablation_calibrations=2, ablation_demonstrations=0, improved_demonstrations=2)


def tracked_tip(scenario, phases: tuple[str, ...] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frame indices, t_s, tip_mocap_mm) of every frame the tracker accepted (of those `phases`
    only: the tracker solves each frame on its own, so the others need not be tracked).

    The tracker sees every marker the bar streams (pointer, other objects, ghosts), in
    no particular order, as in the cell; dropped frames never arrive."""
    index, t, tip = [], [], []
    wanted = ~scenario.dropped if phases is None else ~scenario.dropped & np.isin(scenario.phase, phases)
    for i in np.flatnonzero(wanted):
        markers = np.concatenate([scenario.pointer_markers_mm[i], scenario.other_markers_mm[i],
                                  scenario.ghost_markers_mm[i]])
        result = track(scenario.model, markers)
        if result.ok:
            index.append(i)
            t.append(scenario.time_s[i])
            tip.append(result.tip_mm)
    return np.array(index, dtype=int), np.array(t), np.array(tip).reshape(-1, 3)


def _tip_stage(campaign: Campaign) -> tuple[dict, dict]:
    scenario = cell_scenario("dwell", campaign.seed, campaign.profile, duration_s=campaign.dwell_s)
    _, _, tip = tracked_tip(scenario)
    section = stages.tip_section(tip, scenario.world.R_mocap_from_camera, ("x", "y", "depth"), axes_frame="camera",
                                 true_tip_mm=scenario.tip_mocap_mm[0])
    section["frames_streamed"] = scenario.frame_count
    section["published_sigma_mm"] = list(PUBLISHED_TIP_SIGMA_MM)
    deviation = (tip - tip.mean(axis=0)) @ scenario.world.R_mocap_from_camera
    return section, {"tip_deviation_camera_mm": deviation}


@dataclass(frozen=True)
class Tracked:
    """What the campaign keeps of one scenario after the tracker: the accepted frames' times,
    tips and phases, the fixture's markers in every frame, and the scenario's world and seams."""
    world: object
    tip_radius_mm: float
    seams: dict
    t_s: np.ndarray
    tip_mocap_mm: np.ndarray
    phase: np.ndarray
    other_markers_mm: np.ndarray


MEMO_SIZE = 128  # scenarios kept (a calibration about 0.5 MB): the campaign's own calibrations and demonstrations
_memo: OrderedDict = OrderedDict()


# A calibration is fitted to its two strokes alone (the calibrator's UI says which stroke is which).
TRACKED_PHASES = {"calibration": ("x_line", "y_line")}


def _scenario_key(name: str, seed: int, profile) -> tuple:
    """Scenarios depend on every source but the robot's and the scan's (those act on the executed
    path and its trace only)."""
    scene = profile.without("robot", "scan")
    return name, int(seed), profile.geometry, profile.seed, frozenset(scene.sources.items())


def tracked_scenario(name: str, seed: int, profile, *, remember: bool = True) -> Tracked:
    """Scenario `name` on the profile's cell, tracked: the same scenario is tracked once per run
    of the report (the published method, pbdcell's methods and the ablation share them); of a
    calibration only the strokes' frames."""
    key = _scenario_key(name, seed, profile)
    if key in _memo:
        _memo.move_to_end(key)
        return _memo[key]
    scenario = cell_scenario(name, seed, profile)
    index, t, tip = tracked_tip(scenario, TRACKED_PHASES.get(name))
    out = Tracked(scenario.world, scenario.model.tip_radius_mm, scenario.seams, t, tip, scenario.phase[index],
                  scenario.other_markers_mm)
    if remember:
        _memo[key] = out
        while len(_memo) > MEMO_SIZE:
            _memo.popitem(last=False)
    return out


def forget_scenarios() -> None:
    _memo.clear()


def _calibration_fits(seed: int, profile) -> dict:
    """One acquisition: the calibration strokes of a scenario, tracked and fitted both ways."""
    tracked = tracked_scenario("calibration", seed, profile)
    tip, phase = tracked.tip_mocap_mm, tracked.phase
    options = dict(tip_radius=tracked.tip_radius_mm, cuboid_height=tracked.world.cuboid_height_mm)
    fits = {method: fit_user_frame(tip[phase == "x_line"], tip[phase == "y_line"], method=method, **options)
            for method in CALIBRATION_METHODS}
    return {"fits": fits, "world": tracked.world}


def _calibration_stage(campaign: Campaign, step: Callable[[str], None]) -> tuple[dict, dict[str, list]]:
    """(section, method -> the frame of each acquisition fitted by that method)."""
    acquisitions = []
    for k in range(campaign.calibrations):
        acquisitions.append(_calibration_fits(campaign.seed * 1000 + k, campaign.profile))
        step(f"calibration acquisition {k + 1}/{campaign.calibrations}")
    world = acquisitions[0]["world"]
    section = {}
    for method in CALIBRATION_METHODS:
        fits = [a["fits"][method] for a in acquisitions]
        section[method] = stages.calibration_section(
            [f.origin_mocap_mm for f in fits], [f.R_mocap_from_user for f in fits],
            [f.to_json()["uncertainty"] for f in fits],
            true_origin_mm=world.user_origin_mm, true_rotation=world.R_mocap_from_user)
    frames = {method: [a["fits"][method] for a in acquisitions] for method in CALIBRATION_METHODS}
    return section, frames


def canonical_transform(params: dict) -> tuple[np.ndarray, np.ndarray]:
    """(R, offset) mapping an S seam laid with `params` onto the canonical one: p' = R (p - offset).

    Every demonstration lays the benchmark plate a little differently (the simulator
    varies start and heading); in the plate's own frame they are all the same seam."""
    angle = np.radians(params["direction_deg"])
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    offset = np.array([params["start"][0], params["start"][1], params["z_mm"]])
    return R, offset


def canonical_seam(params: dict):
    return s_seam((0.0, 0.0, 0.0), line_mm=params["line_mm"], radius_mm=params["radius_mm"], z_mm=0.0)


def executed_pen_trace(plan: dict, step_s: float, profile=None, run_seed: int = 0,
                       tcp_correction_mm=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The tool-centre points where the torch is on, as the controller runs the plan (user frame),
    through the profile's robot errors (where the real pen really goes) when it has any: the
    simulated controller's own code path (`pbdcell.robot.executed`, as `pbdcell sim-robot`)."""
    if not plan["moves"]:
        return np.zeros((0, 3))  # nothing planned (no seam found with this frame)
    moves = upgrade_plan(plan)["moves"]
    samples = executed_samples(moves[0]["to_mm"], moves[1:], dt_s=step_s, profile=profile, run_seed=run_seed,
                               tcp_correction_mm=tcp_correction_mm)
    return stages.pen_points(samples["p_mm"], samples["process"])


def _variants(campaign: Campaign) -> dict[str, PlannerSettings]:
    """The published procedure's planning: every sample of a seam in its path (the published planner
    has no notion of the ball leaving the joint; pbdcell's planner leaves those samples out by
    default, one of pbdcell's methods in `improved`)."""
    return {"arcs": PlannerSettings(tolerance_mm=campaign.tolerance_mm, lift_off_mm=None),
            "chords": PlannerSettings(tolerance_mm=campaign.tolerance_mm, arcs=False, lift_off_mm=None)}


@dataclass(frozen=True)
class Sheet:
    """Where a demonstration's plate lies (its sheet is read in the plate's frame), and the run's seed
    (its scan's)."""
    R_plate_from_user: np.ndarray
    plate_origin_user_mm: np.ndarray
    seed: int

    def to_plate(self, points_user_mm) -> np.ndarray:
        return (np.asarray(points_user_mm) - self.plate_origin_user_mm) @ self.R_plate_from_user.T


@dataclass(frozen=True)
class TrueFrameRun:
    """A demonstration planned with the true frame and executed (the robot's errors included): its pen
    points in the user frame and its sheet."""
    pen_user_mm: np.ndarray
    sheet: Sheet


def sheet_trace(campaign: Campaign, sheet: Sheet, pen_user_mm: np.ndarray) -> np.ndarray:
    """Pen points (user frame) as read off the sheet, in the plate's frame: a felt pen draws on the
    paper whatever its height, and the sheet is scanned."""
    trace = sheet.to_plate(pen_user_mm)
    if campaign.drawn_on_paper:
        trace[:, 2] = 0.0
        trace = scanned(trace, campaign.profile, sheet.seed)
    return trace


def frame_error(frame, world) -> tuple[np.ndarray, np.ndarray]:
    """(A, b): a point the true frame puts at p (user frame, mm), a plan made with the calibrated
    `frame` puts at A @ p + b. The robot runs in the true user frame, so a calibration's error moves
    the executed path by this rigid motion."""
    A = frame.rotation.T @ world.R_mocap_from_user
    return A, frame.rotation.T @ (world.user_origin_mm - frame.origin)


def calibrated_sheets(campaign: Campaign, runs: list[TrueFrameRun], frame, world) -> list[np.ndarray]:
    """The sheets of a campaign that calibrates once with `frame` and executes every run.

    Each true-frame run moved by the frame's error: planning is rigid (lines and arcs fitted to the
    points as they lie), and the robot's errors barely change over the millimetre a calibration
    moves a pose. The report checks this against the runs it executes with the published frames
    (`calibrated_check`)."""
    A, b = frame_error(frame, world)
    return [sheet_trace(campaign, run.sheet, run.pen_user_mm @ A.T + b) for run in runs]


def demonstration_seed(campaign: Campaign, d: int) -> int:
    """The seed of the campaign's S-seam demonstration d: every experiment on the demonstrations
    (the report's stage, the true-frame runs, pbdcell's methods) draws the same operator's strokes."""
    return campaign.seed * 1000 + 500 + d


def s_seam_demonstration(campaign: Campaign, seed: int) -> tuple[Tracked, object, Sheet]:
    """The tracked S-seam demonstration of `seed`, its seam in the plate's frame and where its plate lies."""
    scenario = tracked_scenario("s_seam", seed, campaign.profile)
    params = scenario.seams["seam-1"]["params"]
    R, offset = canonical_transform(params)
    return scenario, canonical_seam(params), Sheet(R, offset, seed)


def _one_demonstration(campaign: Campaign, seed: int, frame, other_frame, published_frame) -> dict:
    """One S-seam demonstration: smoothed, planned each way, executed; all in the plate's frame.

    Keys: seams_found, and when exactly one seam was found: demo (smoothed path), reference,
    deviation and moves per variant, runs (pen trace per variant and frame), true_frame_run."""
    scenario, reference, sheet = s_seam_demonstration(campaign, seed)

    def to_trace(p_user):
        return sheet_trace(campaign, sheet, p_user)

    t, tip = scenario.t_s, scenario.tip_mocap_mm
    variants = _variants(campaign)
    smoothed = smoothed_seams(t, tip, frame.origin, frame.rotation, variants["arcs"])
    out = {"seams_found": len(smoothed.paths)}
    if len(smoothed.paths) != 1:
        return out  # a segmentation failure: counted, not measured
    out.update(demo=sheet.to_plate(smoothed.paths[0]), reference=reference, deviation={}, moves={}, runs={})
    for name, settings in variants.items():
        plan = plan_demonstration(t, tip, frame.origin, frame.rotation, settings)
        programmed = planned_seam_paths(plan)["seam-1"]
        out["deviation"][name] = fig.two_sided_deviation(programmed, smoothed.paths[0])
        out["moves"][name] = len(programmed.elements)
        # the robot's user frame is the true one: the calibration's error reaches the weld
        out["runs"][name] = to_trace(executed_pen_trace(plan, campaign.trace_step_s, campaign.profile, seed))
    world = scenario.world
    for name, (origin, rotation) in (("arcs_true_frame", (world.user_origin_mm, world.R_mocap_from_user)),
                                     ("arcs_recalibrated", (other_frame.origin, other_frame.rotation)),
                                     ("arcs_published_method", (published_frame.origin, published_frame.rotation))):
        plan = plan_demonstration(t, tip, origin, rotation, variants["arcs"])
        pen = executed_pen_trace(plan, campaign.trace_step_s, campaign.profile, seed)
        out["runs"][name] = to_trace(pen)
        if name == "arcs_true_frame":
            out["true_frame_run"], out["world"] = TrueFrameRun(pen, sheet), world
    if any(len(run) == 0 for run in out["runs"].values()):
        out.pop("demo")  # planned with another frame the seam was not found: a failure, counted
    return out


def true_frame_runs(campaign: Campaign) -> tuple[object, list[TrueFrameRun], object]:
    """(reference, runs, world) of the published procedure's demonstrations, each planned (lines +
    arcs) with the true frame and executed; `calibrated_sheets` then gives each calibration's
    campaign (for the smaller ablation campaigns)."""
    settings, reference, runs, world = _variants(campaign)["arcs"], None, [], None
    for d in range(campaign.demonstrations):
        scenario, seam, sheet = s_seam_demonstration(campaign, demonstration_seed(campaign, d))
        world = scenario.world
        plan = plan_demonstration(scenario.t_s, scenario.tip_mocap_mm, world.user_origin_mm,
                                  world.R_mocap_from_user, settings)
        pen = executed_pen_trace(plan, campaign.trace_step_s, campaign.profile, sheet.seed)
        if len(pen):
            reference = seam
            runs.append(TrueFrameRun(pen, sheet))
    return reference, runs, world


def calibrated_check(campaign: Campaign, reference, runs: list[TrueFrameRun], executed: list[np.ndarray],
                     frames: list, world) -> dict:
    """How far `calibrated_sheets` is from executing: run i planned with frames[i] and executed
    (`executed[i]`) against the true-frame run moved by that frame's error; the largest difference of
    a run's median and of its max distance from the seam (mm), over the runs."""
    median_mm = max_mm = 0.0
    for run, trace, frame in zip(runs, executed, frames):
        moved = reference.distance_to(calibrated_sheets(campaign, [run], frame, world)[0])
        ran = reference.distance_to(trace)
        median_mm = max(median_mm, abs(float(np.median(moved) - np.median(ran))))
        max_mm = max(max_mm, abs(float(moved.max() - ran.max())))
    return {"runs": len(executed), "median_difference_mm": median_mm, "max_difference_mm": max_mm}


def shared_calibration_campaigns(campaign: Campaign, runs: list[TrueFrameRun], frames: list, world):
    """(calibration index, its sheets) for each frame: the campaigns that calibrate once (lazily, one
    campaign's traces in memory at a time)."""
    return ((k, calibrated_sheets(campaign, runs, frame, world)) for k, frame in enumerate(frames))


def _demonstration_stage(campaign: Campaign, fitted: dict[str, list], step: Callable[[str], None]) -> tuple[dict, dict]:
    """fitted: method -> frames (as `_calibration_stage`); pbdcell's (optimal) frames plan the runs,
    and the published method's frames plan `arcs_published_method` (the published procedure)."""
    frames, published = fitted["optimal"], fitted["paper"]
    # at least two runs per group, so each group has its own scatter
    groups = max(1, min(REPRODUCIBILITY_GROUPS, len(frames), campaign.demonstrations // 2))
    variants = list(_variants(campaign))
    found, demos_canonical, run_groups, reference, true_runs, world = [], [], [], None, [], None
    runs = {name: [] for name in [*variants, "arcs_true_frame", "arcs_recalibrated", "arcs_published_method"]}
    deviations, move_counts = {name: [] for name in variants}, {name: [] for name in variants}
    for d in range(campaign.demonstrations):
        one = _one_demonstration(campaign, demonstration_seed(campaign, d), frames[0], frames[d % groups],
                                 published[d % groups])
        step(f"demonstration {d + 1}/{campaign.demonstrations}")
        found.append(one["seams_found"])
        if "demo" not in one:
            continue
        reference, world = one["reference"], one["world"]
        demos_canonical.append(one["demo"])
        true_runs.append(one["true_frame_run"])
        run_groups.append(d % groups)
        for name in variants:
            deviations[name].append(one["deviation"][name])
            move_counts[name].append(one["moves"][name])
        for name, trace in one["runs"].items():
            runs[name].append(trace)

    section = {"seam": "S seam (80 mm line, two 180 deg arcs of 60 mm, 80 mm line), in the plate's frame",
               "demonstrations": campaign.demonstrations,
               "segmentation": {"figures": {"success_rate": fig.figure(
                   np.mean([n == 1 for n in found]), "fraction", len(found),
                   "demonstrations segmented into exactly the one seam shown")}, "seams_found": found}}
    if len(demos_canonical) >= 2:
        section["precision"] = {"figures": fig.demonstration_precision(reference, demos_canonical)}
    section["approximation"] = {name: stages.approximation_section(deviations[name], move_counts[name],
                                                                   campaign.tolerance_mm)
                                for name in variants if deviations[name]}
    execution = {}
    if runs["arcs"]:
        execution = {name: stages.execution_section(reference, traces) for name, traces in runs.items()
                     if name not in ("arcs_recalibrated", "arcs_published_method")}
        for name in ("arcs_recalibrated", "arcs_published_method"):
            execution[name] = stages.execution_section(reference, runs[name], run_groups)
        # campaigns that calibrate once: each of the published method's calibrations with every
        # demonstration (the true-frame runs moved by its error, checked against the runs executed
        # with the first few); and the other reading: each scanned trace registered onto the channel
        execution["arcs_shared_calibration"] = stages.shared_calibration_section(
            reference, shared_calibration_campaigns(campaign, true_runs, published, world))
        execution["arcs_shared_calibration"]["calibrated_check"] = calibrated_check(
            campaign, reference, true_runs, runs["arcs_published_method"], [published[g] for g in run_groups], world)
        execution["arcs_registered"] = stages.execution_section(
            reference, register_in_plane(reference, runs["arcs_published_method"]))
    raw = {"reference": reference, "demos_canonical": demos_canonical, "runs": runs}
    return section, {"execution": execution, **raw}


def run_simulated_campaign(campaign: Campaign = Campaign(), progress: Progress | None = None) -> tuple[dict, dict]:
    """(stages, raw arrays) of the whole campaign; progress counts scenarios and synthetic trials."""
    synthetic_total = total_trials(campaign.synthetic_trials, campaign.sensitivity_trials)
    scenarios = 1 + campaign.calibrations + campaign.demonstrations
    total = scenarios + synthetic_total
    done = 0

    def step(label: str) -> None:
        nonlocal done
        done += 1
        if progress:
            progress(done, total, label)

    def synthetic_step(trials_done: int, _total: int, label: str) -> None:
        if progress:
            progress(scenarios + trials_done, total, label)

    if progress:
        progress(0, total, "tip repeatability")
    tip, tip_raw = _tip_stage(campaign)
    step("tip repeatability")
    calibration, frames = _calibration_stage(campaign, step)
    demonstration, demo_raw = _demonstration_stage(campaign, frames, step)
    execution = demo_raw.pop("execution")
    synthetic, synthetic_raw = run_calibration_qualification(
        campaign.synthetic_trials, seed=campaign.seed, sensitivity_trials=campaign.sensitivity_trials,
        progress=synthetic_step)
    report = {"tip": tip, "calibration": calibration, "synthetic_calibration": synthetic,
              "demonstration": demonstration, "execution": execution}
    return report, {"tip": tip_raw, "synthetic": synthetic_raw, **demo_raw}
