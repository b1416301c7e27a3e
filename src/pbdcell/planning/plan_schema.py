"""The program plan, format v1: its JSON Schema and its validator.

The schema lives here as data so that every install carries it; the published copy
`schemas/plan-v1.schema.json` is generated from it (`python -m
pbdcell.planning.plan_schema > schemas/plan-v1.schema.json`) and a test keeps the two
identical. `docs/plan-format.md` explains the fields. Robot gateways read exactly this
format: change it only by adding optional fields, documented there.
"""
from __future__ import annotations

import copy
import json
import math
import sys

import jsonschema
import numpy as np

from pbdcell.errors import PbdError

PLAN_SCHEMA_ID = "https://pbdcell.org/schemas/plan-v1.schema.json"
PLAN_FORMAT_VERSION = 1


class PlanError(PbdError):
    """A plan that does not follow plan format v1."""


# Beyond these a number is a mistake, not a place or a speed: 100 m is far outside any cell,
# 5 m/s above any welding robot's TCP speed (the cell's own limits, robot/safety.py, are tighter).
MAX_COORDINATE_MM = 100_000.0
MAX_SPEED_MM_S = 5_000.0
MAX_BLEND_MM = 1_000.0
MAX_ANGLE_DEG = 360.0
# A circular move's via point must lie this far off the chord, and the circle be no larger:
# a via point on the chord (or nearly) leaves the arc undefined or a line in disguise.
MIN_VIA_OFF_CHORD_MM = 0.001
MAX_ARC_RADIUS_MM = 100_000.0
MAX_TEXT_CHARS = 1000


_XYZ_MM = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
_ID = {"type": ["string", "null"], "description": "identifier, or null when unknown"}

_MOVE = {
    "type": "object",
    "required": ["type", "to", "orientation_zyz", "speed", "blend", "process", "seam"],
    "additionalProperties": False,
    "properties": {
        "type": {"enum": ["joint", "linear", "circular"]},
        "to": {**_XYZ_MM, "description": "target TCP position, robot user frame, mm"},
        "via": {**_XYZ_MM, "description": "a point on the arc between the start and `to`, mm (circular only)"},
        "orientation_zyz": {**_XYZ_MM, "description": "tool orientation at `to`: Comau ZYZ Euler [a, e, r], deg, "
                                                      "R = Rz(a) Ry(e) Rz(r), in the user frame"},
        "orientation_quat": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4,
                             "description": "the same orientation as a unit quaternion [x, y, z, w]"},
        "speed": {"type": "number", "exclusiveMinimum": 0, "description": "TCP speed, mm/s"},
        "blend": {"type": "number", "minimum": 0, "description": "fly distance, mm; 0 = stop at `to`"},
        "process": {"type": "boolean", "description": "torch on during this move"},
        "seam": {**_ID, "description": "id of the seam this move welds; null in the air"},
    },
    "allOf": [
        {"if": {"properties": {"type": {"const": "circular"}}},
         "then": {"required": ["via"]},
         "else": {"not": {"required": ["via"]}}},
        {"if": {"properties": {"process": {"const": True}}},
         "then": {"properties": {"seam": {"type": "string"}, "type": {"enum": ["linear", "circular"]}}}},
    ],
}

_SEAM = {
    "type": "object",
    "required": ["id", "first_move", "last_move", "start", "end", "length_mm", "lines", "arcs",
                 "max_deviation_mm"],
    "additionalProperties": False,
    "properties": {
        "id": {"type": "string"},
        "first_move": {"type": "integer", "minimum": 0, "description": "index in `moves` of its first welding move"},
        "last_move": {"type": "integer", "minimum": 0, "description": "index in `moves` of its last welding move"},
        "start": _XYZ_MM,
        "end": _XYZ_MM,
        "length_mm": {"type": "number", "minimum": 0},
        "lines": {"type": "integer", "minimum": 0},
        "arcs": {"type": "integer", "minimum": 0},
        "max_deviation_mm": {"type": "number", "minimum": 0,
                             "description": "largest distance of the programmed path from the smoothed demonstration"},
        "t_start_s": {"type": "number", "description": "demonstration time where the seam starts, s"},
        "t_end_s": {"type": "number"},
        "source": {"enum": ["gesture", "command"], "description": "what delimited it: gestures or UI commands"},
        "fit_tolerance_mm": {"type": "number", "exclusiveMinimum": 0,
                             "description": "the bound the fit kept to against the smoothed path: the tolerance "
                                            "minus a margin for the smoothing's own uncertainty"},
    },
}

PLAN_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": PLAN_SCHEMA_ID,
    "title": "pbdcell program plan, format v1",
    "description": "Robot motions that weld the seams of one demonstration, in the robot user frame.",
    "type": "object",
    "required": ["schema", "version", "units", "user_frame", "demonstration", "tolerance_mm", "moves", "seams"],
    "additionalProperties": False,
    "properties": {
        "schema": {"const": PLAN_SCHEMA_ID},
        "version": {"const": PLAN_FORMAT_VERSION},
        "units": {
            "type": "object",
            "required": ["length", "angle", "speed"],
            "additionalProperties": False,
            "properties": {"length": {"const": "mm"}, "angle": {"const": "deg"}, "speed": {"const": "mm/s"}},
        },
        "user_frame": {
            "type": "object",
            "description": "the calibration the plan was made with: p_mocap = origin_mocap_mm + R_mocap_from_user @ p_user",
            "required": ["calibration_id", "origin_mocap_mm", "R_mocap_from_user"],
            "additionalProperties": False,
            "properties": {
                "calibration_id": _ID,
                "origin_mocap_mm": _XYZ_MM,
                "R_mocap_from_user": {"type": "array", "items": _XYZ_MM, "minItems": 3, "maxItems": 3,
                                      "description": "row-major; columns are the user axes in mocap coordinates"},
            },
        },
        "demonstration": {
            "type": "object",
            "required": ["id"],
            "properties": {
                "id": _ID,
                "frames": {"type": "integer", "minimum": 0},
                "t_start_s": {"type": "number"},
                "t_end_s": {"type": "number"},
            },
        },
        "tolerance_mm": {"type": "number", "exclusiveMinimum": 0},
        "settings": {"type": "object", "description": "the planner settings used (informative)"},
        "work_z_mm": {"type": ["number", "null"],
                      "description": "height of the work surface in the user frame (given or inferred), mm"},
        "warnings": {"type": "array", "items": {"type": "string"},
                     "description": "what the planner could not do as asked, for the operator"},
        "moves": {"type": "array", "items": _MOVE},
        "seams": {"type": "array", "items": _SEAM},
    },
}


def derived_schema(base: dict, schema_id: str, format_version: int, title: str) -> dict:
    """A copy of `base` as the schema of another plan format: its own id, title, and the
    `schema` and `version` constants a plan of that format carries (the caller adds what changed)."""
    schema = copy.deepcopy(base)
    schema["$id"] = schema_id
    schema["title"] = title
    schema["properties"]["schema"] = {"const": schema_id}
    schema["properties"]["version"] = {"const": format_version}
    return schema


def plan_schema(version: int = 1) -> dict:
    """The plan JSON Schema of format `version` (a fresh copy: callers may modify it)."""
    if version == 2:
        from pbdcell.planning.plan_schema_v2 import PLAN_V2_SCHEMA
        return copy.deepcopy(PLAN_V2_SCHEMA)
    return copy.deepcopy(PLAN_SCHEMA)


_VALIDATOR = jsonschema.Draft202012Validator(PLAN_SCHEMA)


def _json_path(path) -> str:
    return "$" + "".join(f"[{part}]" if isinstance(part, int) else f".{part}" for part in path)


def validate_plan(plan: dict) -> None:
    """Raise PlanError naming the JSON path of the first problem in `plan` (format 1, 2 or 3)."""
    if isinstance(plan, dict) and plan.get("version") == 3:
        from pbdcell.planning.plan_schema_v3 import validate_plan_v3
        return validate_plan_v3(plan)
    if isinstance(plan, dict) and plan.get("version") == 2:
        # Format 2 (welding): its own schema, then the same checks plus its schedules'.
        from pbdcell.planning.plan_schema_v2 import validate_plan_v2
        return validate_plan_v2(plan)
    _check_against(_VALIDATOR, plan, "v1")
    check_numbers(plan)
    _check_seam_references(plan)


def check_numbers(plan: dict) -> None:
    """What a schema cannot say (either format): every number finite and in range, every arc sound."""
    _check_values(plan, [])
    _check_ranges(plan)
    _check_arcs(plan["moves"])


def _check_against(validator, plan: dict, format_name: str) -> None:
    errors = sorted(validator.iter_errors(plan), key=lambda e: (list(map(str, e.absolute_path)), e.message))
    if errors:
        first = errors[0]
        path, message = list(first.absolute_path), first.message
        # `not: {required: [f]}` forbids field f; jsonschema's own wording for it is obscure.
        if first.validator == "not" and list(first.validator_value) == ["required"]:
            path.append(first.validator_value["required"][0])
            message = "field not allowed here"
        raise PlanError(f"plan is not format {format_name} at {_json_path(path)}: {message}")


def _error(path, message: str) -> PlanError:
    return PlanError(f"plan is not format v1 at {_json_path(path)}: {message}")


def _check_values(value, path: list) -> None:
    """Every number finite (JSON has no NaN or Infinity), every text one printable line."""
    if isinstance(value, dict):
        for key, item in value.items():
            _check_values(item, [*path, key])
    elif isinstance(value, list):
        for index, item in enumerate(value):
            _check_values(item, [*path, index])
    elif isinstance(value, float) and not math.isfinite(value):
        raise _error(path, f"{value!r} is not a finite number")
    elif isinstance(value, str):
        if any(ord(c) < 32 or 127 <= ord(c) < 160 for c in value):
            raise _error(path, f"{value[:40]!r} contains a control character (newline, tab, ...)")
        if len(value) > MAX_TEXT_CHARS:
            raise _error(path, f"text of {len(value)} characters, more than {MAX_TEXT_CHARS}")


def _within(path, values, limit: float, unit: str) -> None:
    for offset, v in enumerate(values if isinstance(values, list) else [values]):
        if abs(v) > limit:
            where = [*path, offset] if isinstance(values, list) else path
            raise _error(where, f"{v!r} {unit} is beyond +-{limit:g} {unit}")


def _check_ranges(plan: dict) -> None:
    frame = plan["user_frame"]
    _within(["user_frame", "origin_mocap_mm"], frame["origin_mocap_mm"], MAX_COORDINATE_MM, "mm")
    R = np.asarray(frame["R_mocap_from_user"], dtype=float)
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
        raise _error(["user_frame", "R_mocap_from_user"], "not a rotation (orthonormal, determinant +1)")
    if plan.get("work_z_mm") is not None:
        _within(["work_z_mm"], plan["work_z_mm"], MAX_COORDINATE_MM, "mm")
    _within(["tolerance_mm"], plan["tolerance_mm"], MAX_BLEND_MM, "mm")
    for index, move in enumerate(plan["moves"]):
        at = ["moves", index]
        _within([*at, "to"], move["to"], MAX_COORDINATE_MM, "mm")
        if "via" in move:
            _within([*at, "via"], move["via"], MAX_COORDINATE_MM, "mm")
        _within([*at, "orientation_zyz"], move["orientation_zyz"], MAX_ANGLE_DEG, "deg")
        _within([*at, "speed"], move["speed"], MAX_SPEED_MM_S, "mm/s")
        _within([*at, "blend"], move["blend"], MAX_BLEND_MM, "mm")
        if "orientation_quat" in move and abs(float(np.linalg.norm(move["orientation_quat"])) - 1.0) > 1e-3:
            raise _error([*at, "orientation_quat"], f"{move['orientation_quat']!r} is not a unit quaternion")
    for index, seam in enumerate(plan["seams"]):
        for key in ("start", "end"):
            _within(["seams", index, key], seam[key], MAX_COORDINATE_MM, "mm")


def _check_arcs(moves: list) -> None:
    """A circular move's via point off the chord from the previous target to its own, on a sane circle."""
    for index in range(1, len(moves)):
        move = moves[index]
        if move["type"] != "circular":
            continue
        start, via, end = (np.asarray(p, dtype=float) for p in (moves[index - 1]["to"], move["via"], move["to"]))
        chord = end - start
        length = float(np.linalg.norm(chord))
        at = ["moves", index, "via"]
        if length < MIN_VIA_OFF_CHORD_MM:
            raise _error(["moves", index, "to"], f"a circular move must end away from where it starts "
                                                 f"({start.tolist()}): a full circle is ambiguous")
        off = float(np.linalg.norm(np.cross(via - start, chord))) / length
        if off < MIN_VIA_OFF_CHORD_MM:
            raise _error(at, f"the via point {via.tolist()} lies on the chord from {start.tolist()} to {end.tolist()} "
                             f"({off:.2g} mm off it): an arc needs a via point off the straight line")
        a, b = float(np.linalg.norm(via - start)), float(np.linalg.norm(end - via))
        radius = a * b * length / (2.0 * off * length)
        if radius > MAX_ARC_RADIUS_MM:
            raise _error(at, f"the arc through {via.tolist()} has a radius of {radius:.3g} mm, beyond "
                             f"{MAX_ARC_RADIUS_MM:g} mm: a line in disguise")


def _check_seam_references(plan: dict) -> None:
    """What the schema cannot say: moves and the seams summary agree."""
    moves, seams = plan["moves"], plan["seams"]
    ids = [seam["id"] for seam in seams]
    if len(set(ids)) != len(ids):
        raise PlanError("plan is not format v1 at $.seams: seam ids must be unique")
    for index, seam in enumerate(seams):
        first, last = seam["first_move"], seam["last_move"]
        if not first <= last < len(moves):
            raise PlanError(f"plan is not format v1 at $.seams[{index}]: moves {first}..{last} "
                            f"are not a range within the {len(moves)} moves")
        for move_index in range(first, last + 1):
            if moves[move_index]["seam"] != seam["id"] or not moves[move_index]["process"]:
                raise PlanError(f"plan is not format v1 at $.moves[{move_index}]: a move inside seam "
                                f"{seam['id']!r}'s range must weld it (process true, seam {seam['id']!r})")
    ranges = {seam["id"]: range(seam["first_move"], seam["last_move"] + 1) for seam in seams}
    for move_index, move in enumerate(moves):
        if move["seam"] is not None and move_index not in ranges.get(move["seam"], ()):
            raise PlanError(f"plan is not format v1 at $.moves[{move_index}].seam: {move['seam']!r} "
                            f"is not a seam in $.seams whose move range holds this move")


if __name__ == "__main__":
    json.dump(PLAN_SCHEMA, sys.stdout, indent=2)
    sys.stdout.write("\n")
