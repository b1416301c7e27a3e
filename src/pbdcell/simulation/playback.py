"""Scenarios as a stream of NatNet frame dicts plus ground truth, for `pbdcell sim` and capture's sim source.

Frames are built by `pbdcell.simulation.messages.frame_message` (metres, as Motive sends
them); the ground truth of each scenario by `pbdcell.simulation.truth.scenario_truth`.
The pointer can be taken out of the operator's hand into the robot's tool and back
(`Playback.hold_in_tool`, `release_tool`; `realcell.held` builds what the bar then sees).
"""
from __future__ import annotations

import queue
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterator

from pbdcell.simulation import scenarios
from pbdcell.simulation.messages import POINTER_RIGID_BODY_ID, frame_message
from pbdcell.simulation.scenario import Scenario
from pbdcell.simulation.truth import scenario_truth

if TYPE_CHECKING:
    from pbdcell.simulation.realcell import CellProfile

SCENARIOS = ("demo", *scenarios.SCENARIOS)
HELD_SCENARIO_S = 10.0  # length of one held scenario; it loops while the robot stays parked


@dataclass(frozen=True)
class Step:
    frame: dict | None  # None: a frame the server drops
    scenario: str
    tip_mm: list[float]  # truth, mocap frame
    phase: str
    seam: str | None
    scenario_truth: dict | None  # the whole scenario's truth, on its first frame only


def _cell_options(cell_profile: str, faults: bool) -> tuple[dict, object]:
    """(scenario options, realise) for a cell profile: its world and noise, and the function
    that passes a scenario through its error sources (the identity on the ideal cell)."""
    if cell_profile == "ideal":
        return ({} if faults else {"noise": scenarios.default_noise().without_events()}), (lambda s: s)
    from pbdcell.simulation import realcell

    profile = realcell.cell_profile(cell_profile)
    world, model = realcell.cell_world(profile), scenarios.default_pointer_model()
    noise = realcell.cell_noise(profile, world, model)
    options = {"world": world, "model": model, "noise": noise if faults else noise.without_events()}
    return options, (lambda s: realcell.realise(s, profile))


def _scenarios(name: str, rate_hz: float, seed: int, loop: bool, faults: bool,
               cell_profile: str = "ideal") -> Iterator[Scenario]:
    options, real = _cell_options(cell_profile, faults)
    if name == "demo":
        yield from map(real, scenarios.demo_playlist(seed, rate_hz, **options))
        return
    lap = 0
    while True:
        yield real(scenarios.make_scenario(name, seed + lap, rate_hz, **options))
        lap += 1
        if not loop:
            return


class Playback:
    """One frame after another across a scenario (or the demo playlist), looping if asked.

    The pointer clamped in the robot's tool: `clamp_in_tool`, `hold_in_tool` and `release_tool`
    may be called from any thread while another calls `next()`. They build what the bar will
    see (the held scenario) on the calling thread and hand it over through a queue that
    `next()` empties before each frame, so the stream never waits for a build.
    """

    def __init__(self, name: str, *, rate_hz: float = 120.0, seed: int = 0, loop: bool = True,
                 faults: bool = True, cell_profile: str = "ideal") -> None:
        if name not in SCENARIOS:
            raise KeyError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
        self._scenarios = _scenarios(name, rate_hz, seed, loop, faults, cell_profile)
        self._current: Scenario | None = None
        self._index = 0
        self._rate_hz, self._seed, self._cell_profile = rate_hz, seed, cell_profile
        # The tool: requests from other threads (state under the lock), consumed by next().
        self._tool_lock = threading.Lock()
        self._tool_requests: queue.SimpleQueue = queue.SimpleQueue()  # a held Scenario, or None: released
        self._session_seed: int | None = None  # the clamp session's seed while clamped
        self._sessions = 0
        self._poses = 0
        self._drift_mm = None
        # What next() plays from while clamped (only next() touches these).
        self._held: Scenario | None = None
        self._held_frames = 0

    # --- the pointer in the robot's tool (any thread) ---------------------------------------------
    @property
    def clamped(self) -> bool:
        with self._tool_lock:
            return self._session_seed is not None

    def clamp_in_tool(self) -> None:
        """The pointer goes into the robot's tool where the bar cannot see it (no pose known yet):
        the next frames carry the fixture's markers and no pointer marker. Already clamped: nothing changes."""
        from pbdcell.simulation.realcell import held

        with self._tool_lock:
            if self._session_seed is not None:
                return
            profile = self._start_session()
            self._tool_requests.put(held.out_of_view_scenario(
                profile, seed=held.pose_seed(self._session_seed, 0), drift_mm=self._drift_mm,
                duration_s=HELD_SCENARIO_S, rate_hz=self._rate_hz))

    def hold_in_tool(self, commanded_user_mm, heading_rad: float) -> None:
        """The robot, the pointer in its tool, is parked at `commanded_user_mm` of its user frame with the
        tool at `heading_rad` about user Z; called again at every new pose. The next frame comes from a
        new held scenario at that pose (it loops while the robot stays). Clamps the pointer first if
        it is in the hand (a new session: its own seed and one drift for all its poses)."""
        from pbdcell.simulation.realcell import held

        with self._tool_lock:
            profile = self._start_session() if self._session_seed is None else self._profile()
            self._poses += 1
            self._tool_requests.put(held.held_scenario(
                profile, commanded_user_mm, heading_rad, seed=held.pose_seed(self._session_seed, self._poses),
                drift_mm=self._drift_mm, duration_s=HELD_SCENARIO_S, rate_hz=self._rate_hz))

    def release_tool(self) -> None:
        """The pointer back in the operator's hand. The playlist does not resume the scenario the clamp
        interrupted (a stroke is not finished after a robot session): it goes on with the next one,
        from its first frame, its truth published as at any scenario's start (with `--once` and a
        single scenario, there is none: the stream ends). Not clamped: nothing changes."""
        with self._tool_lock:
            if self._session_seed is None:
                return
            self._session_seed = None
            self._tool_requests.put(None)

    def _profile(self) -> CellProfile:
        from pbdcell.simulation import realcell

        return realcell.cell_profile(self._cell_profile)

    def _start_session(self) -> CellProfile:
        from pbdcell.simulation.realcell import held

        profile = self._profile()
        self._sessions += 1
        self._poses = 0
        self._session_seed = held.session_seed(self._seed, self._sessions)
        self._drift_mm = held.session_drift_mm(profile, self._session_seed)
        return profile

    # --- the stream (one thread) --------------------------------------------------------------------
    def _take_tool_requests(self) -> None:
        while True:
            try:
                request = self._tool_requests.get_nowait()
            except queue.Empty:
                return
            # Clamped mid-scenario: that scenario is over; released: the playlist's next one starts.
            self._current, self._index = None, 0
            self._held, self._held_frames = request, 0

    def next(self) -> Step | None:
        self._take_tool_requests()
        if self._held is not None:
            scenario, count = self._held, self._held_frames
            self._held_frames += 1
            return _step(scenario, count % scenario.frame_count, first=count == 0)
        if self._current is None or self._index >= self._current.frame_count:
            self._current = next(self._scenarios, None)
            self._index = 0
            if self._current is None:
                return None
        scenario, index = self._current, self._index
        self._index += 1
        return _step(scenario, index, first=index == 0)

    def model_definitions(self) -> dict:
        """MODELDEF: the pointer as a rigid body (pivot at the tip) and its marker set."""
        model = scenarios.default_pointer_model()
        markers_m = ((model.markers_mm - model.tip_mm) / 1000.0).tolist()
        return {"message": "MODELDEF", "descriptions": [
            {"type": "marker_set", "name": "pointer", "markers": [f"pointer_{i + 1}" for i in range(len(markers_m))]},
            {"type": "rigid_body", "name": "pointer", "id": POINTER_RIGID_BODY_ID, "parent_id": -1, "offset": [0.0, 0.0, 0.0],
             "markers": [{"position": p, "active_label": 0, "name": f"pointer_{i + 1}"}
                         for i, p in enumerate(markers_m)]},
        ]}


def _step(scenario: Scenario, index: int, *, first: bool) -> Step:
    sim = scenario.frame_at(index)
    frame = None if sim.dropped else frame_message(sim, index, sim.time_s)
    return Step(frame=frame, scenario=scenario.name, tip_mm=sim.tip_mocap_mm.tolist(), phase=sim.phase,
                seam=sim.seam_id, scenario_truth=scenario_truth(scenario) if first else None)


def frames(name: str, *, rate_hz: float = 120.0, seed: int = 0) -> Iterator[tuple[dict | None, Step]]:
    """(frame dict with number and timestamp, step) forever, for capture's in-process source."""
    playback = Playback(name, rate_hz=rate_hz, seed=seed)
    number = 0
    while (step := playback.next()) is not None:
        frame = None if step.frame is None else {**step.frame, "frame": number, "timestamp": number / rate_hz}
        yield frame, step
        number += 1


def truth_document(name: str, rate_hz: float, seed: int, cell_profile: str = "ideal") -> dict:
    if name == "demo":
        return {"playlist": list(scenarios.DEMO_ORDER), "note": "each lap uses new seeds; see the sim_scenario topic"}
    options, real = _cell_options(cell_profile, True)
    return scenario_truth(real(scenarios.make_scenario(name, seed, rate_hz, **options)))
