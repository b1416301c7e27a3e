"""Operator accounts (from a TOML or JSON file), salted scrypt password hashes, expiring sessions.

Accounts file (TOML; JSON with the same shape also works):

    [accounts.alice]
    password = "scrypt$16384$8$1$<salt hex>$<hash hex>"   # from `pbdcell ui hash-password`
    role = "run"     # optional: "run" (the default) or "teach"

Roles: `teach` may calibrate, demonstrate and plan, and may stop and disarm the robot;
`run` may also send a plan to the robot, declare the cell clear, arm and start it.

Sessions live in memory: restarting the UI logs everybody out, which is what we want
after a restart of the cell's control station.
"""
from __future__ import annotations

import hashlib
import hmac
import json
import secrets
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from pbdcell.errors import PbdError

SCRYPT_N, SCRYPT_R, SCRYPT_P = 2**14, 8, 1


class AccountsError(PbdError):
    """An accounts file or password hash that cannot be used."""


def hash_password(password: str, *, salt: bytes | None = None) -> str:
    salt = secrets.token_bytes(16) if salt is None else salt
    digest = hashlib.scrypt(password.encode(), salt=salt, n=SCRYPT_N, r=SCRYPT_R, p=SCRYPT_P, dklen=32)
    return f"scrypt${SCRYPT_N}${SCRYPT_R}${SCRYPT_P}${salt.hex()}${digest.hex()}"


def verify_password(password: str, stored: str) -> bool:
    try:
        kind, n, r, p, salt, digest = stored.split("$")
        if kind != "scrypt":
            raise ValueError(kind)
        expected = bytes.fromhex(digest)
        actual = hashlib.scrypt(password.encode(), salt=bytes.fromhex(salt), n=int(n), r=int(r), p=int(p),
                                dklen=len(expected))
    except ValueError:
        raise AccountsError("password hash is not 'scrypt$N$r$p$salt$hash' (make one with "
                            "`pbdcell ui hash-password`)") from None
    return hmac.compare_digest(actual, expected)


# Each role may do what the ones before it may, and more.
ROLES = ("teach", "run")


def may(role: str, needed: str) -> bool:
    """Whether an operator of `role` may send a command that needs role `needed`."""
    return ROLES.index(role) >= ROLES.index(needed)


@dataclass(frozen=True)
class Account:
    password_hash: str
    role: str = "run"


def parse_accounts(text: str, *, suffix: str = ".toml") -> dict[str, Account]:
    """User name -> account, from the text of an accounts file."""
    try:
        document = json.loads(text) if suffix == ".json" else tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as error:
        raise AccountsError(f"accounts file: {error}") from None
    accounts = document.get("accounts") if isinstance(document, dict) else None
    if not isinstance(accounts, dict):
        raise AccountsError("accounts file: needs a table 'accounts' of {name: {password: hash}}")
    accounts_by_name = {}
    for name, entry in accounts.items():
        stored = entry.get("password") if isinstance(entry, dict) else None
        if not isinstance(stored, str) or not stored.startswith("scrypt$"):
            raise AccountsError(f"accounts file: account {name!r} needs password = \"scrypt$...\"")
        role = entry.get("role", "run")
        if role not in ROLES:
            raise AccountsError(f"accounts file: account {name!r} has role {role!r}; roles are {', '.join(ROLES)}")
        accounts_by_name[name] = Account(stored, role)
    return accounts_by_name


def load_accounts(path: str | None) -> dict[str, Account]:
    if not path:
        return {}
    try:
        text = Path(path).read_text()
    except OSError as error:
        raise AccountsError(f"accounts file {path}: {error.strerror}") from None
    return parse_accounts(text, suffix=Path(path).suffix.lower())


@dataclass(frozen=True)
class Session:
    operator: str
    role: str
    csrf_token: str
    expires_at: float


class Sessions:
    """Logged-in operators by session id; `clock` is injected so expiry is testable."""

    def __init__(self, accounts: dict[str, Account], ttl_s: float, clock: Callable[[], float]) -> None:
        self.accounts, self.ttl_s, self.clock = accounts, ttl_s, clock
        self._sessions: dict[str, Session] = {}
        self._dummy_hash = hash_password(secrets.token_hex(8))

    def login(self, operator: str, password: str) -> tuple[str, Session] | None:
        account = self.accounts.get(operator)
        if account is None:
            verify_password(password, self._dummy_hash)  # same work whether or not the name exists
            return None
        if not verify_password(password, account.password_hash):
            return None
        self._expire()
        session_id = secrets.token_urlsafe(32)
        session = Session(operator, account.role, secrets.token_urlsafe(32), self.clock() + self.ttl_s)
        self._sessions[session_id] = session
        return session_id, session

    def get(self, session_id: str | None) -> Session | None:
        session = self._sessions.get(session_id or "")
        if session is None or session.expires_at <= self.clock():
            self._sessions.pop(session_id or "", None)
            return None
        return session

    def logout(self, session_id: str | None) -> None:
        self._sessions.pop(session_id or "", None)

    def _expire(self) -> None:
        now = self.clock()
        for session_id in [k for k, s in self._sessions.items() if s.expires_at <= now]:
            del self._sessions[session_id]
