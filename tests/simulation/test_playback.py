"""Playback: the pointer taken into the robot's tool and back, asked for from another thread."""
import threading
import time

import numpy as np
import pytest

from pbdcell.simulation.playback import Playback
from pbdcell.simulation.realcell import cell_profile, cell_world
from pbdcell.simulation.realcell.held import session_drift_mm, session_seed

POSE_USER_MM = [200.0, -300.0, 3.0]
NEXT_POSE_USER_MM = [360.0, -140.0, -57.0]


class Streamer:
    """next() on a thread of its own, as the simulated Motive's stream loop calls it."""

    def __init__(self, playback: Playback) -> None:
        self.playback, self.steps, self._lock = playback, [], threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            step = self.playback.next()
            with self._lock:
                self.steps.append(step)
            time.sleep(0.0005)

    def mark(self) -> int:
        with self._lock:
            return len(self.steps)

    def wait_for(self, predicate, after: int, timeout_s: float = 30.0):
        """The first step after `after` for which predicate holds, and its index."""
        deadline = time.monotonic() + timeout_s
        seen = after
        while time.monotonic() < deadline:
            with self._lock:
                fresh = self.steps[seen:]
            for offset, step in enumerate(fresh):
                if predicate(step):
                    return seen + offset, step
            seen += len(fresh)
            time.sleep(0.01)
        raise TimeoutError("no such step")

    def since(self, start: int) -> list:
        with self._lock:
            return self.steps[start:]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(10)


@pytest.fixture
def streamer():
    made = []

    def make(playback):
        made.append(Streamer(playback))
        return made[-1]

    yield make
    for s in made:
        s.close()


def pointer_markers_seen(step) -> int:
    return sum(1 for p in step.frame["marker_sets"][0]["markers"] if any(p))


def test_clamped_held_moved_and_released_from_another_thread(streamer):
    playback = Playback("dwell", faults=False)
    world = cell_world(cell_profile("ideal"))
    stream = streamer(playback)
    stream.wait_for(lambda s: s.scenario == "dwell", 0)

    mark = stream.mark()
    playback.clamp_in_tool()  # no pose known yet: the pointer is out of the bar's view
    assert playback.clamped
    index, step = stream.wait_for(lambda s: s.scenario == "robot_held", mark)
    assert step.phase == "out_of_view" and step.scenario_truth is not None
    assert pointer_markers_seen(step) == 0 and len(step.frame["unlabeled_markers"]) == 4
    assert not step.frame["rigid_bodies"][0]["tracking_valid"] and np.isnan(step.tip_mm).all()

    for pose in (POSE_USER_MM, NEXT_POSE_USER_MM):
        mark = stream.mark()
        playback.hold_in_tool(pose, np.radians(30.0))
        tip_mocap = world.user_to_mocap(np.array(pose))
        index, step = stream.wait_for(lambda s: s.phase == "robot_held" and np.allclose(s.tip_mm, tip_mocap, atol=1e-9),
                                      mark)  # ideal: the robot is exact
        assert step.scenario == "robot_held" and step.scenario_truth is not None  # a new held scenario
        assert pointer_markers_seen(step) == 3 and step.frame["rigid_bodies"][0]["tracking_valid"]
        assert np.linalg.norm(np.array(step.frame["rigid_bodies"][0]["position"]) * 1000.0 - tip_mocap) < 1.0
        stream.wait_for(lambda s: True, index + 5)  # five more frames of this pose
        assert [s.scenario_truth for s in stream.since(index + 1)[:5]] == [None] * 5

    mark = stream.mark()
    playback.release_tool()
    assert not playback.clamped
    index, step = stream.wait_for(lambda s: s.scenario != "robot_held", mark)
    assert step.scenario == "dwell" and step.scenario_truth is not None  # the next scenario, from its start
    assert pointer_markers_seen(step) == 3
    assert all(s.scenario == "dwell" for s in stream.since(index)[:50])


def test_holding_without_a_clamp_clamps_and_a_release_unclamped_changes_nothing():
    playback = Playback("dwell", faults=False)
    playback.release_tool()
    assert playback.next().scenario == "dwell"
    playback.hold_in_tool(POSE_USER_MM, 0.0)
    assert playback.clamped and playback.next().phase == "robot_held"


def test_a_held_pose_loops_while_the_robot_stays():
    playback = Playback("dwell", faults=False, rate_hz=20.0)  # short held scenarios: 200 frames
    playback.hold_in_tool(POSE_USER_MM, 0.0)
    steps = [playback.next() for _ in range(450)]
    assert {s.phase for s in steps} == {"robot_held"}
    assert [i for i, s in enumerate(steps) if s.scenario_truth is not None] == [0]  # published once
    assert steps[200].frame["unlabeled_markers"] == steps[0].frame["unlabeled_markers"]
    assert steps[201].frame["unlabeled_markers"] != steps[0].frame["unlabeled_markers"]


def rigid_body_offset_mm(playback: Playback, frames: int) -> np.ndarray:
    """The mean of Motive's tip minus the true tip over the next frames: what the bar gets wrong."""
    offsets = []
    for _ in range(frames):
        step = playback.next()
        offsets.append(np.array(step.frame["rigid_bodies"][0]["position"]) * 1000.0 - step.tip_mm)
    return np.mean(offsets, axis=0)


def test_each_clamp_is_one_session_with_one_drift():
    profile = cell_profile("paper")
    playback = Playback("dwell", cell_profile="paper", seed=4)
    playback.hold_in_tool(POSE_USER_MM, 0.0)
    first = rigid_body_offset_mm(playback, 300)
    playback.hold_in_tool(POSE_USER_MM, 0.0)  # the same pose again within the session: the same errors
    again = rigid_body_offset_mm(playback, 300)
    playback.release_tool()
    playback.hold_in_tool(POSE_USER_MM, 0.0)  # a new clamp: the next session's drift
    second = rigid_body_offset_mm(playback, 300)
    np.testing.assert_allclose(again, first, atol=0.04)
    drift_change = session_drift_mm(profile, session_seed(4, 2)) - session_drift_mm(profile, session_seed(4, 1))
    assert np.linalg.norm(drift_change) > 0.1
    np.testing.assert_allclose(second - first, drift_change, atol=0.04)
