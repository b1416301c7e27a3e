"""Plan format 3: format 2 with units and frames in the move names and a vendor-neutral orientation.

A move carries `to_mm`, `via_mm` (circular), `speed_mm_s`, `blend_mm` and its tool orientation as
a unit quaternion `orientation_quat_user_from_tool` [x, y, z, w] (scalar last, w >= 0), required;
there is no Comau ZYZ in a format 3 plan (a Comau backend derives it). The welding data of format 2
(`schedules`, each seam's `weld`) is optional in format 3, both or neither: a plan without them is
a pen plan (format 1's), one with them runs the arc sequence. Every other field is format 2's.

`upgrade_plan(plan)` takes a plan of format 1, 2 or 3 and gives it as format 3 (the one converter
readers use); `validate_plan_v3` checks one. The published copy is `schemas/plan-v3.schema.json`
(`python -m pbdcell.planning.plan_schema_v3 > schemas/plan-v3.schema.json`); docs/plan-format.md
describes the format and the upgrade.
"""
from __future__ import annotations

import copy
import json
import re
import sys

import jsonschema
import numpy as np

from pbdcell.planning.orientation import quat_from_zyz
from pbdcell.planning.plan_schema import PlanError, _check_against, derived_schema
from pbdcell.planning.plan_schema_v2 import PLAN_V2_SCHEMA, validate_plan_v2

PLAN_V3_SCHEMA_ID = "https://pbdcell.org/schemas/plan-v3.schema.json"
PLAN_V3_FORMAT_VERSION = 3

# Format 1/2 move field -> format 3 move field (the values are the same numbers).
RENAMED_MOVE_FIELDS = {"to": "to_mm", "via": "via_mm", "speed": "speed_mm_s", "blend": "blend_mm"}
QUAT = "orientation_quat_user_from_tool"
UNIT_QUAT_TOLERANCE = 1e-3


def _v3_move(move_v2: dict) -> dict:
    move = copy.deepcopy(move_v2)
    properties = move["properties"]
    for old, new in RENAMED_MOVE_FIELDS.items():
        properties[new] = properties.pop(old)
    properties["to_mm"]["description"] = "target TCP position, robot user frame, mm"
    properties["via_mm"]["description"] = "a point on the arc between the start and `to_mm`, mm (circular only)"
    properties["blend_mm"]["description"] = "fly distance, mm; 0 = stop at `to_mm`"
    del properties["orientation_zyz"], properties["orientation_quat"]
    properties[QUAT] = {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4,
                        "description": "tool orientation at `to_mm`: the rotation user_from_tool as a unit "
                                       "quaternion [x, y, z, w] (scalar last), w >= 0"}
    move["required"] = ["type", "to_mm", QUAT, "speed_mm_s", "blend_mm", "process", "seam"]
    move["allOf"][0] = {"if": {"properties": {"type": {"const": "circular"}}},
                        "then": {"required": ["via_mm"]},
                        "else": {"not": {"required": ["via_mm"]}}}
    return move


def _v3_schema() -> dict:
    schema = derived_schema(PLAN_V2_SCHEMA, PLAN_V3_SCHEMA_ID, PLAN_V3_FORMAT_VERSION,
                            "pbdcell program plan, format v3 (units in names, vendor-neutral orientation)")
    schema["properties"]["moves"]["items"] = _v3_move(schema["properties"]["moves"]["items"])
    # The welding data is optional (a pen plan has none), but both or neither.
    schema["required"] = [key for key in schema["required"] if key != "schedules"]
    seam = schema["properties"]["seams"]["items"]
    seam["required"] = [key for key in seam["required"] if key != "weld"]
    schema["allOf"] = [{
        "if": {"required": ["schedules"]},
        "then": {"properties": {"seams": {"items": {"required": ["weld"]}}}},
        "else": {"properties": {"seams": {"items": {"not": {"required": ["weld"]}}}}},
    }]
    return schema


PLAN_V3_SCHEMA: dict = _v3_schema()
_VALIDATOR = jsonschema.Draft202012Validator(PLAN_V3_SCHEMA)


def _error(path: str, message: str) -> PlanError:
    return PlanError(f"plan is not format v3 at {path}: {message}")


def validate_plan_v3(plan: dict) -> None:
    """Raise PlanError naming the JSON path of the first problem in a format 3 plan."""
    _check_against(_VALIDATOR, plan, "v3")
    # Positions, speeds and blends are checked with formats 1 and 2 (below), in their words.
    for index, move in enumerate(plan["moves"]):
        quat = np.asarray(move[QUAT], dtype=float)
        if not np.all(np.isfinite(quat)) or abs(float(np.linalg.norm(quat)) - 1.0) > UNIT_QUAT_TOLERANCE:
            raise _error(f"$.moves[{index}].{QUAT}", f"{move[QUAT]!r} is not a unit quaternion")
        if quat[3] < 0:
            raise _error(f"$.moves[{index}].{QUAT}", f"{move[QUAT]!r} has w < 0 (the plan keeps w >= 0)")
    # Everything else is format 2's (or 1's): check it there, on the same plan with its moves in those names.
    try:
        _validate_older(_older(plan))
    except PlanError as error:
        message = str(error).replace("format v1", "format v3").replace("format v2", "format v3")
        # The place in format 3's names (the older checks ran on the moves renamed back).
        message = re.sub(r"(\$\.moves\[\d+\]\.)(to|via|speed|blend|orientation_zyz)\b",
                         lambda m: m.group(1) + {**RENAMED_MOVE_FIELDS, "orientation_zyz": QUAT}[m.group(2)], message)
        raise PlanError(message) from None


def _older(plan: dict) -> dict:
    """A format 3 plan with its moves in format 1/2 names (ZYZ from the quaternion), for the checks
    formats 1 and 2 share (numbers, arcs, seam references, schedules). Not a reader's format."""
    from pbdcell.planning.orientation import zyz_from_quat
    from pbdcell.planning.plan_schema import PLAN_SCHEMA_ID
    from pbdcell.planning.plan_schema_v2 import PLAN_V2_SCHEMA_ID

    out = copy.deepcopy(plan)
    welding = "schedules" in plan
    out.update(schema=PLAN_V2_SCHEMA_ID if welding else PLAN_SCHEMA_ID, version=2 if welding else 1)
    for move in out["moves"]:
        for old, new in RENAMED_MOVE_FIELDS.items():
            if new in move:
                move[old] = move.pop(new)
        quat = move.pop(QUAT)
        move["orientation_zyz"] = zyz_from_quat(quat).tolist()
    return out


def older_plan(plan: dict) -> dict:
    """A format 3 plan (checked) as format 2 (with welding data) or 1 (without): the moves in the
    old names, the orientation as Comau ZYZ. For gateways that read only the older formats."""
    validate_plan_v3(plan)
    out = _older(plan)
    _validate_older(out)
    return out


def _validate_older(plan: dict) -> None:
    from pbdcell.planning.plan_schema import validate_plan
    if plan["version"] == 2:
        validate_plan_v2(plan)
    else:
        validate_plan(plan)


def upgrade_plan(plan: dict) -> dict:
    """The plan as format 3, from format 1, 2 or 3 (checked first: PlanError names the problem).

    Moves get the format 3 names; the orientation becomes the quaternion of `orientation_zyz`
    (format 1's optional `orientation_quat` is dropped: it is the same rotation). Format 2's
    welding data stays; a format 1 plan has none. A format 3 plan comes back as a checked copy.
    """
    version = plan.get("version") if isinstance(plan, dict) else None
    if version == PLAN_V3_FORMAT_VERSION:
        validate_plan_v3(plan)
        return copy.deepcopy(plan)
    if version not in (1, 2):
        raise PlanError(f"plan format {version!r} is not one this version reads (1, 2 or 3)")
    _validate_older(plan)
    out = renamed_plan(plan)
    validate_plan_v3(out)
    return out


def renamed_move(move: dict) -> dict:
    """One format 1/2 move in format 3 names, unchecked (`upgrade_plan` checks before and after).
    An orientation that is not three finite numbers is carried as it is, for a reader that
    names the problem by move (the safety check)."""
    out = dict(move)
    for old, new in RENAMED_MOVE_FIELDS.items():
        if old in out:
            out[new] = out.pop(old)
    out.pop("orientation_quat", None)
    if "orientation_zyz" in out:
        zyz = out.pop("orientation_zyz")
        try:
            angles = np.asarray(zyz, dtype=float)
            ok = angles.shape == (3,) and bool(np.all(np.isfinite(angles)))
        except (TypeError, ValueError):
            ok = False
        out[QUAT] = quat_from_zyz(angles) if ok else zyz
    return out


def renamed_plan(plan: dict) -> dict:
    """A copy of a plan with format 3's header and move names, unchecked: `upgrade_plan` without
    its checks, for readers that must diagnose a broken plan move by move rather than refuse it whole.
    A format 3 plan comes back as a copy."""
    out = copy.deepcopy(plan)
    if plan.get("version") == PLAN_V3_FORMAT_VERSION:
        return out
    out.update(schema=PLAN_V3_SCHEMA_ID, version=PLAN_V3_FORMAT_VERSION)
    moves = out.get("moves")
    if isinstance(moves, list):
        out["moves"] = [renamed_move(move) if isinstance(move, dict) else move for move in moves]
    return out


if __name__ == "__main__":
    json.dump(PLAN_V3_SCHEMA, sys.stdout, indent=2)
    sys.stdout.write("\n")
