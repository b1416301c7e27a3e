"""Opening a service's SQLite file: WAL journal, full sync, schema by version."""
from __future__ import annotations

import sqlite3
import threading
from pathlib import Path

from pbdcell.errors import PbdError


class StoreError(PbdError):
    """A stored item that does not exist or cannot be used."""


class Database:
    """A thread-safe SQLite connection; `schema` is a list of migrations, applied in order once."""

    def __init__(self, path: str | Path, schema: list[str]) -> None:
        path = Path(path)
        if str(path) != ":memory:":
            path.parent.mkdir(parents=True, exist_ok=True)
        self._conn = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None)
        self._conn.row_factory = sqlite3.Row
        self._lock = threading.RLock()
        with self._lock:
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute("PRAGMA synchronous=FULL")
            self._conn.execute("PRAGMA foreign_keys=ON")
            current = self._conn.execute("PRAGMA user_version").fetchone()[0]
            for version, script in enumerate(schema[current:], start=current + 1):
                self._conn.executescript(f"BEGIN; {script}; PRAGMA user_version={version}; COMMIT;")

    def transaction(self) -> "_Transaction":
        return _Transaction(self)

    def query(self, sql: str, params: tuple = ()) -> list[sqlite3.Row]:
        with self._lock:
            return self._conn.execute(sql, params).fetchall()

    def close(self) -> None:
        with self._lock:
            self._conn.close()


class _Transaction:
    """`with db.transaction() as tx: tx.execute(...)`: committed on exit, rolled back on error."""

    def __init__(self, db: Database) -> None:
        self._db = db

    def __enter__(self) -> sqlite3.Connection:
        self._db._lock.acquire()
        self._db._conn.execute("BEGIN IMMEDIATE")
        return self._db._conn

    def __exit__(self, kind, value, traceback) -> None:
        try:
            self._db._conn.execute("ROLLBACK" if kind else "COMMIT")
        finally:
            self._db._lock.release()
