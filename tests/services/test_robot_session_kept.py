"""The calibrator's robot session survives the calibrator: its program, states and tips are kept in the
calibrator's database as they come, read back by a restarted process, and a disk that fills during a
session is reported while the session goes on (a real SQLite file; a real tmpfs for the full disk).

The robot and the bar are played by the test: robot states as the gateway publishes them for a
parked run, tips of a known transform of each commanded pose, on a clock the test turns."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pbdcell.calibration import robot_session as rs
from pbdcell.errors import PbdError
from pbdcell.storage.calibrations import CalibrationStore
from pbdcell.storage.robot_sessions import SessionStore
from pbdcell_calibrator.main import Acquisitions
from pbdcell_calibrator.session import RobotSessions
from tests.faults.storage_mounts import fill, tmpfs

ORIGIN_MOCAP_MM = np.array([80.0, 30.0, 1400.0])
R_MOCAP_FROM_USER = Rotation.from_euler("xyz", [-50.0, 3.0, -2.0], degrees=True).as_matrix()
TCP_ERROR_TOOL_MM = np.array([0.18, -0.27, 0.0])


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


class Cell:
    """Plays the gateway's parked run and the bar for a session's program."""

    def __init__(self, sessions: RobotSessions, clock: Clock, plan_id: str) -> None:
        self.sessions, self.clock, self.plan_id = sessions, clock, plan_id
        self.moves = sessions.plans[plan_id]["moves"]
        self.rng = np.random.default_rng(3)

    def state(self, executed: int, waiting, run: str = "running") -> None:
        self.sessions.on_robot_state({"plan_id": self.plan_id, "state": run, "executed": executed,
                                      "step_waiting": waiting})

    def tips(self, move: int, seconds: float) -> None:
        target = self.moves[move - 1]
        R_user_from_tool = Rotation.from_quat(target[rs.QUAT]).as_matrix()
        tip_user = np.array(target["to_mm"]) + R_user_from_tool @ TCP_ERROR_TOOL_MM
        for _ in range(int(seconds * 100)):
            self.clock.t += 0.01
            tip = ORIGIN_MOCAP_MM + R_MOCAP_FROM_USER @ tip_user + self.rng.normal(0.0, 0.005, 3)
            self.sessions.on_tip({"tip_mm": tip.tolist(), "fixture_reference": "fix-1"})

    def move_and_rest(self, move: int, rest_s: float = 0.6) -> None:
        """Move `move` runs, then the arm rests at its end (the gateway's state twice a second)."""
        self.state(move - 1, None)
        self.clock.t += 0.5
        self.state(move, move + 1)
        self.tips(move, rest_s)


def run(cell: Cell, moves) -> None:
    for move in moves:
        cell.move_and_rest(move)
        cell.sessions.flush()


def test_a_calibrator_restarted_mid_run_reads_its_session_back_and_computes_the_frame(tmp_path):
    db = tmp_path / "calibrator.sqlite"
    clock = Clock()
    first = RobotSessions(SessionStore(CalibrationStore(db).db), clock=clock)
    session = first.new(None, rs.DEFAULT_BOX_MIN_USER_MM, rs.DEFAULT_BOX_MAX_USER_MM)
    cell = Cell(first, clock, session["plan_id"])
    last = session["moves"]
    run(cell, range(1, 11))
    # Move 11 rests; the process dies before the rest's last tips were flushed.
    cell.move_and_rest(11, rest_s=0.4)
    first.flush()
    cell.tips(11, 0.3)                       # not flushed: lost with the process

    clock.t = 1000.0                         # another boot: its clock runs again over the first rests
    second = RobotSessions(SessionStore(CalibrationStore(db).db), clock=clock)
    assert second.session_id == session["session_id"]
    assert second.plan(session["plan_id"])["plan"]["moves"] == first.plans[session["plan_id"]]["moves"]
    assert second.status()["tips"] == first.status()["tips"] - 30 and second.status()["kept"]
    cell.sessions = second
    cell.state(11, 12)                       # the gateway's next state: still resting at 11
    cell.tips(11, 0.5)
    run(cell, range(12, last))
    cell.state(last, None, run="done")

    frame = second.frame(3.0, 80.0)
    fit = frame["robot_session"]
    assert fit["poses"] == 25 and len(fit["measured"]) == last - 1
    assert np.linalg.norm(np.array(frame["origin_mocap_mm"]) - ORIGIN_MOCAP_MM) < 0.01
    assert np.allclose(frame["R_mocap_from_user"], R_MOCAP_FROM_USER, atol=1e-5)
    assert np.allclose(fit["tcp_error_tool_mm"][:2], TCP_ERROR_TOOL_MM[:2], atol=0.005)
    # The rest the restart came in holds the tips of its pose only: none from before the other boot's
    # clock mixed into another rest.
    assert max(p["spread_mm"] for p in fit["measured"]) < 0.02
    # Read back once more after the run: the same frame.
    third = RobotSessions(SessionStore(CalibrationStore(db).db), clock=clock)
    again = third.frame(3.0, 80.0)
    assert again["origin_mocap_mm"] == frame["origin_mocap_mm"] and again["robot_session"]["measured"] == fit["measured"]


def test_a_new_session_replaces_the_kept_one(tmp_path):
    db = tmp_path / "calibrator.sqlite"
    clock = Clock()
    sessions = RobotSessions(SessionStore(CalibrationStore(db).db), clock=clock)
    old = sessions.new(None, rs.DEFAULT_BOX_MIN_USER_MM, rs.DEFAULT_BOX_MAX_USER_MM)
    run(Cell(sessions, clock, old["plan_id"]), range(1, 4))
    new = sessions.new(None, (0.0, 0.0, 0.0), (300.0, 200.0, 40.0))
    back = RobotSessions(SessionStore(CalibrationStore(db).db), clock=clock)
    assert back.session_id == new["session_id"] and back.states == [] and back.tips == []
    with pytest.raises(PbdError, match="no robot session"):
        back.plan(old["plan_id"])
    poses = np.unique([m["to_mm"] for m in back.plan(new["plan_id"])["plan"]["moves"][:-1]], axis=0)
    assert np.array_equal(poses, np.unique(rs.session_poses((0.0, 0.0, 0.0), (300.0, 200.0, 40.0)), axis=0))


def test_a_full_disk_refuses_a_new_session_and_is_reported_during_one(tmp_path):
    with tmpfs(tmp_path / "state", "2m") as state:
        clock = Clock()
        warnings = []
        sessions = RobotSessions(SessionStore(CalibrationStore(state / "calibrator.sqlite").db), warnings.append,
                                 clock=clock)
        session = sessions.new(None, rs.DEFAULT_BOX_MIN_USER_MM, rs.DEFAULT_BOX_MAX_USER_MM)
        cell = Cell(sessions, clock, session["plan_id"])
        run(cell, range(1, 3))
        filler = fill(state)
        run(cell, range(3, 6))
        status = sessions.status()
        assert not status["kept"] and "full" in status["keep_error"].lower(), status
        assert len(warnings) == 1 and "cannot be kept" in warnings[0]
        # The calibrator's live feedback carries it to the Calibrate page (a valid message of the contract).
        assert Acquisitions(100).feedback(status)["robot_session"] == status
        assert status["tips"] == 5 * 60      # in memory, nothing lost
        with pytest.raises(PbdError, match="cannot keep a new robot session"):
            sessions.new(None, rs.DEFAULT_BOX_MIN_USER_MM, rs.DEFAULT_BOX_MAX_USER_MM)
        assert sessions.session_id == session["session_id"]
        filler.unlink()
        sessions.flush()                     # nothing new to write: the flush writes what waited
        assert sessions.status()["kept"]
        run(cell, range(6, 7))
        assert sessions.status()["kept"]
        # What waited while the disk was full went to the store in order: a restarted process has it all.
        back = RobotSessions(SessionStore(CalibrationStore(state / "calibrator.sqlite").db), clock=clock)
        assert back.tips == sessions.tips and [s for _, s in back.states[:len(sessions.states)]] == \
            [s for _, s in sessions.states]


def session_with_rests_lost(tmp_path, lost: set[int]):
    clock = Clock()
    sessions = RobotSessions(SessionStore(CalibrationStore(tmp_path / "calibrator.sqlite").db), clock=clock)
    session = sessions.new(None, rs.DEFAULT_BOX_MIN_USER_MM, rs.DEFAULT_BOX_MAX_USER_MM)
    cell = Cell(sessions, clock, session["plan_id"])
    for move in range(1, session["moves"]):
        cell.move_and_rest(move, rest_s=0.1 if move in lost else 0.6)   # 10 tips: too few for a rest
    cell.state(session["moves"], None, run="done")
    return sessions


def test_a_few_poses_lost_leave_a_frame_that_says_so_and_too_many_are_refused_by_name(tmp_path):
    frame = session_with_rests_lost(tmp_path / "a", {2, 17}).frame(3.0, 80.0)
    fit = frame["robot_session"]
    assert fit["unmeasured_moves"] == [2, 17] and fit["poses"] == 23
    assert frame["diagnostics"]["warnings"] == [
        "26 of the 28 parked poses measured: moves 2, 17 had fewer than 20 tips after settling: "
        "the frame is fitted without them"]
    assert np.linalg.norm(np.array(frame["origin_mocap_mm"]) - ORIGIN_MOCAP_MM) < 0.01
    assert np.allclose(fit["tcp_error_tool_mm"][:2], TCP_ERROR_TOOL_MM[:2], atol=0.005)
    assert session_with_rests_lost(tmp_path / "b", set()).frame(3.0, 80.0)["diagnostics"]["warnings"] == []
    # The TCP check's turns lost: no frame, and the moves named.
    turns = set(range(rs.TCP_CHECK_POSE + 2, rs.TCP_CHECK_POSE + 2 + len(rs.TCP_CHECK_HEADINGS_DEG) - 1))
    with pytest.raises(PbdError, match=r"25 of the 28 parked poses measured: moves 6, 7, 8 had.*no frame.*TCP check"):
        session_with_rests_lost(tmp_path / "c", turns).frame(3.0, 80.0)
    # Too few poses left for the map.
    with pytest.raises(PbdError, match=r"moves 1, 2, 3, 10, 11, 12, 13, 14 and more had.*no frame.*residual map"):
        session_with_rests_lost(tmp_path / "d", {1, 2, 3, 10, 11, 12, 13, 14, 15}).frame(3.0, 80.0)
