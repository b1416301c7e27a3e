"""Planner benchmark: prints measured figures, asserts nothing.

1. Time to plan a 60 s demonstration at 120 Hz (7200 frames; issue 4 asks < 0.5 s).
2. Motions per seam, line + arc fitting against the lines-only Ramer-Douglas-Peucker
   baseline, on the same smoothed S-seam path, at several tolerances (ratio RDP / ours).
3. Planner-stage form error on the S seam: programmed path against the true seam, from
   tip samples with mocap noise (no tracker, calibration or robot error in it), against
   the published cell's end-to-end 0.4 / 0.6 / 2.6 mm (median / IQR / max).
4. Sharp corners traced without slowing down: worst form error with and without the
   corner-preserving smoothing, at several hand speeds.

Run: .venv/bin/python bench/planner.py [--trials N]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from pbdcell.planning import PlannerSettings, plan_demonstration
from pbdcell.planning.fitting import fit_lines_and_arcs, rdp_lines, sample_primitives
from pbdcell.planning.plan_geometry import programmed_seams
from pbdcell.planning.planner import smoothed_seams
from pbdcell.planning.synthetic import DemoScript, render
from pbdcell.seams import Arc, Line, SeamPath, s_seam, straight_seam

RATE_HZ = 120.0


def sixty_second_demo(seed: int = 0):
    """Four seams with transfers, padded with air motion to exactly 60 s."""
    script = DemoScript(start=(-60, 0, 150), seed=seed)
    script.demonstrate(s_seam(start=(0, 0, 0)), speed_mm_s=35)
    script.demonstrate(straight_seam((250, 0, 0), (250, 200, 0)), speed_mm_s=40)
    script.demonstrate(SeamPath([Arc((300, 0, 0), (350, 50, 0), (400, 0, 0))]), speed_mm_s=30)
    script.demonstrate(s_seam(start=(450, 0, 0), line_mm=40, radius_mm=30, direction_deg=90), speed_mm_s=35)
    if script.duration_s < 60.0:
        script.move_to(script.position + [-80, 40, 40], 60.0 - script.duration_s + 0.5)
    demo = render(script, rate_hz=RATE_HZ, seed=seed)
    keep = demo.t_s < 60.0 - 1e-9
    return demo.t_s[keep], demo.tip_mocap_mm[keep], demo


def time_planning(repeats: int) -> None:
    t_s, tip, demo = sixty_second_demo()
    args = (t_s, tip, demo.origin_mocap_mm, demo.R_mocap_from_user)
    plan = plan_demonstration(*args)  # warm-up (imports, caches)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        plan_demonstration(*args)
        times.append(time.perf_counter() - start)
    motions = sum(s["last_move"] - s["first_move"] + 1 for s in plan["seams"])
    print(f"1. planning {len(t_s)} frames ({t_s[-1] - t_s[0]:.1f} s at {RATE_HZ:.0f} Hz, {len(plan['seams'])} seams, "
          f"{motions} welding motions, {len(plan['moves'])} moves)")
    print(f"   time: median {statistics.median(times):.3f} s, min {min(times):.3f} s over {repeats} runs "
          f"-> median / 0.5 s budget = {statistics.median(times) / 0.5:.2f}")


def motions_against_rdp(tolerances: list[float]) -> None:
    demo = render(DemoScript(start=(0, 0, 120), seed=1).demonstrate(s_seam()), seed=1)
    path = smoothed_seams(demo.t_s, demo.tip_mocap_mm, demo.origin_mocap_mm, demo.R_mocap_from_user).paths[0]
    print(f"2. motions on the smoothed S seam ({len(path)} vertices): line+arc vs lines only")
    print("   tol mm  line+arc  (lines, arcs)  greedy lines  RDP lines  RDP / line+arc")
    for tolerance in tolerances:
        ours = fit_lines_and_arcs(path, tolerance)
        arcs = sum(isinstance(p, Arc) for p in ours)
        greedy_lines = fit_lines_and_arcs(path, tolerance, arcs=False)
        rdp = rdp_lines(path, tolerance)
        print(f"   {tolerance:6.2f}  {len(ours):8d}  ({len(ours) - arcs:5d}, {arcs:4d})  {len(greedy_lines):12d}"
              f"  {len(rdp):9d}  {len(rdp) / len(ours):14.1f}")


def form_error(trials: int) -> None:
    truth = s_seam(start=(20, -40, 0))
    distances, motions, worst = [], [], []
    for seed in range(trials):
        demo = render(DemoScript(start=(0, 0, 120), seed=seed).demonstrate(truth), seed=100 + seed)
        plan = plan_demonstration(demo.t_s, demo.tip_mocap_mm, demo.origin_mocap_mm, demo.R_mocap_from_user,
                                  PlannerSettings(tolerance_mm=0.2))
        seam = plan["seams"][0]
        motions.append(seam["last_move"] - seam["first_move"] + 1)
        programmed = programmed_seams(plan)["seam-1"]
        d = truth.distance_to(sample_primitives(list(programmed.elements), 0.5))
        distances.append(d)
        worst.append(max(d.max(), programmed.distance_to(truth.sample(0.5)).max()))
    pooled = np.concatenate(distances)
    q1, median, q3 = np.percentile(pooled, [25, 50, 75])
    print(f"3. planner-stage form error, S seam, tolerance 0.2 mm, {trials} demonstrations with mocap noise")
    print(f"   motions per seam: median {statistics.median(motions)}, max {max(motions)} (issue: <= 12)")
    print(f"   distance to the true seam: median {median:.3f} mm, IQR {q3 - q1:.3f} mm, max {pooled.max():.3f} mm "
          f"(two-sided worst {max(worst):.3f} mm)")
    print(f"   against the published end-to-end 0.4 / 0.6 / 2.6 mm: ratios {median / 0.4:.2f} / {(q3 - q1) / 0.6:.2f} / "
          f"{pooled.max() / 2.6:.2f} (this stage only: no tracker, calibration or robot error)")


def corners(trials: int) -> None:
    truth = SeamPath([Line((0, 0, 0), (80, 0, 0)), Line((80, 0, 0), (80, 60, 0)), Line((80, 60, 0), (0, 60, 0))])
    print(f"4. two right-angle corners traced at constant speed, tolerance 0.2 mm, {trials} demonstrations each")
    print("   speed mm/s  worst error, corners kept  centred smoothing only  ratio  motions (kept)")
    for speed in (10.0, 30.0, 50.0):
        worst = {True: 0.0, False: 0.0}
        motions = 0
        for seed in range(trials):
            script = DemoScript(start=(0, 0, 100), seed=seed).demonstrate(truth, speed_mm_s=speed, unevenness=0.3)
            demo = render(script, seed=200 + seed)
            for preserve in (True, False):
                plan = plan_demonstration(demo.t_s, demo.tip_mocap_mm, demo.origin_mocap_mm, demo.R_mocap_from_user,
                                          PlannerSettings(preserve_corners=preserve))
                programmed = programmed_seams(plan)["seam-1"]
                error = max(truth.distance_to(sample_primitives(list(programmed.elements), 0.1)).max(),
                            programmed.distance_to(truth.sample(0.1)).max())
                worst[preserve] = max(worst[preserve], error)
                if preserve:
                    motions = max(motions, len(programmed.elements))
        print(f"   {speed:10.0f}  {worst[True]:24.3f}  {worst[False]:22.3f}  {worst[False] / worst[True]:5.1f}"
              f"  {motions:14d}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    time_planning(args.repeats)
    motions_against_rdp([0.05, 0.1, 0.2, 0.5, 1.0])
    form_error(args.trials)
    corners(max(args.trials // 3, 1))


if __name__ == "__main__":
    main()
