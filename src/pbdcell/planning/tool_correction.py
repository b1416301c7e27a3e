"""A plan moved for the TCP error a robot-assisted session found (calibration.robot_session).

The TCP the controller knows is off the real tool centre by `tcp_error_tool_mm`, fixed in the
tool frame; at attitude R_user_from_tool the tip lands R @ error away from every target. So each
target (and each arc's via point) is moved back by it, at the move's own attitude. The planner's
tools keep their heading along a seam, so this is nearly one offset for the whole plan; a tool that
turns gets its own at each move. Pure.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pbdcell.planning.orientation import matrix_from_zyz
from pbdcell.planning.plan_schema_v3 import QUAT


def _attitude(move: dict) -> np.ndarray:
    if QUAT in move:
        return Rotation.from_quat(move[QUAT]).as_matrix()
    if "orientation_quat" in move:
        return Rotation.from_quat(move["orientation_quat"]).as_matrix()
    return matrix_from_zyz(move["orientation_zyz"])


def with_tcp_correction(plan: dict, tcp_error_tool_mm) -> dict:
    """The plan (any format) with every target moved so that the real tool centre reaches it."""
    error = np.asarray(tcp_error_tool_mm, dtype=float).reshape(3)
    moves = []
    for move in plan["moves"]:
        offset = _attitude(move) @ error
        out = dict(move)
        for key in ("to_mm", "via_mm", "to", "via"):
            if key in move:
                out[key] = [round(float(v), 6) for v in np.asarray(move[key], dtype=float) - offset]
        moves.append(out)
    return {**plan, "moves": moves}
