import csv
import json

import numpy as np

from pbdcell.simulation.cli import main


def test_writer_puts_truth_and_frames_side_by_side(tmp_path, capsys):
    assert main(["dwell", "--seed", "3", "--rate", "240", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    assert len(printed) == 2
    truth = json.loads((tmp_path / "dwell-3.truth.json").read_text())
    assert truth["seed"] == 3 and truth["rate_hz"] == 240
    with (tmp_path / "dwell-3.frames.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == truth["frame_count"]
    assert {row["phase"] for row in rows} == {"rest"}
    tips = np.array([[float(row[f"tip_{a}"]) for a in "xyz"] for row in rows])
    assert np.ptp(tips, axis=0).max() == 0  # on the support nothing moves
    dropped = [row for row in rows if row["dropped"] == "1"]
    assert all(row["m0x"] == "" for row in dropped)


def test_pointer_pivot_on_a_simulated_pivot_run_builds_a_working_model(tmp_path, capsys):
    from pbdcell.simulation import make_scenario
    from pbdcell.tracking import load_pointer_model, track
    from pbdcell.tracking.cli import main as pointer_main

    scenario = make_scenario("pivot", 1)
    path = tmp_path / "pivot.csv"
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t"] + [f"m{i}{a}" for i in range(3) for a in "xyz"])
        for i in range(scenario.frame_count):
            markers = scenario.pointer_markers_mm[i]
            if not scenario.dropped[i] and np.isfinite(markers).all():
                writer.writerow([scenario.time_s[i], *markers.reshape(-1)])
    model_path = tmp_path / "model.json"
    assert pointer_main(["pivot", "--csv", str(path), "--json", "--model-out", str(model_path)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["warning"] is None and result["residual_rms_mm"] < 0.3
    built = load_pointer_model(json.loads(model_path.read_text()))
    other = make_scenario("s_seam", 2)
    errors = []
    for i in range(0, other.frame_count, 10):
        frame = other.frame_at(i)
        tracked = track(built, frame.markers_mm)
        if tracked.ok:
            errors.append(np.linalg.norm(tracked.tip_mm - frame.tip_mocap_mm))
    assert len(errors) > 150 and np.median(errors) < 0.2
