"""`pbdcell plan`: files in, a valid plan out, clear errors for bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest

from pbdcell.planning import validate_plan
from pbdcell.planning.cli import main
from pbdcell.planning.synthetic import DemoScript, render
from pbdcell.seams import s_seam


@pytest.fixture(scope="module")
def demo():
    return render(DemoScript(start=(0, 0, 100), seed=7).demonstrate(s_seam(line_mm=30, radius_mm=25)), seed=7)


def write_inputs(folder, demo, frame_extra=None):
    csv_path, frame_path = folder / "demo.csv", folder / "frame.json"
    np.savetxt(csv_path, np.column_stack([demo.t_s, demo.tip_mocap_mm]), delimiter=",", header="t,x,y,z",
               comments="")
    frame = {"origin_mocap_mm": demo.origin_mocap_mm.tolist(), "R_mocap_from_user": demo.R_mocap_from_user.tolist(),
             "rms_mm": 0.1, **(frame_extra or {})}
    frame_path.write_text(json.dumps(frame))
    return csv_path, frame_path


def test_plan_command_writes_a_valid_plan(tmp_path, demo, capsys):
    csv_path, frame_path = write_inputs(tmp_path, demo, {"id": "cal-42"})
    out = tmp_path / "plan.json"
    assert main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--tolerance", "0.3",
                 "--out", str(out), "--weld-speed", "8", "--demonstration-id", "d-1"]) == 0
    plan = json.loads(out.read_text())
    validate_plan(plan)
    assert plan["tolerance_mm"] == 0.3 and plan["user_frame"]["calibration_id"] == "cal-42"
    assert plan["demonstration"]["id"] == "d-1" and len(plan["seams"]) == 1
    assert {m["speed_mm_s"] for m in plan["moves"] if m["process"]} == {8.0}
    assert "seam-1:" in capsys.readouterr().out


def test_dispatcher_runs_it(tmp_path, demo):
    csv_path, frame_path = write_inputs(tmp_path, demo, {"calibration_id": "cal-7"})
    out = tmp_path / "plan.json"
    result = subprocess.run([sys.executable, "-m", "pbdcell", "plan", "--tip-csv", str(csv_path),
                             "--frame", str(frame_path), "--out", str(out), "--lines-only"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    plan = json.loads(out.read_text())
    assert plan["user_frame"]["calibration_id"] == "cal-7"
    assert all(m["type"] != "circular" for m in plan["moves"])


@pytest.mark.parametrize("csv_text, message", [
    ("", "is empty"),
    ("t,x,y,z\n", "no frames"),
    ("time,a,b\n0,1,2\n", "header must start t,x,y,z"),
    ("t,x,y,z\n0,1,2,3\n1,1,2,3\n0.5,1,2,3\n", "line 4: times must increase"),
    ("t,x,y,z\n0,1,2,3\n1,nan,2,3\n", "line 3: expected four finite numbers"),
    ("t,x,y,z\n0,1,2,3\n1,inf,2,3\n", "line 3: expected four finite numbers"),
    ("t,x,y,z\n0,1,2,3\n1,1,2\n", "line 3: expected four finite numbers"),
    ("t,x,y,z\n0,1,2,3\n1,a,2,3\n", "line 3: not four numbers"),
])
def test_bad_tip_csv_exits_2_with_a_message_and_no_traceback(tmp_path, demo, capsys, csv_text, message):
    _, frame_path = write_inputs(tmp_path, demo)
    bad = tmp_path / "bad.csv"
    bad.write_text(csv_text)
    assert main(["--tip-csv", str(bad), "--frame", str(frame_path), "--out", str(tmp_path / "p.json")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("frame_text, message", [
    ("{", "not JSON"),
    ('{"origin_mocap_mm": [0, 0, 0]}', "needs 'origin_mocap_mm'"),
    ('{"origin_mocap_mm": [0, 0], "R_mocap_from_user": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}', "3 numbers"),
    ('{"origin": [0, 0], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}', "3 numbers"),  # format 1's names
    ('{"origin_mocap_mm": [0, 0, 0], "R_mocap_from_user": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]}', "not a proper rotation"),
])
def test_bad_frame_exits_2(tmp_path, demo, capsys, frame_text, message):
    csv_path, frame_path = write_inputs(tmp_path, demo)
    frame_path.write_text(frame_text)
    assert main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--out", str(tmp_path / "p.json")]) == 2
    assert message in capsys.readouterr().err


def test_missing_files_exit_2(tmp_path, capsys):
    assert main(["--tip-csv", str(tmp_path / "none.csv"), "--frame", str(tmp_path / "none.json"),
                 "--out", str(tmp_path / "p.json")]) == 2
    assert "cannot read the tip CSV" in capsys.readouterr().err


def test_plan_command_sets_joint_side_and_schedules_per_seam(tmp_path, demo, capsys):
    csv_path, frame_path = write_inputs(tmp_path, demo)
    out = tmp_path / "plan.json"
    assert main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--out", str(out), "--joint", "fillet",
                 "--side", "left", "--seam", "seam-1:schedule=steel-0.9-fillet-3.2",
                 "--seam", "seam-1:travel_angle_deg=-5"]) == 0
    plan = json.loads(out.read_text())
    validate_plan(plan)
    weld = plan["seams"][0]["weld"]
    assert (weld["joint"], weld["side"], weld["schedule"], weld["travel_angle_deg"]) == \
        ("fillet", "left", "steel-0.9-fillet-3.2", -5.0)
    assert "fillet wall left, work 45 deg" in capsys.readouterr().out


def test_plan_command_reads_pointer_orientations_for_taught_angles(tmp_path, demo):
    csv_path, frame_path = tmp_path / "demo.csv", tmp_path / "frame.json"
    write_inputs(tmp_path, demo)
    upright = np.tile([0.0, 0.0, 0.0, 1.0], (len(demo.t_s), 1))
    np.savetxt(csv_path, np.column_stack([demo.t_s, demo.tip_mocap_mm, upright]), delimiter=",",
               header="t,x,y,z,qx,qy,qz,qw", comments="")
    out = tmp_path / "plan.json"
    assert main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--out", str(out), "--angles", "taught"]) == 0
    assert json.loads(out.read_text())["seams"][0]["weld"]["angles_from"] == "taught"


def test_plan_command_writes_format_1_on_request(tmp_path, demo):
    csv_path, frame_path = write_inputs(tmp_path, demo)
    out = tmp_path / "plan.json"
    assert main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--out", str(out), "--plan-format", "1"]) == 0
    plan = json.loads(out.read_text())
    assert plan["version"] == 1 and "schedules" not in plan and "weld" not in plan["seams"][0]


@pytest.mark.parametrize("extra, message", [
    (["--seam", "seam-1"], "ID:KEY=VALUE"),
    (["--seam", "seam-1:colour=red"], "unknown setting 'colour'"),
    (["--schedule", "nope"], "no weld schedule named 'nope'"),
])
def test_plan_command_refuses_bad_weld_settings(tmp_path, demo, capsys, extra, message):
    csv_path, frame_path = write_inputs(tmp_path, demo)
    assert main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--out", str(tmp_path / "p.json"),
                 *extra]) == 1
    assert message in capsys.readouterr().err


def test_plan_command_sets_a_seams_weave(tmp_path, demo):
    csv_path, frame_path = write_inputs(tmp_path, demo)
    out = tmp_path / "plan.json"
    assert main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--out", str(out),
                 "--seam", "seam-1:weave=sine/1.5/2"]) == 0
    assert json.loads(out.read_text())["seams"][0]["weld"]["weave"] == \
        {"pattern": "sine", "amplitude_mm": 1.5, "frequency_hz": 2.0}
    assert main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--out", str(out),
                 "--seam", "seam-1:weave=sine"]) == 1


def test_plan_command_takes_the_lift_off_threshold_and_zero_keeps_every_sample(tmp_path, demo, capsys):
    csv_path, frame_path = write_inputs(tmp_path, demo)
    for value, recorded in (("0.5", 0.5), ("0", None)):
        out = tmp_path / f"plan-{value}.json"
        assert main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--out", str(out),
                     "--lift-off", value]) == 0
        assert json.loads(out.read_text())["settings"]["lift_off_mm"] == recorded
    with pytest.raises(SystemExit) as refused:
        main(["--tip-csv", str(csv_path), "--frame", str(frame_path), "--out", str(tmp_path / "p.json"),
              "--lift-off", "-1"])
    assert refused.value.code == 2 and "lift-off threshold" in capsys.readouterr().err
