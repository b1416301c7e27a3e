"""Known PDL2 names: the caputomarco grammar's lists (data/pdl2-names.json, MIT) plus ours.

The JSON lists system variables (without `$`), built-in routines and constants, and
keywords (some multi-word, e.g. "MOVE LINEAR"). `LANGUAGE_WORDS` adds operators and
literals every PDL2 program uses that the grammar matches elsewhere, and `C4G_WORDS`
the C4G-only routine named in pdl2.md section 1.10.
"""
from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

LANGUAGE_WORDS = frozenset({"TRUE", "FALSE", "ON", "OFF", "AND", "OR", "NOT", "MOD", "DIV", "XOR", "VIA", "FILE",
                            "DOWNTO", "ALONG", "OF", "ARM", "NL"})
C4G_WORDS = frozenset({"DV4_CNTRL"})
TYPE_WORDS = frozenset({"INTEGER", "REAL", "BOOLEAN", "STRING", "VECTOR", "POSITION", "JOINTPOS", "XTNDPOS",
                        "ARRAY", "RECORD", "NODE", "PATH", "SEMAPHORE", "NODEDEF"})


@lru_cache(maxsize=1)
def _data() -> dict:
    text = resources.files("pbdcell.pdl2").joinpath("data/pdl2-names.json").read_text(encoding="utf-8")
    return json.loads(text)


@lru_cache(maxsize=1)
def system_variables() -> frozenset[str]:
    """Predefined `$` variables, upper case, without the `$`."""
    return frozenset(name.upper() for name in _data()["system_variables"])


@lru_cache(maxsize=1)
def builtins() -> frozenset[str]:
    return frozenset(name.upper() for name in _data()["builtins"]) | C4G_WORDS


@lru_cache(maxsize=1)
def keywords() -> frozenset[str]:
    """Single words of the grammar's keywords (multi-word entries split)."""
    words = {word.upper() for entry in _data()["keywords"] for word in entry.split()}
    return frozenset(words | LANGUAGE_WORDS | TYPE_WORDS)
