"""The pointer clamped in the robot's tool, as the bar sees it while the robot is parked.

For a robot-assisted session (docs/calibration.md) the operator clamps the pointer in the
tool and the robot parks at known poses of its user frame. Where the tip really is comes
from `robot.executed_path` (the robot's errors, the tool held at the pose's heading); what
the bar reports from the mocap sources of the profile: the published noise (`cell_noise`),
the calibration residual field, the centroid bias and the session's drift. The fixture on
the table is measured beside it with the same noise, field and drift as `realise` gives it.

The clamped pointer keeps one attitude, the dwell attitude with its plate facing the bar:
it does not turn with the tool's heading (only the TCP error does, in `executed_path`), as
in the qualification's model (`measure.robot_held_tips_mm`).

`held_frames` is the pure per-pose core; `held_scenario` and `out_of_view_scenario` wrap
it into a `Scenario`, so the simulated Motive streams it like any other (`Playback`).
Everything is a function of seeds: a session's seed (`session_seed`) gives its one drift
(`session_drift_mm`) and each pose's seed (`pose_seed`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pbdcell.simulation.noise import NoiseModel, marker_noise_mm
from pbdcell.simulation.pose import hand_attitude
from pbdcell.simulation.rotation import Rotation
from pbdcell.simulation.scenario import MAX_GHOSTS, Phase, Scenario
from pbdcell.simulation.scenarios import DWELL_ATTITUDE
from pbdcell.simulation.world import World
from pbdcell.tracking.model import PointerModel, default_pointer_model

from . import mocap
from .apply import cell_noise, cell_world
from .pointer import plate_normal_pointer, true_pointer
from .profile import CellProfile
from .robot import executed_path

HELD = "robot_held"          # the scenario's name and its phase while the robot holds the pointer at a pose
OUT_OF_VIEW = "out_of_view"  # its phase while clamped with no pose known: no pointer marker is seen
SESSION_TAG, POSE_TAG, DRIFT_TAG, POINTER_TAG, OTHERS_TAG = 5151, 5152, 5153, 5154, 5155  # seed streams


@dataclass(frozen=True)
class HeldFrames:
    time_s: np.ndarray               # (n,)
    tip_user_mm: np.ndarray          # (n, 3) the true tip in the true user frame (the cuboid's)
    tip_mocap_mm: np.ndarray         # (n, 3)
    R_mocap_from_pointer: np.ndarray  # (3, 3) the clamped pointer's attitude, the same every frame
    markers_true_mm: np.ndarray      # (n, M, 3) the real pointer's markers
    pointer_markers_mm: np.ndarray   # (n, M, 3) as the bar measures them
    other_markers_mm: np.ndarray     # (n, K, 3) the fixture as the bar measures it (K = 0 without others_rng)


@dataclass(frozen=True)
class HeldRig:
    """What every pose of one cell shares: its geometry, noise, the real pointer and its attitude."""
    world: World
    model: PointerModel
    noise: NoiseModel
    markers_pointer_mm: np.ndarray
    tip_pointer_mm: np.ndarray
    R_mocap_from_pointer: np.ndarray
    plate_normal_mocap: np.ndarray


def held_rig(profile: CellProfile) -> HeldRig:
    world, model = cell_world(profile), default_pointer_model()
    markers_p, tip_p, _ = true_pointer(model, profile.seed, profile.on("pointer.model"), profile.on("pointer.radius"))
    R = world.R_mocap_from_user @ hand_attitude(model, world, **DWELL_ATTITUDE).as_matrix()
    return HeldRig(world, model, cell_noise(profile, world, model), markers_p, tip_p, R, R @ plate_normal_pointer(model))


def fixture_markers_mm(profile: CellProfile, frames: int, rng: np.random.Generator, *, drift_mm=None,
                       rig: HeldRig | None = None) -> np.ndarray:
    """(frames, K, 3) the fixture's markers as the bar measures them: the noise model's noise
    (drawn from `rng`; none if the noise model streams no other markers), then the field at
    those points and the drift, in `realise`'s order."""
    rig = rig or held_rig(profile)
    world, noise = rig.world, rig.noise
    fixture = world.other_markers_mm if noise.other_markers else np.zeros((0, 3))
    seen = np.broadcast_to(fixture, (frames, *fixture.shape)).copy()
    if len(fixture):
        seen += marker_noise_mm(rng, seen, noise, world)
    if (p := profile.on("mocap.field")) is not None:
        seen = seen + mocap.systematic_error_mm(profile.seed, seen, world.R_mocap_from_camera, p)
    if drift_mm is not None:
        seen = seen + drift_mm
    return seen


def held_frames(profile: CellProfile, commanded_user_mm, heading_rad: float, rng: np.random.Generator, *,
                drift_mm, frames: int, rate_hz: float = 120.0, others_rng: np.random.Generator | None = None,
                tcp_correction_mm=(0.0, 0.0, 0.0), rig: HeldRig | None = None) -> HeldFrames:
    """`frames` frames of the pointer held in the tool, the robot parked at `commanded_user_mm`
    (3,) of its taught user frame with the tool at `heading_rad` about user Z.

    The pointer's draws come from `rng` in a fixed order (the robot's repeatability, then the
    markers' noise), the fixture's from `others_rng` (none without it), so adding the fixture
    leaves the pointer's frames as they were. drift_mm: the session's drift (3,) or None;
    tcp_correction_mm: the controller's tool corrected by a TCP check (tool frame)."""
    rig = rig or held_rig(profile)
    world = rig.world
    parked = profile.without("robot.pen", "robot.corner")  # no drawing, no motion while measured
    t = np.arange(frames) / rate_hz
    point = np.asarray(commanded_user_mm, dtype=float)
    actual = executed_path(t, np.broadcast_to(point, (frames, 3)), parked, rng,
                           tcp_correction_mm=tcp_correction_mm, heading_rad=float(heading_rad))
    tip_mocap = world.user_to_mocap(actual)
    markers = tip_mocap[:, None, :] + (rig.markers_pointer_mm - rig.tip_pointer_mm) @ rig.R_mocap_from_pointer.T
    seen = markers + marker_noise_mm(rng, markers, rig.noise, world)
    if (p := profile.on("mocap.field")) is not None:
        seen = seen + mocap.systematic_error_mm(profile.seed, markers, world.R_mocap_from_camera, p)
    if (p := profile.on("mocap.centroid_bias")) is not None:
        seen = seen + mocap.centroid_bias_mm(markers, np.broadcast_to(rig.plate_normal_mocap, (frames, 3)),
                                             world.camera_position_mm, p)
    if drift_mm is not None:
        seen = seen + drift_mm
    others = (fixture_markers_mm(profile, frames, others_rng, drift_mm=drift_mm, rig=rig) if others_rng is not None
              else np.zeros((frames, 0, 3)))
    return HeldFrames(time_s=t, tip_user_mm=actual, tip_mocap_mm=tip_mocap, R_mocap_from_pointer=rig.R_mocap_from_pointer,
                      markers_true_mm=markers, pointer_markers_mm=seen, other_markers_mm=others)


# --- sessions: one clamp of the pointer, one drift ------------------------------------------------
def _derived_seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


def session_seed(seed: int, session: int) -> int:
    """The seed of clamp session number `session` of a simulator started with `seed`."""
    return _derived_seed(seed, SESSION_TAG, session)


def pose_seed(session_seed_: int, pose: int) -> int:
    """The seed of the session's pose number `pose` (each park draws its own noise and repeatability)."""
    return _derived_seed(session_seed_, POSE_TAG, pose)


def session_drift_mm(profile: CellProfile, session_seed_: int) -> np.ndarray | None:
    """(3,) mocap: the bar's drift for the whole session (one draw), or None without `mocap.drift`."""
    p = profile.on("mocap.drift")
    if p is None:
        return None
    rng = np.random.default_rng([session_seed_, DRIFT_TAG])
    return mocap.drift_offset_mm(rng, cell_world(profile).R_mocap_from_camera, p)


def tool_heading_rad(orientation_zyz_deg) -> float:
    """The tool's heading: the angle about user Z of its x axis projected on the user XY plane,
    with R_user_from_tool = Rz(a) Ry(e) Rz(r) (Comau ZYZ [a, e, r], deg); [h, 180, 180] is the
    tool pointing down with heading h. 0 when the x axis is vertical or no orientation is known."""
    from pbdcell.calibration.robot_session import tool_heading_deg

    if orientation_zyz_deg is None:
        return 0.0
    R = Rotation.from_euler("ZYZ", np.asarray(orientation_zyz_deg, dtype=float), degrees=True).as_matrix()
    return float(np.radians(tool_heading_deg(R)))


# --- as scenarios the simulated Motive streams -----------------------------------------------------
def _frame_count(duration_s: float, rate_hz: float) -> int:
    if not rate_hz > 0 or not duration_s > 0:
        raise ValueError(f"duration and rate must be positive, got {duration_s} s at {rate_hz} Hz")
    return max(1, int(round(duration_s * rate_hz)))


def _as_scenario(phase: str, seed: int, rate_hz: float, rig: HeldRig, held: HeldFrames) -> Scenario:
    n = len(held.time_s)
    return Scenario(
        name=HELD, seed=int(seed), rate_hz=float(rate_hz), world=rig.world, model=rig.model, noise=rig.noise,
        phases=(Phase(phase, 0.0, n / rate_hz),), seams={}, edges={}, time_s=held.time_s,
        tip_user_mm=held.tip_user_mm, tip_mocap_mm=held.tip_mocap_mm,
        R_mocap_from_pointer=np.broadcast_to(held.R_mocap_from_pointer, (n, 3, 3)).copy(),
        markers_true_mm=held.markers_true_mm, pointer_markers_mm=held.pointer_markers_mm,
        other_markers_mm=held.other_markers_mm, ghost_markers_mm=np.full((n, MAX_GHOSTS, 3), np.nan),
        dropped=np.zeros(n, dtype=bool), phase=np.full(n, phase, dtype=object), seam_id=np.full(n, None, dtype=object))


def held_scenario(profile: CellProfile, commanded_user_mm, heading_rad: float, *, seed: int, drift_mm,
                  duration_s: float, rate_hz: float) -> Scenario:
    """The robot parked at `commanded_user_mm` (user frame) with the tool at `heading_rad`, the
    pointer in its tool, for `duration_s`: scenario "robot_held", one phase "robot_held"; no
    occlusion, ghost or dropped frame (the noise model's events are left out)."""
    rig = held_rig(profile)
    frames = _frame_count(duration_s, rate_hz)
    held = held_frames(profile, commanded_user_mm, heading_rad, np.random.default_rng([seed, POINTER_TAG]),
                       drift_mm=drift_mm, frames=frames, rate_hz=rate_hz,
                       others_rng=np.random.default_rng([seed, OTHERS_TAG]), rig=rig)
    return _as_scenario(HELD, seed, rate_hz, rig, held)


def out_of_view_scenario(profile: CellProfile, *, seed: int, drift_mm, duration_s: float,
                         rate_hz: float) -> Scenario:
    """The pointer clamped in the tool where the bar cannot see it (no pose known yet): only the
    fixture's markers; the tip's truth is NaN. Scenario "robot_held", phase "out_of_view"."""
    rig = held_rig(profile)
    frames = _frame_count(duration_s, rate_hz)
    unseen = np.full((frames, len(rig.markers_pointer_mm), 3), np.nan)
    held = HeldFrames(time_s=np.arange(frames) / rate_hz, tip_user_mm=np.full((frames, 3), np.nan),
                      tip_mocap_mm=np.full((frames, 3), np.nan), R_mocap_from_pointer=rig.R_mocap_from_pointer,
                      markers_true_mm=unseen, pointer_markers_mm=unseen.copy(),
                      other_markers_mm=fixture_markers_mm(profile, frames, np.random.default_rng([seed, OTHERS_TAG]),
                                                          drift_mm=drift_mm, rig=rig))
    return _as_scenario(OUT_OF_VIEW, seed, rate_hz, rig, held)
