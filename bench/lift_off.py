"""The planner's lift-off rule on the simulated paper cell: every seam sample kept (the published
planner's way) against lift-offs bridged (pbdcell's default, planning.lift_off), side by side.

The same S-seam demonstrations of the report's campaign (seed 1, cell 0), each planned twice and
executed by the robot model with a felt pen, the sheet scanned, read in the cell's frame; in two
frames: the true one (what the lift-offs alone do) and pbdcell's whole chain of the report
(the calibrator's robot-assisted session planned as the planner service plans it: transform, TCP
error, residual map of the parked poses; the fixture drift check).
Prints median / IQR / max of the form error, the seams found, the planner's lift-off warnings and
the ratios kept / bridged; asserts nothing.
Run: .venv/bin/python bench/lift_off.py [demonstrations (12)] [cell seed (0) ...]
"""
import sys
from dataclasses import replace

import numpy as np

from pbdcell.planning import PlannerSettings
from pbdcell.planning.robot_session import plan_in_session
from pbdcell.qualify.campaign import (Campaign, demonstration_seed, executed_pen_trace, s_seam_demonstration,
                                      sheet_trace)
from pbdcell.qualify.improved import fixture_shift_mm, robot_assisted
from pbdcell.simulation.realcell import cell_world

KEPT, BRIDGED = "every sample kept", "lift-offs bridged"


def main(count: int, cell_seed: int = 0) -> None:
    campaign = replace(Campaign(), cell_seed=cell_seed)
    world = cell_world(campaign.profile)
    session = robot_assisted(campaign)
    fit = session["fit"]
    settings = {KEPT: PlannerSettings(tolerance_mm=campaign.tolerance_mm, lift_off_mm=None),
                BRIDGED: PlannerSettings(tolerance_mm=campaign.tolerance_mm)}
    # chain -> (tips, frame, robot session): the robot session planned as the planner service plans it
    chains = {"true frame": lambda tip, scenario: (tip, (world.user_origin_mm, world.R_mocap_from_user), None),
              "pbdcell's chain": lambda tip, scenario: (
                  tip - fixture_shift_mm(scenario.other_markers_mm, session["fixture_reference_mm"]),
                  (fit.origin_mocap_mm, fit.R_mocap_from_user), session["session"])}
    distances = {(c, s): [] for c in chains for s in settings}
    warnings = {s: 0 for s in settings}
    for d in range(count):
        seed = demonstration_seed(campaign, d)
        scenario, reference, sheet = s_seam_demonstration(campaign, seed)
        for chain, inputs in chains.items():
            tip, (origin, R), applied = inputs(scenario.tip_mocap_mm, scenario)
            for name, planner in settings.items():
                plan = plan_in_session(scenario.t_s, tip, origin, R, planner, applied)
                warnings[name] += sum("out of the joint" in w for w in plan["warnings"])
                trace = executed_pen_trace(plan, campaign.trace_step_s, campaign.profile, seed)
                if len(plan["seams"]) == 1 and len(trace):
                    distances[chain, name].append(reference.distance_to(sheet_trace(campaign, sheet, trace)))
        print(f"demonstration {d + 1}/{count}", file=sys.stderr, flush=True)
    print(f"{count} S-seam demonstrations of the paper cell (cell seed {cell_seed}), form error in the cell's frame (mm)")
    print(f"{'frame':16s} {'planner':20s} {'seams':>5s} {'median':>7s} {'IQR':>6s} {'max':>6s}")
    for chain in chains:
        figures = {}
        for name in settings:
            runs = distances[chain, name]
            pooled = np.concatenate(runs) if runs else np.zeros(1)
            q1, median, q3 = np.percentile(pooled, [25, 50, 75])
            figures[name] = np.array([median, q3 - q1, pooled.max()])
            print(f"{chain:16s} {name:20s} {len(runs):5d} {median:7.3f} {q3 - q1:6.3f} {pooled.max():6.3f}")
        ratio = figures[KEPT] / figures[BRIDGED]
        print(f"{chain:16s} {'kept / bridged':20s} {'':5s} " + " ".join(f"{r:6.2f}x" for r in ratio))
    print("planner warnings about the ball out of the joint: " + ", ".join(f"{k}: {v}" for k, v in warnings.items()))


if __name__ == "__main__":
    for seed in [int(a) for a in sys.argv[2:]] or [0]:
        main(int(sys.argv[1]) if len(sys.argv) > 1 else 12, seed)
