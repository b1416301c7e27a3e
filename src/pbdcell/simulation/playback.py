"""Scenarios as a stream of NatNet frame dicts plus ground truth, for `pbdcell sim` and capture's sim source.

Positions go out in metres, as Motive sends them. The pointer's markers are labeled
markers of rigid body 1 (model id 1), every other marker a point-cloud marker (model 0,
flagged unlabeled), like Motive 2.x/3.x; the pointer itself is also rigid body 1 with its
pivot at the tip.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np
from scipy.spatial.transform import Rotation

from pbdcell.simulation import scenarios
from pbdcell.simulation.scenario import Scenario, SimFrame

SCENARIOS = ("demo", *scenarios.SCENARIOS)
POINTER_ID = 1
MARKER_SIZE_M = 0.0095
# Labeled-marker params: 0x04 model solved, 0x08 has model, 0x10 unlabeled.
POINTER_MARKER_PARAMS = 0x04 | 0x08
UNLABELED_PARAMS = 0x10


@dataclass(frozen=True)
class Step:
    frame: dict | None  # None: a frame the server drops
    scenario: str
    tip_mm: list[float]  # truth, mocap frame
    phase: str
    seam: str | None
    scenario_truth: dict | None  # the whole scenario's truth, on its first frame only


def frame_dict(sim: SimFrame) -> dict:
    """A FRAMEOFDATA message (without frame number and timestamps) from a simulated frame."""
    markers_m = sim.markers_mm / 1000.0
    pointer_rows = {row: i for i, row in enumerate(sim.pointer_rows) if row is not None}
    labeled, unlabeled = [], []
    for row, position in enumerate(markers_m.tolist()):
        if row in pointer_rows:
            marker_id = pointer_rows[row] + 1
            labeled.append({"id": POINTER_ID << 16 | marker_id, "position": position, "size": MARKER_SIZE_M,
                            "params": POINTER_MARKER_PARAMS, "residual": 0.0001})
        else:
            labeled.append({"id": 50000 + row, "position": position, "size": MARKER_SIZE_M,
                            "params": UNLABELED_PARAMS, "residual": 0.0002})
            unlabeled.append(position)
    body = sim.rigid_body
    if body.ok:
        rigid = {"id": POINTER_ID, "position": (body.tip_mm / 1000.0).tolist(),
                 "orientation": Rotation.from_matrix(body.R_mocap_from_pointer).as_quat().tolist(),
                 "mean_error": body.residual_rms_mm / 1000.0, "tracking_valid": True}
    else:
        rigid = {"id": POINTER_ID, "position": [0.0, 0.0, 0.0], "orientation": [0.0, 0.0, 0.0, 1.0],
                 "mean_error": 0.0, "tracking_valid": False}
    pointer_set = [markers_m[row].tolist() for row in sim.pointer_rows if row is not None]
    return {
        "message": "FRAMEOFDATA",
        "marker_sets": [{"name": "pointer", "markers": pointer_set}, {"name": "all", "markers": markers_m.tolist()}],
        "unlabeled_markers": unlabeled,
        "rigid_bodies": [rigid],
        "labeled_markers": labeled,
    }


def truth_summary(scenario: Scenario) -> dict:
    """The scenario's ground truth as plain JSON types."""
    return {
        "name": scenario.name, "seed": scenario.seed, "rate_hz": scenario.rate_hz,
        "duration_s": scenario.duration_s, "world": scenario.world.to_dict(),
        "tip_radius_mm": float(scenario.model.tip_radius_mm),
        "phases": [p.to_dict() for p in scenario.phases],
        "seams": {sid: {k: v for k, v in seam.items() if k != "path"} for sid, seam in scenario.seams.items()},
        "edges": {k: {kk: np.asarray(vv).tolist() for kk, vv in v.items()} for k, v in scenario.edges.items()},
        "noise": scenario.noise.to_dict(),
    }


def _scenarios(name: str, rate_hz: float, seed: int, loop: bool, faults: bool) -> Iterator[Scenario]:
    options = {} if faults else {"noise": scenarios.default_noise().without_events()}
    if name == "demo":
        yield from scenarios.demo_playlist(seed, rate_hz, **options)
        return
    lap = 0
    while True:
        yield scenarios.make_scenario(name, seed + lap, rate_hz, **options)
        lap += 1
        if not loop:
            return


class Playback:
    """One frame after another across a scenario (or the demo playlist), looping if asked."""

    def __init__(self, name: str, *, rate_hz: float = 120.0, seed: int = 0, loop: bool = True,
                 faults: bool = True) -> None:
        if name not in SCENARIOS:
            raise KeyError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
        self._scenarios = _scenarios(name, rate_hz, seed, loop, faults)
        self._current: Scenario | None = None
        self._index = 0

    def next(self) -> Step | None:
        if self._current is None or self._index >= self._current.frame_count:
            self._current = next(self._scenarios, None)
            self._index = 0
            if self._current is None:
                return None
        scenario, index = self._current, self._index
        self._index += 1
        sim = scenario.frame_at(index)
        return Step(frame=None if sim.dropped else frame_dict(sim), scenario=scenario.name,
                    tip_mm=sim.tip_mocap_mm.tolist(), phase=sim.phase, seam=sim.seam_id,
                    scenario_truth=truth_summary(scenario) if index == 0 else None)

    def model_definitions(self) -> dict:
        """MODELDEF: the pointer as a rigid body (pivot at the tip) and its marker set."""
        model = scenarios.default_pointer_model()
        markers_m = ((model.markers_mm - model.tip_mm) / 1000.0).tolist()
        return {"message": "MODELDEF", "descriptions": [
            {"type": "marker_set", "name": "pointer", "markers": [f"pointer_{i + 1}" for i in range(len(markers_m))]},
            {"type": "rigid_body", "name": "pointer", "id": POINTER_ID, "parent_id": -1, "offset": [0.0, 0.0, 0.0],
             "markers": [{"position": p, "active_label": 0, "name": f"pointer_{i + 1}"}
                         for i, p in enumerate(markers_m)]},
        ]}


def frames(name: str, *, rate_hz: float = 120.0, seed: int = 0) -> Iterator[tuple[dict | None, Step]]:
    """(frame dict with number and timestamp, step) forever, for capture's in-process source."""
    playback = Playback(name, rate_hz=rate_hz, seed=seed)
    number = 0
    while (step := playback.next()) is not None:
        frame = None if step.frame is None else {**step.frame, "frame": number, "timestamp": number / rate_hz}
        yield frame, step
        number += 1


def truth_document(name: str, rate_hz: float, seed: int) -> dict:
    if name == "demo":
        return {"playlist": list(scenarios.DEMO_ORDER), "note": "each lap uses new seeds; see the sim_scenario topic"}
    return truth_summary(scenarios.make_scenario(name, seed, rate_hz))
