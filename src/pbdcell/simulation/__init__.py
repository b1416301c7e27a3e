"""The virtual operator of the simulated Motive: pure scenario generators.

A scenario is a deterministic function of a seed and a frame rate: per-frame marker
positions as the V120:Trio bar would see them (noise, occlusions, dropped frames,
ghosts, other objects) and the ground truth beside them. The NatNet server shell
(`motive_server.py`) streams them; `frame_message` builds the codec's dicts.
"""
from pbdcell.simulation.messages import frame_message
from pbdcell.simulation.noise import PUBLISHED_TIP_SIGMA_MM, NoiseModel, calibrate_noise
from pbdcell.simulation.scenario import Phase, Scenario, SimFrame
from pbdcell.simulation.scenarios import (
    SCENARIOS,
    calibration,
    default_noise,
    demo_playlist,
    dwell,
    idle,
    make_scenario,
    pivot,
    s_seam,
    straight_seam,
    two_seams_with_transfer,
)
from pbdcell.simulation.truth import frame_truth, scenario_truth, truth_arrays
from pbdcell.simulation.world import World, default_world

__all__ = [
    "PUBLISHED_TIP_SIGMA_MM",
    "SCENARIOS",
    "NoiseModel",
    "Phase",
    "Scenario",
    "SimFrame",
    "World",
    "calibrate_noise",
    "calibration",
    "default_noise",
    "default_world",
    "demo_playlist",
    "dwell",
    "frame_message",
    "frame_truth",
    "idle",
    "make_scenario",
    "pivot",
    "s_seam",
    "scenario_truth",
    "straight_seam",
    "truth_arrays",
    "two_seams_with_transfer",
]
