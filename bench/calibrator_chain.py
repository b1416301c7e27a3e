"""What the cell's own services give an operator on the simulated paper cell: the tracker (with
and without its drift check) and the calibrator's fit (one stroke per edge or several pooled;
optimal or seated), each acquisition streamed through the services' classes as the bus would
feed them, one scenario after another (each with its own draw of the bar's drift, as separate
acquisitions have).

Per configuration, over `acquisitions` acquisitions: the median length of the origin's error, the
median X-axis error, the origin's scatter s per mocap axis (the published real figures are
s 0.8 / 0.3 / 0.9 mm, X angle 0.13 deg; the report's pbdcell column, from the library's methods,
0.098 / 0.054 / 0.085 mm, 0.032 deg). With the drift check the frame is in the bar's view when the
fixture reference was taken (a constant offset every later tip shares, so a demonstration
cancels it): its error is read against the truth moved by that view's offset too ("ref. view").
`--without SOURCE...` switches sources of the profile off (docs/simulation.md names them: `work`,
`mocap.field`, `operator.lateral`, ...), to see which one a figure comes from.
Asserts nothing.
Run: .venv/bin/python bench/calibrator_chain.py [acquisitions (12)] [strokes per edge (3)] [--without SOURCE...]
"""
import sys

import numpy as np

from pbdcell.bus.packed import pack_vec3
from pbdcell.simulation import realcell
from pbdcell.simulation.realcell import mocap
from pbdcell.storage.calibrations import CalibrationStore
from pbdcell_calibrator.main import Calibrator, CalibratorSettings
from pbdcell_tracker.main import Tracker, TrackerSettings

STROKES = ("x_line", "y_line")


def stroke_frames(scenario) -> dict:
    """Frame indices of each stroke with the rests either side of it, as Start and Stop take it."""
    out = {}
    for k, phase in enumerate(scenario.phases):
        if phase.label in STROKES:
            start = scenario.phases[k - 1].start_s if k and scenario.phases[k - 1].label == "rest" else phase.start_s
            after = scenario.phases[k + 1] if k + 1 < len(scenario.phases) else None
            end = after.end_s if after is not None and after.label == "rest" else phase.end_s
            out[phase.label] = (scenario.time_s >= start) & (scenario.time_s < end)
    return out


def run(acquisitions: int, strokes: int, profile) -> dict:
    trackers = {check: Tracker(TrackerSettings(drift_check=check)) for check in (False, True)}
    traces = {check: [] for check in trackers}  # per acquisition: {edge: [stroke (N, 4)]}
    world = None
    for a in range(acquisitions):
        for check in trackers:
            traces[check].append({edge: [] for edge in STROKES})
        for s in range(strokes):
            scenario = realcell.cell_scenario("calibration", 90_000 + 10 * a + s, profile)
            world = scenario.world
            ranges = stroke_frames(scenario)
            tips = {check: {edge: [] for edge in STROKES} for check in trackers}
            for k in range(scenario.frame_count):
                sim = scenario.frame_at(k)
                if sim.dropped:
                    continue
                frame = {"frame": k, "mocap_timestamp_s": sim.time_s, "receive_time_ns": k,
                         "markers_mm": pack_vec3(sim.markers_mm), "rigid_bodies": []}
                for check, tracker in trackers.items():
                    message = tracker.on_frame(frame, lambda m: None)
                    for edge, inside in ranges.items():
                        if message is not None and inside[k]:
                            tips[check][edge].append([sim.time_s, *message["tip_mm"]])
            for check in trackers:
                for edge in STROKES:
                    traces[check][a][edge].append(np.array(tips[check][edge]))
        print(f"  acquisition {a + 1}/{acquisitions}", file=sys.stderr)
    reference = np.array(trackers[True].drift.reference.markers_mocap_mm)
    field = mocap.systematic_error_mm(profile.seed, world.other_markers_mm, world.R_mocap_from_camera,
                                      profile.on("mocap.field")) if profile.on("mocap.field") else 0.0
    view_offset = np.median(reference - _matched(world.other_markers_mm + field, reference), axis=0)
    return {"traces": traces, "world": world, "view_offset_mm": view_offset}


def _matched(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The row of `points` nearest each reference marker."""
    return points[np.argmin(np.linalg.norm(reference[:, None] - points[None], axis=2), axis=1)]


def figures(frames: list, world, offset_mm) -> dict:
    origins = np.array([f["origin_mocap_mm"] for f in frames])
    x_axes = np.array([np.array(f["R_mocap_from_user"])[:, 0] for f in frames])
    true_x = world.R_mocap_from_user[:, 0]
    angle = np.degrees(np.arccos(np.clip(x_axes @ true_x, -1, 1)))
    return {"origin_error_mm": float(np.median(np.linalg.norm(origins - world.user_origin_mm, axis=1))),
            "origin_error_ref_view_mm": float(np.median(np.linalg.norm(origins - world.user_origin_mm - offset_mm,
                                                                       axis=1))),
            "x_angle_deg": float(np.median(angle)), "s_mm": origins.std(axis=0, ddof=1)}


def main(argv: list[str]) -> None:
    without = argv[argv.index("--without") + 1:] if "--without" in argv else []
    counts = argv[:argv.index("--without")] if "--without" in argv else argv
    acquisitions = int(counts[0]) if counts else 12
    strokes = int(counts[1]) if len(counts) > 1 else 3
    profile = realcell.cell_profile("paper")
    if without:
        profile = profile.without(*without)
        print(f"without {', '.join(without)}")
    data = run(acquisitions, strokes, profile)
    settings = CalibratorSettings(db_path=":memory:", tip_radius_mm=3.0, cuboid_height_mm=data["world"].cuboid_height_mm)
    calibrator = Calibrator(settings, CalibrationStore(settings.db_path), lambda message: None)
    print(f"paper cell, {acquisitions} acquisitions; the fixture's reference view is "
          f"{np.round(data['view_offset_mm'], 3).tolist()} mm from the truth")
    print("| drift check | strokes per edge | fit | origin error (mm) | in the ref. view (mm) | X axis (deg) "
          "| origin s x / y / z (mm) |")
    print("|---|---|---|---|---|---|---|")
    for check in (False, True):
        for count in sorted({1, strokes}):
            for method in ("optimal", "seated"):
                frames = [calibrator.fit(a["x_line"][:count], a["y_line"][:count], method).to_json()
                          for a in data["traces"][check]]
                f = figures(frames, data["world"], data["view_offset_mm"] if check else 0.0)
                s = " / ".join(f"{v:.2f}" for v in f["s_mm"])
                print(f"| {'on' if check else 'off'} | {count} | {method} | {f['origin_error_mm']:.2f} "
                      f"| {f['origin_error_ref_view_mm']:.2f} | {f['x_angle_deg']:.3f} | {s} |")


if __name__ == "__main__":
    main(sys.argv[1:])
