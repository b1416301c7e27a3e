"""The newest robot-assisted session, kept as it is recorded: its program, then each robot state and
each batch of tips the calibrator took while its run ran, in arrival order (tables robot_session and
robot_session_records of the calibrator's database). A calibrator restarted during or after the run
reads it back (services/calibrator/session.py), so the session's rests are not lost with the process.

Times are the calibrator's arrival clock in seconds (monotonic; the reader continues it across a
restart, so a restarted process's records come after the ones before it).
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import msgpack

from pbdcell.storage.database import Database


@dataclass
class StoredSession:
    session_id: str
    plan: dict
    states: list[tuple[float, dict]] = field(default_factory=list)
    tips: list[tuple[float, float, float, float, str | None]] = field(default_factory=list)


class SessionStore:
    """On the calibrator's database (its schema holds the tables: storage.calibrations.SCHEMA)."""

    def __init__(self, db: Database) -> None:
        self.db = db

    def begin(self, session_id: str, plan: dict) -> None:
        """The new session replaces the one kept, records and all."""
        with self.db.transaction() as tx:
            tx.execute("DELETE FROM robot_session_records")
            tx.execute("INSERT OR REPLACE INTO robot_session VALUES (1, ?, ?, ?)",
                       (session_id, time.time_ns(), json.dumps(plan)))

    def add(self, records: list[tuple[str, object]]) -> None:
        """Records in arrival order, in one transaction: ("state", (t_s, state)) or ("tips", [tip, ...])
        with a tip (t_s, x_mm, y_mm, z_mm, fixture_reference)."""
        with self.db.transaction() as tx:
            for kind, payload in records:
                if kind == "state":
                    payload = list(payload)
                elif kind == "tips":
                    payload = [list(tip) for tip in payload]
                else:
                    raise ValueError(f"not a session record kind: {kind!r}")
                tx.execute("INSERT INTO robot_session_records (kind, payload) VALUES (?, ?)",
                           (kind, msgpack.packb(payload)))

    def load(self) -> StoredSession | None:
        rows = self.db.query("SELECT session_id, plan_json FROM robot_session")
        if not rows:
            return None
        session = StoredSession(rows[0]["session_id"], json.loads(rows[0]["plan_json"]))
        for row in self.db.query("SELECT kind, payload FROM robot_session_records ORDER BY seq"):
            payload = msgpack.unpackb(row["payload"])
            if row["kind"] == "state":
                session.states.append((float(payload[0]), payload[1]))
            else:
                session.tips.extend(tuple(tip) for tip in payload)
        return session
