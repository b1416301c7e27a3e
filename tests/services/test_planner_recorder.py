"""The planner's recorder in-process: concurrent commits number samples without collision.

The periodic commit (a service thread) and stop_demo (the command thread) both flush; before
the flush lock the second could number its batch from a count the first had not moved yet,
and stop_demo failed with "UNIQUE constraint failed: samples.demonstration_id, samples.seq"
(seen in the Docker teach cycle).
"""
import threading
import time

from pbdcell.storage.demonstrations import DemonstrationStore
from pbdcell_planner.main import Recorder

FRAME = {"calibration_id": "cal-1", "origin_mocap_mm": [0.0, 0.0, 0.0],
         "R_mocap_from_user": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}


def tip(i: int) -> dict:
    return {"mocap_timestamp_s": i / 120, "receive_time_ns": i, "tip_mm": [float(i), 0.0, 0.0], "frame": i}


def test_flushes_from_two_threads_store_every_sample_once(tmp_path):
    store = DemonstrationStore(tmp_path / "planner.sqlite")
    recorder = Recorder(store)
    recorder.on_frame(FRAME)
    demo = recorder.start("tester")["demonstration_id"]
    total, stop, errors = 3000, threading.Event(), []

    def feed():  # a tip stream with pauses, so that commits overlap the whole recording
        for i in range(total):
            recorder.on_tip(tip(i))
            if i % 20 == 0:
                time.sleep(0.002)
        stop.set()

    def flusher():
        while not stop.is_set():
            try:
                recorder.flush()
            except Exception as error:  # a thread's exception would not fail the test by itself
                errors.append(error)

    threads = [threading.Thread(target=feed)] + [threading.Thread(target=flusher) for _ in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(30)
    assert not errors, errors[:3]
    summary = recorder.stop()
    assert summary["samples"] == total and summary["state"] == "done"
    frames = [int(row[4]) for row in store.samples(demo)]
    assert frames == list(range(total))


def test_a_demonstration_in_another_view_of_the_bar_than_its_frame_is_refused(tmp_path):
    """The frame was calibrated against one fixture reference; tips corrected to another (the
    reference retaken since) would lie off by the bar's drift between the two."""
    import pytest

    from pbdcell.errors import PbdError
    from pbdcell_planner.main import Planner, PlannerServiceSettings

    planner = Planner(PlannerServiceSettings(db_path=str(tmp_path / "p.sqlite")),
                      DemonstrationStore(tmp_path / "p.sqlite"), lambda message: None)
    message = {**FRAME, "frame": {**FRAME, "fixture_reference": "fixture-1"}}
    planner.on_frame(message)
    planner.start_demo({}, "alice")  # no tip seen yet: nothing to compare
    planner.recorder.stop()
    planner.on_tip({**tip(1), "fixture_reference": "fixture-2", "fixture_shift_mm": [0.0, 0.0, 0.2]})
    with pytest.raises(PbdError, match="calibrated against fixture reference fixture-1.*fixture-2.*calibrate"):
        planner.start_demo({}, "alice")
    planner.on_tip({**tip(3), "fixture_reference": "fixture-1"})
    assert planner.start_demo({}, "alice")["calibration_id"] == "cal-1"
    planner.recorder.stop()
    planner.on_frame({**FRAME, "frame": dict(FRAME)})  # a frame of uncorrected tips: any tips will do
    planner.on_tip({**tip(4), "fixture_reference": "fixture-2"})
    planner.start_demo({}, "alice")


def test_the_service_plans_with_its_lift_off_threshold_and_zero_keeps_every_sample():
    from pbdcell_planner.main import PlannerServiceSettings, planner_settings
    assert planner_settings(PlannerServiceSettings(), {}).lift_off_mm == 0.3
    assert planner_settings(PlannerServiceSettings(lift_off_mm=0.5), {"tolerance_mm": 0.4}).lift_off_mm == 0.5
    assert planner_settings(PlannerServiceSettings(lift_off_mm=0), {}).lift_off_mm is None


def test_a_demonstration_under_a_robot_assisted_frame_is_planned_through_its_map_and_tcp_error(tmp_path):
    """The session's residual map moves the tips where the robot really goes, its TCP error moves every
    target back at the move's attitude; the frame message brings both, the demonstration keeps them."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from pbdcell import seams
    from pbdcell.calibration.robot_session import QUAT, residual_map_to_json
    from pbdcell.planning.synthetic import DemoScript, render
    from pbdcell_planner.main import Planner, PlannerServiceSettings

    demo = render(DemoScript(start=(-150.0, -150.0, 120.0), seed=3).demonstrate(seams.s_seam(start=(-150.0, -100.0, 0.0))),
                  seed=3)
    frame = {"calibration_id": "cal-9", "origin_mocap_mm": demo.origin_mocap_mm.tolist(),
             "R_mocap_from_user": demo.R_mocap_from_user.tolist()}
    shift_mocap = np.array([0.3, -0.2, 0.1])   # the map: a constant the rigid transform left
    coefficients = np.zeros((10, 3))
    coefficients[0] = shift_mocap
    session = {"session_id": "session-1", "tcp_error_tool_mm": [0.2, 0.15, 0.0],
               "residual_map": residual_map_to_json({"centre": np.zeros(3), "scale": 100.0, "coefficients": coefficients,
                                                     "origin": demo.origin_mocap_mm, "R": demo.R_mocap_from_user})}
    # The same map fitted on poses far from the seam: the plan says the seams leave the session's box.
    elsewhere = {**session, "residual_map": {**session["residual_map"], "box_min_user_mm": [200.0, 200.0, 0.0],
                                             "box_max_user_mm": [500.0, 400.0, 50.0]}}
    # A session whose frame misses its own poses by more than the plan's tolerance (a box much larger than
    # its grid follows, say): the plan says so; one within it says nothing.
    loose = {**session, "held_out_max_mm": 0.53}
    session = {**session, "held_out_max_mm": 0.12}
    plans = {}
    for name, frame_doc in (("edges", dict(frame)), ("session", {**frame, "robot_session": session}),
                            ("elsewhere", {**frame, "robot_session": elsewhere}),
                            ("loose", {**frame, "robot_session": loose})):
        store = DemonstrationStore(tmp_path / f"{name}.sqlite")
        planner = Planner(PlannerServiceSettings(db_path=str(tmp_path / f"{name}.sqlite")), store, lambda message: None)
        planner.on_frame({**frame, "frame": frame_doc})
        demo_id = planner.start_demo({}, "alice")["demonstration_id"]
        finite = np.isfinite(demo.tip_mocap_mm).all(axis=1)
        for i, (t, p) in enumerate(zip(demo.t_s[finite], demo.tip_mocap_mm[finite])):
            planner.on_tip({"mocap_timestamp_s": float(t), "receive_time_ns": i, "tip_mm": p.tolist(), "frame": i})
        planner.recorder.stop()
        planned = planner.plan({"demonstration_id": demo_id}, "alice")
        plans[name] = store.plan(planned["plan_id"])["plan"]
    assert "robot_session" not in plans["edges"]["settings"]
    assert plans["session"]["settings"]["robot_session"]["session_id"] == "session-1"
    outside = [w for w in plans["elsewhere"]["warnings"] if "outside the robot session's box" in w]
    assert len(outside) == 1 and "200..500 x 200..400 x 0..50" in outside[0], plans["elsewhere"]["warnings"]
    assert not [w for w in plans["session"]["warnings"] if "robot session" in w]
    missed = [w for w in plans["loose"]["warnings"] if "misses its own poses" in w]
    assert len(missed) == 1 and "up to 0.53 mm" in missed[0] and "0.2 mm tolerance" in missed[0], plans["loose"]["warnings"]
    assert not [w for w in plans["elsewhere"]["warnings"] if "misses its own poses" in w]  # no estimate: not checked
    # A constant map held at the box's edge is the same constant: the targets do not move.
    assert [m["to_mm"] for m in plans["elsewhere"]["moves"]] == [m["to_mm"] for m in plans["session"]["moves"]]
    R = demo.R_mocap_from_user
    weld = [(a, b) for a, b in zip(plans["edges"]["moves"], plans["session"]["moves"]) if a["process"]]
    assert weld and len(plans["edges"]["moves"]) == len(plans["session"]["moves"])
    for edges, moved in weld:
        expected = -R.T @ shift_mocap - Rotation.from_quat(moved[QUAT]).as_matrix() @ session["tcp_error_tool_mm"]
        assert np.allclose(np.subtract(moved["to_mm"], edges["to_mm"]), expected, atol=0.01)
