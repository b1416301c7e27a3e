"""Known PDL2 names: the grammar's lists (known_names.py, MIT) plus a few of ours.

`LANGUAGE_WORDS` adds operators and literals every PDL2 program uses that the grammar
matches by other rules, `TYPE_WORDS` the data types, and `C4G_WORDS` the C4G-only
routine named in pdl2.md section 1.10.
"""
from __future__ import annotations

from functools import lru_cache

from pbdcell.pdl2 import known_names

LANGUAGE_WORDS = frozenset({"TRUE", "FALSE", "ON", "OFF", "AND", "OR", "NOT", "MOD", "DIV", "XOR", "VIA", "FILE",
                            "DOWNTO", "ALONG", "OF", "ARM", "NL"})
C4G_WORDS = frozenset({"DV4_CNTRL"})
TYPE_WORDS = frozenset({"INTEGER", "REAL", "BOOLEAN", "STRING", "VECTOR", "POSITION", "JOINTPOS", "XTNDPOS",
                        "ARRAY", "RECORD", "NODE", "PATH", "SEMAPHORE", "NODEDEF"})


@lru_cache(maxsize=1)
def system_variables() -> frozenset[str]:
    """Predefined `$` variables, upper case, without the `$`."""
    return frozenset(known_names.SYSTEM_VARIABLES.upper().split())


@lru_cache(maxsize=1)
def builtins() -> frozenset[str]:
    return frozenset(known_names.BUILTINS.upper().split()) | C4G_WORDS


@lru_cache(maxsize=1)
def keywords() -> frozenset[str]:
    """Single words of the grammar's keywords (multi-word entries split), ours added."""
    return frozenset(known_names.KEYWORDS.upper().split()) | LANGUAGE_WORDS | TYPE_WORDS
