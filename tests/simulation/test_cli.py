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
