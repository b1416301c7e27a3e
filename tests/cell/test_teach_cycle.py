"""The whole cycle on the simulated cell: calibrate, demonstrate, plan, weld; compared with the truth.

`pbdcell autopilot` plays the operator at the UI: it watches the simulator's ground truth
and presses the buttons when the virtual operator begins and ends each stroke. Everything
else runs as in production: NatNet over UDP, services over a real router, the plan over
a real socket to the simulated controller.
"""
import time

import pytest

from pbdcell.autopilot import Autopilot
from pbdcell.bus.client import client_service
from pbdcell.bus.config import BusConfig
from pbdcell.planning import validate_plan
from pbdcell.bus.service import request
from tests.cell.test_mocap_pipeline import udp_port_pair
from tests.conftest import free_port
from tests.services.liveliness import wait_alive


def start_cell(processes, bus_session, tmp_path, *sim_robot_args) -> list[str]:
    """Every service but the simulated Motive, alive; returns the NatNet ports' arguments for it."""
    port, ftp_port, tcp_port = udp_port_pair(), free_port(), free_port()
    natnet = ["--command-port", str(port), "--data-port", str(port + 1)]
    robot = ["--ftp-port", str(ftp_port), "--tcp-port", str(tcp_port)]
    processes.start("calibrator", "calibrator", "--db-path", str(tmp_path / "calibrator.sqlite"))
    processes.start("planner", "planner", "--db-path", str(tmp_path / "planner.sqlite"))
    processes.start("tracker", "tracker")
    processes.start("capture", "capture", "--source", "natnet", "--unicast", "--server", "127.0.0.1",
                    "--interface", "127.0.0.1", *natnet)
    processes.start("sim-robot", "sim-robot", *robot, "--root", str(tmp_path / "ud"), "--time-scale", "0",
                    *sim_robot_args)
    processes.start("robot-gateway", "robot-gateway", *robot, "--db-path", str(tmp_path / "gateway.sqlite"))
    for service in ("calibrator", "planner", "tracker", "capture", "sim-robot", "robot-gateway"):
        wait_alive(bus_session, service)
    return natnet


@pytest.mark.parametrize("controller", ["c5g", "c4g"])
def test_calibrate_teach_plan_and_weld_an_s_seam(processes, bus_session, router_endpoint, tmp_path, controller):
    natnet = start_cell(processes, bus_session, tmp_path, "--controller", controller)
    with client_service("autopilot", BusConfig(cell_id="test", connect=(router_endpoint,))) as svc:
        pilot = Autopilot(svc, operator="tester")
        processes.start("sim", "sim", "--scenario", "demo", "--speed", "2", "--unicast", "--publish-truth",
                        "--bind", "127.0.0.1", *natnet)
        result = pilot.cycle(timeout_s=150)
        # what the simulated operator did while the cycle planned and ran (120 truths a second) is
        # dropped: a next cycle would replay those strokes at once (pbdcell autopilot --cycles 2)
        left = pilot._events.qsize()
    print(result)
    assert left < 10, left

    calibration, plan, run = result["calibration"], result["plan"], result["run"]
    assert calibration["origin_error_mm"] < 0.2 and calibration["x_axis_error_deg"] < 0.05, calibration
    stored = request(bus_session, "test", "planner", "get_plan", {"id": plan["id"]})["result"]
    validate_plan(stored["plan"])
    assert stored["plan"]["user_frame"]["calibration_id"] == calibration["id"]
    assert [s["id"] for s in plan["seams"]] == ["seam-1"]
    assert plan["seams"][0]["lines"] + plan["seams"][0]["arcs"] <= 12
    assert run["state"] == "done" and run["executed"] == run["count"] == plan["moves"]
    # The robot welds in its own user frame: the trace's error is everything upstream
    # (tip noise, calibration, path approximation), against the published 0.4 / 0.6 / 2.6 mm.
    form = run["form_error"]
    assert form["median_mm"] < 0.3 and form["max_mm"] < 1.0, form
