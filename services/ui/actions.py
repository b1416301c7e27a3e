"""Every command the UI can send, with its argument model: the JSON API's one table.

`CHANGES` need a logged-in operator and a CSRF token (POST /api/cmd/<service>/<command>),
and an operator whose role reaches the action's (`teach` < `run`; accounts.py): what makes
the robot move needs `run`; stopping and disarming it, like teaching, needs only `teach`;
`READS` change nothing and are open to watchers (GET /api/<service>/<command>?args).
Unknown fields are refused, so a typo in an argument is a 422, not a silently ignored value.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt


class Args(BaseModel):
    model_config = ConfigDict(extra="forbid")


class NoArgs(Args):
    pass


class StartDemoArgs(Args):
    allow_edit_mode: bool = False  # record while Motive plays back a take


class EdgeArgs(Args):
    edge: Literal["x", "y"]
    purpose: Literal["calibrate", "verify"] = "calibrate"
    add_stroke: bool = False  # trace the edge once more into the same buffer


class VerifyArgs(Args):
    edge: Literal["x", "y"]


class ComputeArgs(Args):
    method: Literal["optimal", "paper", "seated"] | None = None


Point3 = tuple[float, float, float]


class SessionPlanArgs(Args):
    """The box the session's poses fill (user mm): both corners, or neither (the calibrator's setting);
    the grid of poses along user x, y, z (none: the calibrator's setting; it checks the counts)."""
    box_min_user_mm: Point3 | None = None
    box_max_user_mm: Point3 | None = None
    grid: tuple[StrictInt, StrictInt, StrictInt] | None = None


class IdArgs(Args):
    id: str = Field(min_length=1, max_length=200)


Joint = Literal["butt", "fillet", "lap", "corner", "bead_on_plate"]


class WeaveArgs(Args):
    pattern: Literal["sine", "triangle", "trapezoid"]
    amplitude_mm: float = Field(gt=0, le=20)
    frequency_hz: float = Field(gt=0, le=10)


class SeamWeldArgs(Args):
    """One seam's weld settings (docs/planning.md, section 5a)."""
    joint: Joint | None = None
    side: Literal["left", "right"] | None = None
    schedule: str | None = Field(None, min_length=1, max_length=48)
    angles: Literal["joint", "taught"] | None = None
    joint_angle_deg: float | None = Field(None, gt=0, le=90)
    travel_angle_deg: float | None = Field(None, ge=-45, le=45)
    weave: WeaveArgs | None = None


class PlanArgs(Args):
    demonstration_id: str = Field(min_length=1, max_length=200)
    joint: Joint | None = None
    side: Literal["left", "right"] | None = None
    schedule: str | None = Field(None, min_length=1, max_length=48)
    angles: Literal["joint", "taught"] | None = None
    joint_angle_deg: float | None = Field(None, gt=0, le=90)
    seams: dict[str, SeamWeldArgs] | None = Field(None, max_length=200)
    plan_format: Literal[1, 2, 3] | None = None
    tolerance_mm: float | None = Field(None, gt=0, le=50)
    work_angle_deg: float | None = Field(None, ge=-90, le=90)
    travel_angle_deg: float | None = Field(None, ge=-90, le=90)
    weld_speed_mm_s: float | None = Field(None, gt=0, le=2000)
    approach_speed_mm_s: float | None = Field(None, gt=0, le=2000)
    transfer_speed_mm_s: float | None = Field(None, gt=0, le=5000)
    safe_height_mm: float | None = Field(None, ge=0, le=1000)


class PlanRefArgs(Args):
    id: str = Field(min_length=1, max_length=200)
    version: int | None = Field(None, ge=1)


class LoadPlanArgs(Args):
    plan_id: str = Field(min_length=1, max_length=200)
    version: int | None = Field(None, ge=1)
    transport: Literal["ftp", "socket"] | None = None
    dry_run: bool | None = None                               # every move with the torch off
    speed_percent: float | None = Field(None, gt=0, le=100)   # speeds scaled when sent (not live)
    step_mode: bool | None = None                             # single step: one move per Step, torch off
    park_s: float | None = Field(None, gt=0, le=60)           # parked: the arm rests this long at every move's end


class CheckPlanArgs(Args):
    plan_id: str = Field(min_length=1, max_length=200)
    version: int | None = Field(None, ge=1)


class ClearArgs(Args):
    clear: bool


class ClampArgs(Args):
    clamped: bool


class OverrideArgs(Args):
    percent: int = Field(ge=1, le=100)


class AlarmArgs(Args):
    id: int = Field(ge=1)


@dataclass(frozen=True)
class Action:
    service: str
    command: str
    args: type[Args]
    summary: str
    role: str = "teach"  # the least role that may send it (changes only)


CHANGES = (
    Action("calibrator", "start_edge", EdgeArgs, "Start collecting the X or Y edge"),
    Action("calibrator", "stop_edge", NoArgs, "Stop collecting the edge"),
    Action("calibrator", "compute", ComputeArgs, "Fit the user frame from the collected edges; it becomes current"),
    Action("calibrator", "verify", VerifyArgs, "Compare a verify trace with the current frame"),
    Action("calibrator", "make_current", IdArgs, "Make a stored calibration the current one"),
    Action("calibrator", "robot_session_plan", SessionPlanArgs,
           "Make a robot-assisted session: its parked-pose program (poses filling a box of the user frame), "
           "for the robot gateway to load parked"),
    Action("calibrator", "compute_robot_session", NoArgs,
           "Fit the user frame from the robot-assisted session's parked poses; it becomes current"),
    Action("sim", "clamp_pointer", ClampArgs, "Simulated Motive: the pointer clamped in the robot's tool, or back in the hand"),
    Action("tracker", "retake_fixture_reference", NoArgs,
           "Take the drift check's fixture reference again (then calibrate the user frame again)"),
    Action("planner", "start_demo", StartDemoArgs, "Start recording a demonstration"),
    Action("planner", "stop_demo", NoArgs, "Stop recording"),
    Action("planner", "seam_start", NoArgs, "Mark the start of a seam in the demonstration"),
    Action("planner", "seam_stop", NoArgs, "Mark the end of a seam"),
    Action("planner", "plan", PlanArgs, "Plan (or re-plan) a demonstration with these settings"),
    Action("robot-gateway", "load_plan", LoadPlanArgs, "Check and send a plan to the robot", role="run"),
    Action("robot-gateway", "declare_clear", ClearArgs, "Declare the cell clear (or not clear) of people", role="run"),
    Action("robot-gateway", "arm", NoArgs, "Arm the run", role="run"),
    Action("robot-gateway", "disarm", NoArgs, "Disarm the run"),
    Action("robot-gateway", "start", NoArgs, "Start the motion (only when clear and armed)", role="run"),
    Action("robot-gateway", "stop", NoArgs, "Stop the motion at once"),
    Action("robot-gateway", "step", NoArgs, "Single step: release the next move", role="run"),
    Action("robot-gateway", "set_override", OverrideArgs, "Live speed override, 1-100 % of the planned speeds",
           role="run"),
    Action("robot-gateway", "acknowledge", AlarmArgs, "Acknowledge one alarm (who and when are logged)"),
)

READS = (
    Action("calibrator", "history", NoArgs, "Stored calibrations, newest first"),
    Action("calibrator", "get", IdArgs, "One calibration: summary, frame document, edge traces"),
    Action("calibrator", "status", NoArgs, "Current calibration and acquisition feedback"),
    Action("planner", "list_demos", NoArgs, "Stored demonstrations"),
    Action("planner", "get_demo", IdArgs, "One demonstration with its samples"),
    Action("planner", "list_plans", NoArgs, "Stored plans"),
    Action("planner", "get_plan", PlanRefArgs, "One plan (newest version unless given)"),
    Action("planner", "status", NoArgs, "The recording state"),
    Action("planner", "list_schedules", NoArgs, "The weld schedule library and the joint types"),
    Action("robot-gateway", "check_plan", CheckPlanArgs, "Safety check of a plan without loading it"),
    Action("robot-gateway", "status", NoArgs, "The robot state"),
    Action("robot-gateway", "runs", NoArgs, "The run log"),
    Action("robot-gateway", "alarms", NoArgs, "The alarm and event log, newest first"),
)
