"""The planner: from a demonstration (tip stream) to a program plan (format v1).

`plan_demonstration` is the whole pipeline as one pure function; the steps are
modules of their own: `segmentation` (which motions are seams), `smoothing`,
`fitting` (lines and arcs within a tolerance), `orientation` (how the torch is held)
and `plan_builder` (the moves). `plan_schema` / `validate_plan` define the format.
"""
from pbdcell.planning.plan_schema import PLAN_SCHEMA_ID, PlanError, plan_schema, validate_plan

__all__ = ["PLAN_SCHEMA_ID", "PlanError", "plan_schema", "validate_plan"]
