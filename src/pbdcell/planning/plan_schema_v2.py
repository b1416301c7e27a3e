"""Plan format 2 (welding): format 1 plus, per seam, how it is welded, and the schedules.

Built from the format 1 schema (so every rule of format 1 holds in format 2, including
later tightening of its numbers) with: `schema` and `version` 2, a required `weld`
object in every seam (joint type, wall side, torch angles, schedule name, speed) and a
required top-level `schedules` object holding every schedule the seams name, in full,
so that a plan never depends on the schedule library of a later day (as `user_frame`
keeps it from depending on a later calibration). docs/plan-format.md says why this is a
new format and not optional fields of format 1; `plan_v1_from_v2` and
`plan_v2_from_v1` convert. The published copy is `schemas/plan-v2.schema.json`
(`python -m pbdcell.planning.plan_schema_v2 > schemas/plan-v2.schema.json`).
"""
from __future__ import annotations

import copy
import json
import sys

import jsonschema

from pbdcell.planning.defaults import TRAVEL_ANGLE_DEG, WORK_ANGLE_DEG
from pbdcell.planning.plan_schema import (PLAN_SCHEMA, PLAN_SCHEMA_ID, PlanError, _check_against, _check_seam_references,
                                         check_numbers, derived_schema)
from pbdcell.welding.joints import SIDES
from pbdcell.welding.schedules import (JOB_RANGE, JOINT_TYPES, MODES, NAME_PATTERN, NUMBERS, WEAVE_PATTERNS,
                                       ScheduleError, ScheduleLibrary, WeldSchedule)

PLAN_V2_SCHEMA_ID = "https://pbdcell.org/schemas/plan-v2.schema.json"
PLAN_V2_FORMAT_VERSION = 2


def _number(key: str, description: str = "") -> dict:
    unit, low, high = NUMBERS[key]
    return {"type": "number", "minimum": low, "maximum": high, "description": f"{description} ({unit})".strip()}


_ARC = {
    "job": {"type": "integer", "minimum": JOB_RANGE[0], "maximum": JOB_RANGE[1],
            "description": "synergic: the power source's job / program number"},
    "trim": _number("trim", "synergic: arc-length correction"),
    "wire_feed_m_min": _number("wire_feed_m_min", "wire feed speed (synergic: the job's nominal, informative)"),
    "voltage_v": _number("voltage_v", "manual: arc voltage"),
}

_WEAVE = {"type": "object", "additionalProperties": False, "required": ["pattern", "amplitude_mm", "frequency_hz"],
          "properties": {"pattern": {"enum": list(WEAVE_PATTERNS)}, "amplitude_mm": _number("amplitude_mm"),
                         "frequency_hz": _number("frequency_hz")}}

SCHEDULE_SCHEMA = {
    "type": "object",
    "description": "a weld schedule (docs/welding.md); rules between fields (job for synergic, wire feed and "
                   "voltage for manual) are checked by validate_plan",
    "required": ["name", "mode", "travel_speed_mm_s", "pre_flow_s", "post_flow_s", "burnback_s", "crater",
                 "material", "wire", "wire_diameter_mm", "gas", "thickness_mm", "joints"],
    "additionalProperties": False,
    "properties": {
        "name": {"type": "string", "pattern": f"^{NAME_PATTERN}$"},
        "description": {"type": "string"},
        "mode": {"enum": list(MODES)},
        **_ARC,
        "current_a": _number("current_a", "typical welding current, informative"),
        "travel_speed_mm_s": _number("travel_speed_mm_s", "travel speed"),
        "pre_flow_s": _number("pre_flow_s", "gas before arc on"),
        "post_flow_s": _number("post_flow_s", "gas after arc off"),
        "burnback_s": _number("burnback_s", "wire burn-back after the feed stops"),
        "crater": {"type": "object", "additionalProperties": False, "required": ["time_s"],
                   "properties": {"time_s": _number("time_s", "crater fill dwell at the seam end; 0 = none"), **_ARC}},
        "material": {"type": "string"},
        "wire": {"type": "string"},
        "wire_diameter_mm": _number("wire_diameter_mm"),
        "gas": {"type": "string"},
        "thickness_mm": _number("thickness_mm", "plate thickness"),
        "joints": {"type": "array", "minItems": 1, "items": {"enum": list(JOINT_TYPES)}},
        "weave": {"oneOf": [{"type": "null"}, _WEAVE]},
        "source": {"type": "string", "description": "where its values come from"},
    },
}

_RANGE = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}

WELD_SCHEMA = {
    "type": "object",
    "description": "how the seam is welded",
    "required": ["joint", "side", "angles_from", "work_angle_deg", "travel_angle_deg", "schedule",
                 "travel_speed_mm_s"],
    "additionalProperties": False,
    "properties": {
        "joint": {"enum": list(JOINT_TYPES)},
        "side": {"enum": [*SIDES, None], "description": "side of travel the wall is on (fillet, lap, corner); "
                                                        "null for butt and bead on plate"},
        "side_from": {"enum": ["operator", "pointer", "approach", "assumed", None],
                      "description": "what decided the side"},
        "angles_from": {"enum": ["joint", "taught", "operator"]},
        "work_angle_deg": {"type": "number", "exclusiveMinimum": 0, "maximum": 90,
                           "description": "torch from the plate toward the wall side, deg (mean when taught)"},
        "work_angle_range_deg": _RANGE,
        "travel_angle_deg": {"type": "number", "minimum": -90, "maximum": 90,
                             "description": "lean along the seam, positive = push, deg (mean when taught)"},
        "travel_angle_range_deg": _RANGE,
        "pointer_lean_deg": {"type": ["number", "null"],
                             "description": "median lean of the pointer across the seam, positive = tip left"},
        "schedule": {"type": "string", "description": "a key of the plan's `schedules`"},
        "travel_speed_mm_s": {"type": "number", "exclusiveMinimum": 0,
                              "description": "the speed of its welding moves, mm/s"},
        "weave": {**_WEAVE, "description": "this seam's weave, instead of its schedule's"},
    },
}


def _v2_schema() -> dict:
    schema = derived_schema(PLAN_SCHEMA, PLAN_V2_SCHEMA_ID, PLAN_V2_FORMAT_VERSION,
                            "pbdcell program plan, format v2 (welding)")
    schema["required"] = [*schema["required"], "schedules"]
    schema["properties"]["schedules"] = {"type": "object", "additionalProperties": SCHEDULE_SCHEMA,
                                         "description": "every schedule a seam names, by name, in full"}
    seam = schema["properties"]["seams"]["items"]
    seam["required"] = [*seam["required"], "weld"]
    seam["properties"]["weld"] = WELD_SCHEMA
    return schema


PLAN_V2_SCHEMA: dict = _v2_schema()
_VALIDATOR = jsonschema.Draft202012Validator(PLAN_V2_SCHEMA)


def validate_plan_v2(plan: dict) -> None:
    _check_against(_VALIDATOR, plan, "v2")
    try:
        check_numbers(plan)
        _check_seam_references(plan)
    except PlanError as error:
        raise PlanError(str(error).replace("format v1", "format v2")) from None
    schedules = plan["schedules"]
    for name, data in schedules.items():
        try:
            schedule = WeldSchedule.from_dict(data, f"$.schedules.{name}")
        except ScheduleError as error:
            raise PlanError(f"plan is not format v2: a schedule the robot must not get: {error}") from None
        if schedule.name != name:
            raise PlanError(f"plan is not format v2 at $.schedules.{name}.name: the schedule is filed under "
                            f"{name!r} but is named {schedule.name!r}")
    for index, seam in enumerate(plan["seams"]):
        if seam["weld"]["schedule"] not in schedules:
            raise PlanError(f"plan is not format v2 at $.seams[{index}].weld.schedule: "
                            f"{seam['weld']['schedule']!r} is not in $.schedules")


def plan_v1_from_v2(plan: dict) -> dict:
    """The same motions as format 1 (for a gateway that knows only format 1, or a pen).

    Drops the weld data: such a gateway switches the torch on and off and runs no arc
    sequence. The torch angles and speeds stay as planned.
    """
    validate_plan_v2(plan)
    out = copy.deepcopy(plan)
    out.update(schema=PLAN_SCHEMA_ID, version=1)
    out.pop("schedules")
    for seam in out["seams"]:
        seam.pop("weld")
    return out


def plan_v2_from_v1(plan: dict, library: ScheduleLibrary, joint: str = "butt", schedule: str | None = None) -> dict:
    """A format 1 plan as format 2: every seam gets `joint` and a schedule (the joint's default).

    The motions are kept as they are, speeds and torch angles included, so the weld data
    records the angles the format 1 plan was made with (its `settings`, else the format 1
    defaults of 90 and 10 deg), not the joint's nominal ones: re-plan for those.
    """
    from pbdcell.planning.plan_schema import validate_plan
    from pbdcell.welding.joints import JointError, check_joint, is_sided, joint_angle_deg

    validate_plan(plan)
    if plan["version"] != 1:
        raise PlanError(f"plan_v2_from_v1 converts format 1 plans, not format {plan['version']}")
    try:
        check_joint(joint)
        chosen = library.get(schedule) if schedule is not None else library.default_for(joint)
    except (JointError, ScheduleError) as error:
        raise PlanError(str(error)) from None
    moves_settings = (plan.get("settings") or {}).get("moves") or {}
    work = moves_settings.get("work_angle_deg")
    travel = moves_settings.get("travel_angle_deg")
    angle, side = joint_angle_deg(WORK_ANGLE_DEG if work is None else float(work))
    side_from = "operator" if side is not None else None
    if side is None and is_sided(joint):
        side, side_from = "right", "assumed"
    out = copy.deepcopy(plan)
    out.update(schema=PLAN_V2_SCHEMA_ID, version=PLAN_V2_FORMAT_VERSION, schedules={chosen.name: chosen.as_dict()})
    for seam in out["seams"]:
        seam["weld"] = {"joint": joint, "side": side if is_sided(joint) else None,
                        "side_from": side_from if is_sided(joint) else None, "angles_from": "operator",
                        "work_angle_deg": angle, "travel_angle_deg": TRAVEL_ANGLE_DEG if travel is None else float(travel),
                        "pointer_lean_deg": None, "schedule": chosen.name,
                        "travel_speed_mm_s": out["moves"][seam["first_move"]]["speed"]}
    validate_plan_v2(out)
    return out


if __name__ == "__main__":
    json.dump(PLAN_V2_SCHEMA, sys.stdout, indent=2)
    sys.stdout.write("\n")
