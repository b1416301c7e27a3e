"""The calibrator service on a real router: commands, durable storage, the latched frame."""
import signal

import numpy as np
import pytest

from pbdcell.bus.contract import TOPICS, USER_FRAME
from pbdcell.bus.service import request
from pbdcell.calibration.montecarlo import SyntheticTest, synthetic_trial
from tests.services.liveliness import wait_alive, wait_gone


def traces(seed: int):
    config = SyntheticTest(noise_mm=0.05, tip_radius_mm=3.0, cuboid_height_mm=50.0, rest_points=20)
    trial = synthetic_trial(config, np.random.default_rng(seed))
    stamp = lambda points: np.column_stack([np.arange(len(points)) / 120.0, points]).tolist()
    return trial, stamp(trial.x_line), stamp(trial.y_line)


def latched_frame(session) -> dict | None:
    for reply in session.get(TOPICS["user_frame"].key_for("test"), timeout=2.0):
        if reply.ok is not None:
            return USER_FRAME.decode(reply.ok.payload.to_bytes())
    return None


def start_calibrator(processes, db):
    return processes.start("calibrator", "calibrator", "--db-path", str(db), "--tip-radius-mm", "3",
                           "--cuboid-height-mm", "50")


def test_calibrations_are_stored_published_and_survive_a_crash(processes, bus_session, tmp_path):
    db = tmp_path / "calibrator.sqlite"
    proc = start_calibrator(processes, db)
    wait_alive(bus_session, "calibrator")
    assert latched_frame(bus_session) is None

    trial, x_line, y_line = traces(1)
    reply = request(bus_session, "test", "calibrator", "calibrate_traces",
                    {"x_line": x_line, "y_line": y_line}, operator="alice")
    assert reply["ok"], reply["error"]
    first_id = reply["result"]["id"]
    frame = latched_frame(bus_session)
    assert frame["calibration_id"] == first_id
    assert frame["v"] == 2 and frame["frame"]["version"] == 2
    assert np.linalg.norm(np.array(frame["origin_mocap_mm"]) - trial.origin_mocap_mm) < 0.1
    assert np.allclose(np.array(frame["R_mocap_from_user"]), trial.R_mocap_from_user, atol=1e-3)

    _, x2, y2 = traces(2)
    second_id = request(bus_session, "test", "calibrator", "calibrate_traces", {"x_line": x2, "y_line": y2})["result"]["id"]

    proc.send_signal(signal.SIGKILL)  # a crash, not a clean stop
    proc.wait(10)
    wait_gone(bus_session, "calibrator")
    start_calibrator(processes, db)
    wait_alive(bus_session, "calibrator")
    history = request(bus_session, "test", "calibrator", "history")["result"]
    assert [h["id"] for h in history] == [second_id, first_id]
    assert [h["current"] for h in history] == [True, False]
    assert history[1]["operator"] == "alice"
    assert latched_frame(bus_session)["calibration_id"] == second_id

    assert request(bus_session, "test", "calibrator", "make_current", {"id": first_id})["ok"]
    assert latched_frame(bus_session)["calibration_id"] == first_id
    stored = request(bus_session, "test", "calibrator", "get", {"id": first_id})["result"]
    assert len(stored["x_line"]) == len(x_line)


@pytest.mark.parametrize("command, args, fragment", [
    ("compute", {}, "point"),
    ("calibrate_traces", {"x_line": "nonsense"}, "x_line and y_line"),
    ("start_edge", {"edge": "z"}, "edge x or y"),
    ("make_current", {"id": "cal-missing"}, "no calibration"),
    ("verify", {"edge": "x"}, "no current calibration"),
])
def test_bad_commands_get_clear_errors(processes, bus_session, tmp_path, command, args, fragment):
    start_calibrator(processes, tmp_path / "c.sqlite")
    wait_alive(bus_session, "calibrator")
    reply = request(bus_session, "test", "calibrator", command, args)
    assert reply["ok"] is False and fragment in reply["error"], reply


def test_verify_reports_how_far_a_retraced_edge_is_from_the_current_frame(processes, bus_session, tmp_path):
    start_calibrator(processes, tmp_path / "c.sqlite")
    wait_alive(bus_session, "calibrator")
    _, x_line, y_line = traces(4)
    request(bus_session, "test", "calibrator", "calibrate_traces", {"x_line": x_line, "y_line": y_line})
    _, x_again, _ = traces(5)  # another stroke along the same edge of another pose: must not match
    same = request(bus_session, "test", "calibrator", "verify", {"edge": "x", "trace": x_line})["result"]
    other = request(bus_session, "test", "calibrator", "verify", {"edge": "x", "trace": x_again})["result"]
    assert same["within_tolerance"] and same["line_deviation_max_mm"] < 0.1
    assert not other["within_tolerance"]


def test_an_edge_traced_again_with_add_stroke_is_pooled_into_one_fit(tmp_path):
    """The Calibrate page's "Add a stroke": the buffer keeps the first stroke, the fit pools them."""
    from pbdcell.calibration.montecarlo import SyntheticTest, synthetic_trial
    from pbdcell.errors import PbdError
    from pbdcell.storage.calibrations import CalibrationStore
    from pbdcell_calibrator.main import Calibrator, CalibratorSettings

    config = SyntheticTest(noise_mm=0.05, tip_radius_mm=3.0, cuboid_height_mm=50.0, rest_points=100)
    trials = [synthetic_trial(config, np.random.default_rng(seed)) for seed in (5, 6)]
    base = trials[0]
    published = []
    settings = CalibratorSettings(db_path=str(tmp_path / "c.sqlite"), tip_radius_mm=3.0, cuboid_height_mm=50.0)
    calibrator = Calibrator(settings, CalibrationStore(settings.db_path), published.append)

    def trace(edge: str, trial, add_stroke: bool) -> None:
        line = trial.x_line if edge == "x" else trial.y_line
        line = base.origin_mocap_mm + (line - trial.origin_mocap_mm) @ trial.R_mocap_from_user @ base.R_mocap_from_user.T
        calibrator.start_edge({"edge": edge, "add_stroke": add_stroke}, "alice")
        for i, tip in enumerate(line):
            calibrator.acquisitions.add({"mocap_timestamp_s": i / 120.0, "receive_time_ns": 0, "tip_mm": tip.tolist()})
        calibrator.stop_edge({}, "alice")

    for edge in ("x", "y"):
        trace(edge, trials[0], add_stroke=False)
        trace(edge, trials[1], add_stroke=True)
    feedback = calibrator.acquisitions.feedback()
    assert feedback["strokes"]["x"] == feedback["strokes"]["y"] == 2
    assert feedback["points"]["x"] == len(trials[0].x_line) + len(trials[1].x_line)
    result = calibrator.compute({}, "alice")
    frame = result["frame"]
    assert np.linalg.norm(np.array(frame["origin_mocap_mm"]) - base.origin_mocap_mm) < 0.05
    # both strokes used: each edge's kept points are about both moving parts, no rest pile
    kept = frame["diagnostics"]["x_line"]["points_kept"]
    assert 1.8 * config.points_per_edge <= kept <= 2 * config.points_per_edge + 40
    assert published and published[-1]["calibration_id"] == result["id"]
    # the contact model takes the pooled strokes too (here, with no slack, it sits near the optimal fit)
    seated = calibrator.compute({"method": "seated"}, "alice")["frame"]
    assert np.linalg.norm(np.array(seated["origin_mocap_mm"]) - base.origin_mocap_mm) < 0.15
    with pytest.raises(PbdError, match="optimal, paper or seated"):
        calibrator.compute({"method": "best"}, "alice")
    # a new start without add_stroke starts the edge over
    trace("x", trials[0], add_stroke=False)
    assert calibrator.acquisitions.feedback()["strokes"]["x"] == 1


def test_the_frame_keeps_the_fixture_reference_of_its_tips_and_a_change_midway_is_refused(tmp_path):
    """The tracker's drift check corrects tips to one view of the bar: the frame says which, and
    edges traced across a retaken reference are two views, refused."""
    from pbdcell.errors import PbdError
    from pbdcell.storage.calibrations import CalibrationStore
    from pbdcell_calibrator.main import Calibrator, CalibratorSettings

    trial, x_line, y_line = traces(7)
    settings = CalibratorSettings(db_path=str(tmp_path / "c.sqlite"), tip_radius_mm=3.0, cuboid_height_mm=50.0)
    calibrator = Calibrator(settings, CalibrationStore(settings.db_path), lambda message: None)

    def trace(edge: str, line, reference: str | None) -> None:
        calibrator.start_edge({"edge": edge}, "alice")
        for t, *tip in line:
            extra = {} if reference is None else {"fixture_reference": reference, "fixture_shift_mm": [0.0, 0.0, 0.1]}
            calibrator.acquisitions.add({"mocap_timestamp_s": t, "receive_time_ns": 0, "tip_mm": tip, **extra})
        calibrator.stop_edge({}, "alice")

    trace("x", x_line, "fixture-1")
    trace("y", y_line, "fixture-1")
    frame = calibrator.compute({}, "alice")["frame"]
    assert frame["fixture_reference"] == "fixture-1"
    assert calibrator.store.current().frame["fixture_reference"] == "fixture-1"  # stored with it
    trace("y", y_line, "fixture-2")
    with pytest.raises(PbdError, match="fixture reference changed .*fixture-1, fixture-2.*trace them again"):
        calibrator.compute({}, "alice")
    trace("x", x_line, None)
    trace("y", y_line, None)
    assert calibrator.compute({}, "alice")["frame"]["fixture_reference"] is None  # uncorrected tips
