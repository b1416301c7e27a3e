"""planner: record demonstrations from the tip stream and turn them into program plans.

Commands (pbd/<cell>/planner/cmd/...): start_demo {allow_edit_mode?}, stop_demo, seam_start, seam_stop (UI
seam markers while recording), plan {demonstration_id, tolerance_mm?, work_angle_deg?,
travel_angle_deg?, weld_speed_mm_s?, transfer_speed_mm_s?, safe_height_mm?, joint?, side?, schedule?,
angles?, joint_angle_deg?, seams?, plan_format?}, list_demos, get_demo {id}, list_plans,
get_plan {id, version?}, list_schedules, status.

Samples are committed in batches every `commit_period_s`; what `recording` reports as
stored survives a crash. A batch that cannot be committed (disk full, read-only state
directory) is kept and retried; `recording` then reports `storage_error` and the samples
waiting, `stop_demo` refuses to end a recording whose samples are not all stored, and
samples dropped because the buffer overflowed (`max_pending_samples`) end the
demonstration as `done_with_gap`, its gaps listed (docs/services.md). A demonstration keeps the calibration in force when it was
recorded, and each plan records the calibration it used, so a later calibration never
changes a stored plan: planning again makes a new version. A robot-assisted calibration
(docs/calibration.md) brings its residual map and TCP error with the frame: the demonstration keeps
them, and `plan` moves the tips by the map and every target back by the TCP error.

While capture reports Motive in Edit mode (playing back a recorded take, not the live
cameras), start_demo is refused: a take played back is not the seam in front of the robot.
`record_edit_mode = true` or start_demo {allow_edit_mode: true} records it anyway.
"""
from __future__ import annotations

import dataclasses
import threading
import time
from typing import Annotated

from pydantic import Field

from pbdcell.bus.config import ServiceSettings, Text
from pbdcell.bus.contract import PLAN_ANNOUNCEMENT, RECORDING, TOPICS
from pbdcell.bus.service import running
from pbdcell.bus.startup import open_state, service_main, service_settings
from pbdcell.errors import PbdError
from pbdcell.planning import PlannerSettings, SeamCommand, validate_plan
from pbdcell.planning.robot_session import plan_in_session
from pbdcell.planning.weld_setup import WeldSettings
from pbdcell.storage.database import StoreError
from pbdcell.storage.demonstrations import DemonstrationStore
from pbdcell.welding import JOINT_TYPES, default_library
from pbdcell.welding.joints import NOMINAL_WORK_ANGLE_DEG, SIDED_JOINTS

RETRY_PERIOD_S = 1.0  # between two attempts to store a backlog while writes fail
# Weld settings (docs/planning.md): defaults for every seam, and `seams` {seam id: {joint, side, schedule,
# angles, joint_angle_deg, travel_angle_deg, weave}} for the ones the operator set one by one.
WELD_OVERRIDES = ("joint", "side", "schedule", "angles", "joint_angle_deg", "weave", "seams")
MOVE_OVERRIDES = ("work_angle_deg", "travel_angle_deg", "weld_speed_mm_s", "transfer_speed_mm_s",
                  "approach_speed_mm_s", "safe_height_mm")


class PlannerServiceSettings(ServiceSettings):
    db_path: Text = Field("var/planner.sqlite", description="demonstrations and plans (SQLite)")
    commit_period_s: Annotated[float, Field(gt=0, le=60, allow_inf_nan=False)] = Field(
        0.1, description="tip samples are committed this often, s")
    tolerance_mm: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = Field(
        0.2, description="default path approximation tolerance, mm")
    lift_off_mm: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = Field(
        0.3, description="seam samples this far above the ball's seat are out of the joint: the path bridges "
                         "them (docs/planning.md, section 3a), mm; 0 keeps every sample")
    record_edit_mode: bool = Field(False, description="record while Motive plays back a take (Edit mode)")
    max_pending_samples: Annotated[int, Field(ge=1)] = Field(
        72_000, description="samples kept in memory while storage fails (10 min at 120 Hz); beyond, a gap")

class MotiveMode:
    """Whether Motive plays back a take, from the newest capture status (None: unknown)."""

    def __init__(self) -> None:
        self.edit_mode: bool | None = None

    def on_capture_status(self, status: dict) -> None:
        self.edit_mode = status.get("motive_edit_mode")

    def refusal(self, allowed: bool) -> str | None:
        if self.edit_mode and not allowed:
            return ("Motive is in Edit mode, playing back a recorded take, not the live cameras: switch Motive "
                    "to Live, or start_demo with allow_edit_mode to record the take anyway")
        return None


class FixtureViews:
    """Whether the tips are corrected to the fixture reference the user frame was calibrated
    against (the tracker's drift check): a frame of another view of the bar would move every
    sample by the bar's drift between the two references."""

    def __init__(self) -> None:
        self.tips: str | None = None  # the newest tip's reference (None: none yet, or an uncorrected tip)
        self.frame: str | None = None

    def on_tip(self, tip: dict) -> None:
        self.tips = tip.get("fixture_reference")

    def on_frame(self, message: dict) -> None:
        self.frame = message["frame"].get("fixture_reference")

    def refusal(self) -> str | None:
        # Uncorrected tips are no other view: the tracker is taking its reference from those very
        # frames (its first second), or the drift check is off, which its status says.
        if self.frame is None or self.tips is None or self.tips == self.frame:
            return None
        return (f"the user frame was calibrated against fixture reference {self.frame}, the tracker corrects tips "
                f"to {self.tips}: the reference was taken again since, so calibrate the user frame again")


class Recorder:
    """The demonstration being recorded: tips buffered, then committed by `flush()`.

    A batch that fails to commit (disk full, state directory read-only) stays buffered and is
    tried again at the next flush; meanwhile `status()` carries the error and the number of
    samples waiting. Only when the buffer reaches `max_pending` are new samples dropped: each
    run of dropped samples is a gap, and a demonstration with a gap ends 'done_with_gap'.
    """

    def __init__(self, store: DemonstrationStore, *, max_pending: int = 72_000, log=None) -> None:
        self.store, self.max_pending, self.log = store, max_pending, log
        self.demo_id: str | None = None
        self.calibration_id: str | None = None
        self.stored = 0
        self.lost = 0
        self.storage_error: str | None = None
        self.seam_open = False
        self._pending: list[tuple] = []
        self._gaps: list[dict] = []
        self._gap_open = False
        self._first_t: float | None = None
        self._last_t: float | None = None
        self._frame: dict | None = None
        self._lock = threading.Lock()
        # One write at a time: a batch is numbered from the stored count, which only a commit moves.
        self._flush_lock = threading.Lock()
        self._retry_at = 0.0

    def on_frame(self, message: dict) -> None:
        with self._lock:
            self._frame = {"calibration_id": message["calibration_id"], "origin_mocap_mm": message["origin_mocap_mm"],
                           "R_mocap_from_user": message["R_mocap_from_user"]}
            session = (message.get("frame") or {}).get("robot_session")
            if session is not None:  # a robot-assisted frame: its residual map and TCP error go with the demonstration
                self._frame["robot_session"] = {key: session[key] for key in
                                                ("session_id", "residual_map", "tcp_error_tool_mm")}
                # and its own error estimate (a frame made before it had one has none: not checked)
                self._frame["robot_session"]["held_out_max_mm"] = session.get("held_out_max_mm")

    def on_tip(self, tip: dict) -> None:
        t = tip["mocap_timestamp_s"] if tip["mocap_timestamp_s"] is not None else tip["receive_time_ns"] / 1e9
        with self._lock:
            if self.demo_id is None:
                return
            if self._last_t is not None and t <= self._last_t:
                return  # a replayed or restarted stream: times must increase within a demonstration
            self._first_t = t if self._first_t is None else self._first_t
            self._last_t = t
            if len(self._pending) >= self.max_pending:
                self._lose(t)
                return
            self._gap_open = False
            self._pending.append((t, *tip["tip_mm"], tip["frame"]))

    def _lose(self, t: float) -> None:
        """A sample the full buffer cannot take (caller holds the lock): extend the open gap or begin one."""
        self.lost += 1
        if self._gap_open:
            self._gaps[-1]["t_end_s"] = t
            self._gaps[-1]["samples_lost"] += 1
        else:
            self._gaps.append({"t_start_s": t, "t_end_s": t, "samples_lost": 1,
                               "reason": f"not stored in time: {self.storage_error or 'storage too slow'}"})
            self._gap_open = True

    def flush(self) -> None:
        """Commit what is buffered; on failure keep it (for the next flush) and report the error."""
        with self._flush_lock:
            self._flush()

    def _flush(self) -> None:
        with self._lock:
            demo_id, first, rows = self.demo_id, self.stored, list(self._pending)
        if not demo_id or not rows:
            return
        try:
            self.store.append(demo_id, first, rows)
        except StoreError as error:
            with self._lock:
                first_failure, self.storage_error = self.storage_error is None, str(error)
            if first_failure and self.log:
                self.log.error("cannot store samples; keeping them and retrying", demonstration=demo_id,
                               error=str(error), pending=len(rows))
            raise
        with self._lock:
            del self._pending[:len(rows)]
            self.stored += len(rows)
            recovered, self.storage_error = self.storage_error is not None, None
        if recovered and self.log:
            self.log.info("storing samples again", demonstration=demo_id, stored=self.stored)

    def flush_quietly(self) -> None:
        """The periodic flush: a failure is already reported by `status()` (and logged once).

        While writes fail, retried once a second rather than at every period: each attempt
        rewrites the whole backlog."""
        if self.storage_error is not None and time.monotonic() < self._retry_at:
            return
        try:
            self.flush()
        except StoreError:
            self._retry_at = time.monotonic() + RETRY_PERIOD_S

    def start(self, operator: str | None) -> dict:
        with self._lock:
            if self.demo_id is not None:
                raise PbdError(f"already recording {self.demo_id}; stop it first")
            frame = self._frame
            self.demo_id = self.store.start(operator, frame and frame["calibration_id"], frame)
            self.calibration_id = frame and frame["calibration_id"]
            self.stored, self._pending, self._first_t, self._last_t, self.seam_open = 0, [], None, None, False
            self.lost, self._gaps, self._gap_open, self.storage_error = 0, [], False, None
            return {"demonstration_id": self.demo_id, "calibration_id": self.calibration_id}

    def stop(self) -> dict:
        """End the recording once everything buffered is stored; if it cannot be, the recording goes on."""
        with self._flush_lock:
            with self._lock:
                if self.demo_id is None:
                    raise PbdError("not recording")
                demo_id, waiting = self.demo_id, len(self._pending)
            try:
                self._flush()
                with self._lock:
                    gaps = [dict(g) for g in self._gaps]
                self.store.finish(demo_id, gaps)
            except StoreError as error:
                raise PbdError(f"cannot end {demo_id}: {error}; {waiting} samples wait in memory and the "
                               f"recording goes on: free space or fix the state directory, then stop again") from None
            with self._lock:
                self.demo_id = None
        return self.store.get(demo_id).summary()

    def seam(self, action: str) -> dict:
        with self._lock:
            if self.demo_id is None or self._last_t is None:
                raise PbdError("seam markers need a recording with tip samples")
            demo_id, t = self.demo_id, self._last_t
        self.store.add_command(demo_id, t, action)  # a failed write (disk full) is the command's error
        with self._lock:
            self.seam_open = action == "start"
        return {"t_s": t, "action": action}

    def status(self) -> dict:
        with self._lock:
            duration = 0.0 if self._first_t is None else self._last_t - self._first_t
            return RECORDING.build(recording=self.demo_id is not None, demonstration_id=self.demo_id,
                                   samples_stored=self.stored, duration_s=duration,
                                   calibration_id=self.calibration_id, seam_open=self.seam_open,
                                   samples_pending=len(self._pending), samples_lost=self.lost,
                                   storage_error=self.storage_error)


def planner_settings(defaults: PlannerServiceSettings, args: dict) -> PlannerSettings:
    try:
        base = PlannerSettings(tolerance_mm=float(args.get("tolerance_mm", defaults.tolerance_mm)),
                               lift_off_mm=defaults.lift_off_mm or None)
        moves = dataclasses.replace(base.moves, **{k: float(args[k]) for k in MOVE_OVERRIDES if k in args})
        weld = WeldSettings(**{k: args[k] for k in WELD_OVERRIDES if args.get(k) is not None})
        return dataclasses.replace(base, moves=moves, weld=weld, plan_format=int(args.get("plan_format", 3)))
    except (TypeError, ValueError) as error:
        raise PbdError(f"bad planner settings: {error}") from None


def schedules_listing() -> dict:
    """The weld schedule library and the joint types, for the UI's pickers."""
    return {"schedules": default_library().listing(), "defaults": dict(default_library().defaults),
            "joints": [{"joint": joint, "work_angle_deg": NOMINAL_WORK_ANGLE_DEG[joint], "sided": joint in SIDED_JOINTS}
                       for joint in JOINT_TYPES]}


class Planner:
    def __init__(self, settings: PlannerServiceSettings, store: DemonstrationStore, announce, log=None) -> None:
        self.settings, self.store, self.announce = settings, store, announce
        self.recorder = Recorder(store, max_pending=settings.max_pending_samples, log=log)
        self.motive = MotiveMode()
        self.views = FixtureViews()

    def on_frame(self, message: dict) -> None:
        self.recorder.on_frame(message)
        self.views.on_frame(message)

    def on_tip(self, tip: dict) -> None:
        self.views.on_tip(tip)
        self.recorder.on_tip(tip)

    def start_demo(self, args: dict, operator: str | None) -> dict:
        allowed = self.settings.record_edit_mode or args.get("allow_edit_mode") is True
        refusal = self.motive.refusal(allowed) or self.views.refusal()
        if refusal:
            raise PbdError(refusal)
        return self.recorder.start(operator)

    def plan(self, args: dict, operator: str | None) -> dict:
        demo_id = args.get("demonstration_id")
        if not demo_id:
            raise PbdError("plan needs demonstration_id")
        demo = self.store.get(str(demo_id))
        if demo.frame is None:
            raise PbdError(f"{demo.id} was recorded without a calibration; calibrate, then record again")
        samples = self.store.samples(demo.id)
        if len(samples) == 0:
            raise PbdError(f"{demo.id} has no tip samples")
        commands = [SeamCommand(t, action) for t, action in self.store.commands(demo.id)]
        # A robot-assisted frame's map and TCP error come with the demonstration (planning.robot_session).
        plan = plan_in_session(samples[:, 0], samples[:, 1:4], demo.frame["origin_mocap_mm"],
                               demo.frame["R_mocap_from_user"], planner_settings(self.settings, args),
                               demo.frame.get("robot_session"), commands=commands,
                               demonstration_id=demo.id, calibration_id=demo.calibration_id)
        if not plan["moves"]:
            # A plan without moves would only be refused later by the gateway, as "malformed".
            why = "; ".join(plan["warnings"][:3]) or "no seam was found"
            raise PbdError(f"{demo.id} gives no weld: {why}")
        validate_plan(plan)
        plan_id, version = self.store.add_plan(demo.id, demo.calibration_id, plan, operator)
        announcement = PLAN_ANNOUNCEMENT.build(plan_id=plan_id, plan_version=version, demonstration_id=demo.id,
                                               calibration_id=demo.calibration_id, moves=len(plan["moves"]),
                                               seams=plan["seams"], warnings=plan["warnings"])
        self.announce(announcement)
        return {k: v for k, v in announcement.items() if k not in ("schema", "v")}

    def plan_defaults(self) -> dict:
        """The values `plan` uses for each setting not given (the UI shows them, not "default")."""
        settings = planner_settings(self.settings, {})
        return {"tolerance_mm": settings.tolerance_mm, **{k: getattr(settings.moves, k) for k in MOVE_OVERRIDES}}

    def commands(self) -> dict:
        r = self.recorder
        return {
            "start_demo": self.start_demo,
            "stop_demo": lambda args, op: r.stop(),
            "seam_start": lambda args, op: r.seam("start"),
            "seam_stop": lambda args, op: r.seam("stop"),
            "plan": self.plan,
            "list_demos": lambda args, op: self.store.list(),
            "get_demo": lambda args, op: {**self.store.get(str(args.get("id"))).summary(),
                                          "samples": self.store.samples(str(args.get("id"))).tolist()},
            "list_plans": lambda args, op: self.store.plans(),
            "get_plan": lambda args, op: self.store.plan(str(args.get("id")), args.get("version")),
            "status": lambda args, op: {**r.status(), "plan_defaults": self.plan_defaults()},
            "list_schedules": lambda args, op: schedules_listing(),
        }


@service_main("planner")
def main(argv: list[str]) -> int:
    settings, bus, _ = service_settings("planner", PlannerServiceSettings, argv, description=__doc__)
    store = open_state(DemonstrationStore, settings.db_path)
    with running("planner", bus) as svc:
        try:
            for demo_id in store.recover():
                svc.log.warning("recording interrupted by a restart; its stored samples are kept",
                                demonstration=demo_id)
        except StoreError as error:  # e.g. a full disk: the next start marks them
            svc.log.error("cannot mark interrupted recordings", error=str(error))
        plans = svc.publisher(TOPICS["plan_announcements"], latched=True)
        recording = svc.publisher(TOPICS["recording"], reliable=False)
        planner = Planner(settings, store, plans.send, svc.log)
        for name, handler in planner.commands().items():
            svc.command(name, handler)
        svc.subscribe(TOPICS["user_frame"], planner.on_frame)
        in_force = svc.latched(TOPICS["user_frame"])
        if in_force is not None:
            planner.on_frame(in_force)
        svc.subscribe(TOPICS["tip_pose"], planner.on_tip, inline=True)
        svc.subscribe(TOPICS["capture_status"], planner.motive.on_capture_status)
        svc.every(settings.commit_period_s, planner.recorder.flush_quietly)
        svc.every(0.5, lambda: recording.send(planner.recorder.status()))
        svc.wait()
        try:
            planner.recorder.flush()  # a last attempt, whatever the retry period
        except StoreError:
            svc.log.error("stopping with samples not stored", pending=planner.recorder.status()["samples_pending"])
    store.db.close()
    return 0
