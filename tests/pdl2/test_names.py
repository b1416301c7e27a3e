import json
from pathlib import Path

import pytest

from pbdcell.pdl2 import names

REFERENCE = Path("/work/shared/reference/pdl2-names.json")


def test_names_used_by_our_programs_are_known():
    assert {"LIN_SPD", "FLY_DIST", "FDOUT", "UFRAME", "TOOL", "ERROR", "DV_TOUT"} <= names.system_variables()
    assert {"POS", "DV_CNTRL", "DV4_CNTRL", "ERR_TRAP_ON", "POS_IN_RANGE", "SYS_CALL"} <= names.builtins()
    assert {"MOVEFLY", "ADVANCE", "ENDMOVE", "CONDITION", "WHEN", "CANCEL", "ALL", "TRUE", "MOD"} <= names.keywords()
    assert "LIN_SPEED" not in names.system_variables()


@pytest.mark.skipif(not REFERENCE.exists(), reason="the shared reference is not on this machine")
def test_lists_match_the_reference_data():
    data = json.loads(REFERENCE.read_text())
    assert names.system_variables() == {n.upper() for n in data["system_variables"]}
    assert names.builtins() - names.C4G_WORDS == {n.upper() for n in data["builtins"]}
    assert {w.upper() for k in data["keywords"] for w in k.split()} <= names.keywords()
