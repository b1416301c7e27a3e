"""Planning in a robot-assisted frame: a demonstration's tips moved by the session's residual map,
then the plan's targets moved back by its TCP error (docs/calibration.md). The planner service and
the qualification report both plan this way. Pure.
"""
from __future__ import annotations

import numpy as np

from pbdcell.calibration.robot_assisted import DOMAIN_MARGIN_MM, corrected_tips, outside_domain_mm
from pbdcell.calibration.robot_session import residual_map_from_json

from .planner import plan_demonstration
from .tool_correction import with_tcp_correction


def plan_in_session(tip_t_s, tip_mocap_mm, frame_origin, frame_rotation, settings, session: dict | None,
                    **options) -> dict:
    """`plan_demonstration` in the frame of a robot-assisted session. `session`: the frame file's
    `robot_session` ({session_id, tcp_error_tool_mm, residual_map, held_out_max_mm}; a null residual_map
    or TCP error is not applied, a missing held_out_max_mm not checked), or None for a frame of another
    method (planned as it is)."""
    if session is None:
        return plan_demonstration(tip_t_s, tip_mocap_mm, frame_origin, frame_rotation, settings, **options)
    tips, residual_map = tip_mocap_mm, None
    if session.get("residual_map") is not None:  # where the robot really goes, as the parked poses mapped it
        residual_map = residual_map_from_json(session["residual_map"])
        tips = corrected_tips(tip_mocap_mm, residual_map)
    plan = plan_demonstration(tip_t_s, tips, frame_origin, frame_rotation, settings, **options)
    if residual_map is not None:
        _warn_outside(plan, residual_map)
    _warn_held_out(plan, session.get("held_out_max_mm"))
    if session.get("tcp_error_tool_mm") is not None:
        plan = with_tcp_correction(plan, session["tcp_error_tool_mm"])
    plan["settings"]["robot_session"] = {"session_id": session.get("session_id"),
                                         "residual_map": session.get("residual_map") is not None,
                                         "tcp_error_tool_mm": session.get("tcp_error_tool_mm")}
    return plan


def _warn_outside(plan: dict, residual_map: dict) -> None:
    """A warning on the plan when its seams leave the session's box by more than the map follows."""
    points = [point for move in plan["moves"] if move.get("process")
              for point in (move["to_mm"], move.get("via_mm")) if point is not None]
    if not points:
        return
    beyond = outside_domain_mm(np.array(points), residual_map)
    if beyond.max() > DOMAIN_MARGIN_MM:
        plan["warnings"].append(
            f"the seams reach {beyond.max():.0f} mm outside the robot session's box (its poses span "
            f"{_box_text(residual_map)} mm): beyond {DOMAIN_MARGIN_MM:g} mm its map is held, not fitted; "
            "run a session around this work")


def _warn_held_out(plan: dict, held_out_max_mm: float | None) -> None:
    """A warning on the plan when the session's frame, by its own estimate (each parked pose predicted
    from the others), misses by more than the plan is asked to hold: that error adds to the plan's."""
    if held_out_max_mm is not None and held_out_max_mm > plan["tolerance_mm"]:
        plan["warnings"].append(
            f"the robot session's frame misses its own poses by up to {held_out_max_mm:.2f} mm (each predicted "
            f"from the others), more than this plan's {plan['tolerance_mm']:g} mm tolerance: a finer grid of poses "
            "(session_grid) or a box closer around the work brings it down")


def _box_text(residual_map: dict) -> str:
    low, high = residual_map["box_min"], residual_map["box_max"]
    return " x ".join(f"{a:.0f}..{b:.0f}" for a, b in zip(low, high))
