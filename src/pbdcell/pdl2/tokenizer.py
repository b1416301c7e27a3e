"""PDL2 source to tokens, line by line (comments dropped, strings kept whole)."""
from __future__ import annotations

import re
from dataclasses import dataclass

from pbdcell.errors import PbdError


class TokenizeError(PbdError):
    """A character sequence that is no PDL2 token (reported by the linter with its place)."""

    def __init__(self, line: int, col: int, message: str):
        super().__init__(message)
        self.line, self.col = line, col


@dataclass(frozen=True)
class Token:
    kind: str     # name, sysvar, number, string, op
    text: str     # names and sysvars upper-cased (PDL2 is case-insensitive); sysvars without '$'
    line: int     # 1-based
    col: int      # 1-based
    raw: str = ""  # as written, for messages

    def is_(self, *texts: str) -> bool:
        return self.kind in ("name", "op") and self.text in texts


_PATTERNS = [
    ("space", r"[ \t]+"),
    ("comment", r"--.*"),
    ("string", r"'(?:[^'\n])*'"),
    ("badstring", r"'[^\n]*"),
    ("number", r"0[xX][0-9A-Fa-f]+|\d+\.\d*(?:[eE][-+]?\d+)?|\d+(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?"),
    ("sysvar", r"\$[A-Za-z_][A-Za-z0-9_]*"),
    ("attribute", r"&[A-Za-z_][A-Za-z0-9_]*"),
    ("name", r"[A-Za-z_][A-Za-z0-9_]*"),
    ("op", r":=|::|<>|<=|>=|\.\.|==|!=|[()\[\]{},:;=<>+\-*/.&]"),
]
_SCANNER = re.compile("|".join(f"(?P<{kind}>{pattern})" for kind, pattern in _PATTERNS))


def tokenize_line(text: str, line: int) -> list[Token]:
    tokens, position = [], 0
    while position < len(text):
        match = _SCANNER.match(text, position)
        if match is None:
            char = text[position]
            hint = ": strings use single quotes" if char == '"' else ""
            raise TokenizeError(line, position + 1, f"unexpected character {char!r}{hint}")
        kind, value = match.lastgroup, match.group()
        if kind == "badstring":
            raise TokenizeError(line, position + 1, "string is not closed on this line")
        if kind not in ("space", "comment"):
            if kind == "sysvar":
                value = value[1:].upper()
            elif kind in ("name", "attribute"):
                value = value.upper()
            tokens.append(Token("name" if kind == "attribute" else kind, value, line, position + 1, match.group()))
        position = match.end()
    return tokens


def tokenize(source: str) -> list[list[Token]]:
    """Tokens of each line (index 0 = line 1); TokenizeError on the first bad character."""
    return [tokenize_line(text, number) for number, text in enumerate(source.splitlines(), start=1)]
