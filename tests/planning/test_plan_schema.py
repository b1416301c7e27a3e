"""Plan format v1: the published schema, the documented example and the validator."""
import copy
import json
import re
from pathlib import Path

import jsonschema
import pytest

from pbdcell.planning import PLAN_SCHEMA_ID, PlanError, plan_schema, validate_plan

REPO = Path(__file__).resolve().parents[2]


def documented_example() -> dict:
    text = (REPO / "docs" / "plan-format.md").read_text()
    block = re.search(r"## Example\s+```json\n(.*?)```", text, re.S).group(1)
    return json.loads(block)


def test_published_schema_file_is_the_library_schema():
    published = json.loads((REPO / "schemas" / "plan-v1.schema.json").read_text())
    assert published == plan_schema()
    assert published["$id"] == PLAN_SCHEMA_ID
    jsonschema.Draft202012Validator.check_schema(published)


def test_documented_example_is_valid():
    validate_plan(documented_example())


def broken(edit) -> dict:
    plan = copy.deepcopy(documented_example())
    edit(plan)
    return plan


@pytest.mark.parametrize("edit, where", [
    (lambda p: p["moves"][3].pop("via"), r"\$\.moves\[3\]"),
    (lambda p: p["moves"][2].update(via=[1, 2, 3]), r"\$\.moves\[2\]\.via: field not allowed"),
    (lambda p: p["moves"][0].update(type="spline"), r"\$\.moves\[0\]\.type"),
    (lambda p: p["moves"][1].update(to=[0, 0]), r"\$\.moves\[1\]\.to"),
    (lambda p: p["moves"][2].update(speed=0), r"\$\.moves\[2\]\.speed"),
    (lambda p: p["moves"][2].update(blend=-1), r"\$\.moves\[2\]\.blend"),
    (lambda p: p["moves"][2].update(seam=None), r"\$\.moves\[2\]"),
    (lambda p: p["moves"][0].update(process=True, seam="seam-1"), r"\$\.moves\[0\]"),
    (lambda p: p.update(units={"length": "m", "angle": "deg", "speed": "mm/s"}), r"\$\.units\.length"),
    (lambda p: p.pop("tolerance_mm"), r"\$:"),
    (lambda p: p["user_frame"]["R_mocap_from_user"].pop(), r"\$\.user_frame\.R_mocap_from_user"),
    (lambda p: p["seams"][0].update(last_move=9), r"\$\.seams\[0\]"),
    (lambda p: p["seams"][0].update(first_move=1), r"\$\.moves\[1\]"),
    (lambda p: p["moves"][4].update(seam="seam-1"), r"\$\.moves\[4\]\.seam"),
    (lambda p: p["moves"][2].update(colour="red"), r"\$\.moves\[2\]"),
])
def test_problems_are_reported_with_their_json_path(edit, where):
    with pytest.raises(PlanError, match=where):
        validate_plan(broken(edit))


def test_plan_schema_returns_a_copy():
    schema = plan_schema()
    schema["required"].clear()
    assert plan_schema()["required"]
