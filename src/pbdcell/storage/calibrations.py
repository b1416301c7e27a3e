"""Every calibration ever computed: traces, result, time, operator; one of them current."""
from __future__ import annotations

import json
import time
import uuid
from dataclasses import dataclass

import msgpack
import numpy as np

from pbdcell.calibration.frame_file import upgrade_frame
from pbdcell.storage.database import Database, StoreError

SCHEMA = ["""
CREATE TABLE calibrations (
    id TEXT PRIMARY KEY,
    created_ns INTEGER NOT NULL,
    operator TEXT,
    frame_json TEXT NOT NULL,          -- the frame file (origin_mocap_mm, R_mocap_from_user, uncertainty, diagnostics; format 1: origin, rotation)
    x_line BLOB NOT NULL,              -- msgpack [[t, x, y, z], ...], mocap mm
    y_line BLOB NOT NULL
);
CREATE TABLE current (
    only_row INTEGER PRIMARY KEY CHECK (only_row = 1),
    calibration_id TEXT NOT NULL REFERENCES calibrations(id),
    since_ns INTEGER NOT NULL
);
""", """
CREATE TABLE robot_session (           -- the newest robot-assisted session, the one recorded (storage.robot_sessions)
    only_row INTEGER PRIMARY KEY CHECK (only_row = 1),
    session_id TEXT NOT NULL,
    created_ns INTEGER NOT NULL,
    plan_json TEXT NOT NULL            -- its program, the plan the robot gateway fetches
);
CREATE TABLE robot_session_records (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    kind TEXT NOT NULL,                -- state: one robot state; tips: a batch of tips
    payload BLOB NOT NULL              -- msgpack [t_s, state] or [[t_s, x_mm, y_mm, z_mm, fixture_reference], ...]
);
"""]


@dataclass(frozen=True)
class Calibration:
    id: str
    created_ns: int
    operator: str | None
    frame: dict
    x_line: np.ndarray  # (N, 4): t s, x, y, z mm
    y_line: np.ndarray

    def summary(self) -> dict:
        return {"id": self.id, "created_ns": self.created_ns, "operator": self.operator, "method": self.frame.get("method"),
                "origin_mocap_mm": self.frame.get("origin_mocap_mm"), "edge_angle_deg": self.frame.get("edge_angle_deg"),
                "transverse_at_1m_mm": (self.frame.get("uncertainty") or {}).get("transverse_at_1m_mm"),
                "warnings": (self.frame.get("diagnostics") or {}).get("warnings"),
                "held_out_median_mm": (self.frame.get("robot_session") or {}).get("held_out_median_mm")}


def _pack(trace: np.ndarray) -> bytes:
    return msgpack.packb(np.asarray(trace, dtype=float).tolist())


def _unpack(blob: bytes) -> np.ndarray:
    return np.array(msgpack.unpackb(blob), dtype=float).reshape(-1, 4)


class CalibrationStore:
    def __init__(self, path) -> None:
        self.db = Database(path, SCHEMA)

    def add(self, frame: dict, x_line: np.ndarray, y_line: np.ndarray, operator: str | None,
            *, make_current: bool = True) -> Calibration:
        calibration_id = f"cal-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:6]}"
        now = time.time_ns()
        with self.db.transaction() as tx:
            tx.execute("INSERT INTO calibrations VALUES (?, ?, ?, ?, ?, ?)",
                       (calibration_id, now, operator, json.dumps({**frame, "id": calibration_id}),
                        _pack(x_line), _pack(y_line)))
            if make_current:
                tx.execute("INSERT OR REPLACE INTO current VALUES (1, ?, ?)", (calibration_id, now))
        return self.get(calibration_id)

    def get(self, calibration_id: str) -> Calibration:
        rows = self.db.query("SELECT * FROM calibrations WHERE id = ?", (calibration_id,))
        if not rows:
            raise StoreError(f"no calibration {calibration_id!r}")
        row = rows[0]
        return Calibration(row["id"], row["created_ns"], row["operator"], upgrade_frame(json.loads(row["frame_json"])),
                           _unpack(row["x_line"]), _unpack(row["y_line"]))

    def history(self) -> list[dict]:
        current = self.current_id()
        rows = self.db.query("SELECT id FROM calibrations ORDER BY created_ns DESC")
        return [{**self.get(r["id"]).summary(), "current": r["id"] == current} for r in rows]

    def current_id(self) -> str | None:
        rows = self.db.query("SELECT calibration_id FROM current")
        return rows[0][0] if rows else None

    def current(self) -> Calibration | None:
        current = self.current_id()
        return self.get(current) if current else None

    def make_current(self, calibration_id: str) -> Calibration:
        calibration = self.get(calibration_id)
        with self.db.transaction() as tx:
            tx.execute("INSERT OR REPLACE INTO current VALUES (1, ?, ?)", (calibration_id, time.time_ns()))
        return calibration
