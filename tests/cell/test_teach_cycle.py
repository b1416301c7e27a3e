"""The teach cycle on the simulated cell: calibrate from the guided edges, record a seam, plan it.

The test plays the operator at the UI: it watches the simulator's ground truth and presses
the buttons (start/stop an edge, start/stop a demonstration) when the virtual operator
begins and ends each stroke. Everything else runs as it would in production.
"""
import queue
import time

import numpy as np
import zenoh

from pbdcell import seams
from pbdcell.bus.contract import SIM_SCENARIO, SIM_TRUTH, TOPICS
from pbdcell.bus.service import request
from pbdcell.form_error import path_form_error, planned_seam_paths
from pbdcell.planning import validate_plan
from tests.cell.test_mocap_pipeline import udp_port_pair


class Truth:
    """The simulator's per-frame truth and scenario starts, queued for the test's main thread."""

    def __init__(self, session):
        self.events: queue.Queue = queue.Queue()
        self.scenarios: dict[str, dict] = {}
        self._subs = [
            session.declare_subscriber(TOPICS["sim_truth"].key_for("test"), self._on_truth),
            session.declare_subscriber(TOPICS["sim_scenario"].key_for("test"), self._on_scenario),
        ]

    def _on_truth(self, sample: zenoh.Sample) -> None:
        message = SIM_TRUTH.decode(sample.payload.to_bytes())
        self.events.put((message["scenario"], message["phase"]))

    def _on_scenario(self, sample: zenoh.Sample) -> None:
        message = SIM_SCENARIO.decode(sample.payload.to_bytes())
        self.scenarios[message["scenario"]] = message["truth"]

    def transitions(self, timeout_s: float):
        """(scenario, phase) each time either changes."""
        deadline, last = time.monotonic() + timeout_s, None
        while time.monotonic() < deadline:
            try:
                event = self.events.get(timeout=0.5)
            except queue.Empty:
                continue
            if event != last:
                last = event
                yield event
        raise TimeoutError("the simulated operator did not finish in time")

    def close(self):
        for sub in self._subs:
            sub.undeclare()


def ok(reply: dict):
    assert reply["ok"], reply["error"]
    return reply["result"]


def test_calibrate_record_and_plan_an_s_seam(processes, bus_session, tmp_path):
    port = udp_port_pair()
    ports = ["--command-port", str(port), "--data-port", str(port + 1)]
    truth = Truth(bus_session)
    processes.start("calibrator", "calibrator", "--db-path", str(tmp_path / "calibrator.sqlite"))
    processes.start("planner", "planner", "--db-path", str(tmp_path / "planner.sqlite"))
    processes.start("tracker", "tracker")
    processes.start("capture", "capture", "--source", "natnet", "--unicast", "--server", "127.0.0.1",
                    "--interface", "127.0.0.1", *ports)
    time.sleep(2.0)  # services up before the operator starts
    processes.start("sim", "sim", "--scenario", "demo", "--speed", "2", "--unicast", "--publish-truth",
                    "--bind", "127.0.0.1", *ports)
    cmd = lambda service, name, args=None: ok(request(bus_session, "test", service, name, args, operator="tester"))
    calibration = plan = None
    try:
        for scenario, phase in truth.transitions(timeout_s=120):
            if scenario == "calibration" and phase in ("x_line", "y_line"):
                cmd("calibrator", "start_edge", {"edge": phase[0]})
            elif scenario == "calibration" and phase in ("rest", "air"):
                cmd("calibrator", "stop_edge")
            elif scenario == "s_seam" and calibration is None:
                calibration = cmd("calibrator", "compute")
                time.sleep(0.3)  # the planner hears about the new frame
                demo = cmd("planner", "start_demo")
            elif scenario != "s_seam" and calibration is not None:
                demo = cmd("planner", "stop_demo")
                plan_ref = cmd("planner", "plan", {"demonstration_id": demo["id"], "tolerance_mm": 0.2})
                stored = cmd("planner", "get_plan", {"id": plan_ref["plan_id"]})
                plan = stored["plan"]
                break
    finally:
        truth.close()

    world = truth.scenarios["calibration"]["world"]["user_frame"]
    origin_error = np.linalg.norm(np.array(calibration["frame"]["origin"]) - world["origin_mm"])
    x_axis = np.array(calibration["frame"]["rotation"])[:, 0]
    angle_error = np.degrees(np.arccos(np.clip(x_axis @ np.array(world["rotation"])[:, 0], -1, 1)))
    assert origin_error < 0.2, origin_error
    assert angle_error < 0.05, angle_error

    validate_plan(plan)
    assert (stored["plan_id"], stored["plan_version"]) == (plan_ref["plan_id"], 1)
    assert demo["calibration_id"] == calibration["id"] == plan["user_frame"]["calibration_id"]
    assert [s["id"] for s in plan["seams"]] == ["seam-1"]
    seam_moves = [m for m in plan["moves"] if m["process"]]
    assert len(seam_moves) <= 12
    true_seam = seams.s_seam(**truth.scenarios["s_seam"]["seams"]["seam-1"]["params"])
    form = path_form_error(planned_seam_paths(plan)["seam-1"], true_seam)
    # The plan is expressed in the *calibrated* frame, so this error contains the calibration's too.
    assert form["median_mm"] < 0.3 and form["max_mm"] < 1.0, form
