"""Planning in a robot-assisted frame: a demonstration's tips moved by the session's residual map,
then the plan's targets moved back by its TCP error (docs/calibration.md). The planner service and
the qualification report both plan this way. Pure.
"""
from __future__ import annotations

from pbdcell.calibration.robot_assisted import corrected_tips
from pbdcell.calibration.robot_session import residual_map_from_json

from .planner import plan_demonstration
from .tool_correction import with_tcp_correction


def plan_in_session(tip_t_s, tip_mocap_mm, frame_origin, frame_rotation, settings, session: dict | None,
                    **options) -> dict:
    """`plan_demonstration` in the frame of a robot-assisted session. `session`: the frame file's
    `robot_session` ({session_id, tcp_error_tool_mm, residual_map}; a null residual_map or TCP error
    is not applied), or None for a frame of another method (planned as it is)."""
    if session is None:
        return plan_demonstration(tip_t_s, tip_mocap_mm, frame_origin, frame_rotation, settings, **options)
    tips = tip_mocap_mm
    if session.get("residual_map") is not None:  # where the robot really goes, as the parked poses mapped it
        tips = corrected_tips(tip_mocap_mm, residual_map_from_json(session["residual_map"]))
    plan = plan_demonstration(tip_t_s, tips, frame_origin, frame_rotation, settings, **options)
    if session.get("tcp_error_tool_mm") is not None:
        plan = with_tcp_correction(plan, session["tcp_error_tool_mm"])
    plan["settings"]["robot_session"] = {"session_id": session.get("session_id"),
                                         "residual_map": session.get("residual_map") is not None,
                                         "tcp_error_tool_mm": session.get("tcp_error_tool_mm")}
    return plan
